"""Draw or play a gridworld map from the command line.

    python -m lsts_jax.envs.gridworld --map nine_rooms --render out.png
    python -m lsts_jax.envs.gridworld --map my_map.txt --gif walk.gif --steps 60
    python -m lsts_jax.envs.gridworld --map nine_rooms --play

``--map`` takes a built-in name or a map file. ``--play`` reads keys from standard input, a
line at a time (type keys, then Enter; a piped file works the same): a left, d right,
w forward, p pickup, o drop, t toggle, f spray, r save, q quit. After each action it prints the
map and the labels; an episode that ends starts again, as ``step`` auto-resets.
"""

import argparse
import os
import sys

import jax
import numpy as np

from ..play import play as play_loop
from .core import from_map
from .maps import MAPS, MapError
from .render import render_text, rollout, save_gif, save_png

KEYS = {"a": "left", "d": "right", "w": "forward", "p": "pickup", "o": "drop", "t": "toggle",
        "f": "spray", "r": "save"}


def _load(name):
    if name in MAPS:
        return from_map(MAPS[name])
    if os.path.isfile(name):
        with open(name) as f:
            return from_map(f.read())
    raise SystemExit(f"--map {name!r} is neither a built-in map ({', '.join(MAPS)}) nor a file")


def _show(env, state, labels, out):
    pairs = " ".join(f"{n}={int(v)}" for n, v in zip(env.predicate_names, np.asarray(labels)))
    print(render_text(env, state), file=out)
    print(f"labels: {pairs or '(none)'}", file=out, flush=True)


def play(env, params, key, stdin=sys.stdin, out=sys.stdout):
    """The interactive loop: one action per key, the map and labels after each."""
    keys = {k: env.actions.index(a) for k, a in KEYS.items() if a in env.actions}
    play_loop(env, params, key, keys, lambda state, labels: _show(env, state, labels, out),
              "the map", "terminated", stdin, out)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m lsts_jax.envs.gridworld", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--map", default="nine_rooms", help="built-in map name or map file")
    ap.add_argument("--render", metavar="PNG", help="draw the start state to a PNG file")
    ap.add_argument("--gif", metavar="GIF", help="draw a random-action rollout to a GIF file")
    ap.add_argument("--steps", type=int, default=50, help="length of the --gif rollout")
    ap.add_argument("--tile", type=int, default=16, help="pixels per cell")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--play", action="store_true", help="play in the terminal (keys above)")
    args = ap.parse_args(argv)
    try:
        env, params = _load(args.map)
    except MapError as e:
        raise SystemExit(f"{args.map}: {e}") from None
    key = jax.random.key(args.seed)
    if args.render:
        _, state = env.reset(key, params)
        save_png(args.render, env, state, args.tile)
    if args.gif:
        actions = np.random.default_rng(args.seed).integers(0, env.num_actions, args.steps)
        save_gif(args.gif, env, rollout(env, params, key, actions), args.tile)
    if args.play:
        play(env, params, key)
    if not (args.render or args.gif or args.play):
        _, state = env.reset(key, params)
        print(render_text(env, state))


if __name__ == "__main__":
    main()
