"""Draw or drive the TurtleBot arena from the command line.

    python -m lsts_jax.envs.turtlebot --render top.png --ego camera.png
    python -m lsts_jax.envs.turtlebot --gif walk.gif --steps 80
    python -m lsts_jax.envs.turtlebot --play

``--render`` draws the start state from above, ``--ego`` its camera frame, ``--gif`` a rollout
of random actions with both side by side. ``--play`` reads keys from standard input a line at a
time (type keys, then Enter; a piped file works the same): w forward, s backward, a left,
d right, p pickup, o drop, q quit. After each action it prints the arena as text, the camera
frame in terminal colours (not with ``--plain``) and the labels; an episode that ends starts
again, as ``step`` auto-resets.
"""

import argparse
import sys

import jax
import numpy as np

from ..gridworld.render import rollout
from ..play import play as play_loop
from .core import ACTIONS, OBSERVATIONS, make
from .render import (ansi_image, ego_frame, frames, render_text, save_gif, save_png, top_down,
                     upscale)

KEYS = {"w": "forward", "s": "backward", "a": "left", "d": "right", "p": "pickup", "o": "drop"}


def _show(env, params, state, labels, out, colour):
    print(render_text(env, state, params), file=out)
    if colour:
        print(ansi_image(ego_frame(env, state, params)), file=out)
    pairs = " ".join(f"{n}={int(v)}" for n, v in zip(env.predicate_names, np.asarray(labels)))
    print(f"labels: {pairs}", file=out, flush=True)


def play(env, params, key, stdin=sys.stdin, out=sys.stdout, colour=True):
    """The interactive loop: one action per key, the arena, camera and labels after each."""
    keys = {k: ACTIONS.index(a) for k, a in KEYS.items()}
    play_loop(env, params, key, keys,
              lambda state, labels: _show(env, params, state, labels, out, colour),
              "the arena", "touched the lava", stdin, out)


def main(argv=None, stdin=sys.stdin, out=sys.stdout):
    ap = argparse.ArgumentParser(prog="python -m lsts_jax.envs.turtlebot", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--render", metavar="PNG", help="draw the start state from above")
    ap.add_argument("--ego", metavar="PNG", help="draw the start state's camera frame")
    ap.add_argument("--gif", metavar="GIF", help="draw a random-action rollout, both views")
    ap.add_argument("--steps", type=int, default=60, help="length of the --gif rollout")
    ap.add_argument("--scale", type=int, default=100, help="top-down pixels per metre")
    ap.add_argument("--observation", choices=OBSERVATIONS, default="image")
    ap.add_argument("--height", type=int, default=16, help="camera rows")
    ap.add_argument("--width", type=int, default=32, help="camera columns")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--play", action="store_true", help="drive the robot (keys above)")
    ap.add_argument("--plain", action="store_true", help="--play without the colour camera")
    args = ap.parse_args(argv)
    env, params = make(args.observation, args.height, args.width)
    key = jax.random.key(args.seed)
    _, state = env.reset(key, params)
    if args.render:
        save_png(args.render, top_down(env, state, params, args.scale))
    if args.ego:
        save_png(args.ego, upscale(ego_frame(env, state, params), 8))
    if args.gif:
        actions = np.random.default_rng(args.seed).integers(0, env.num_actions, args.steps)
        save_gif(args.gif, frames(env, rollout(env, params, key, actions), params, args.scale))
    if args.play:
        play(env, params, key, stdin, out, colour=not args.plain)
    if not (args.render or args.ego or args.gif or args.play):
        print(render_text(env, state, params), file=out)


if __name__ == "__main__":
    main()
