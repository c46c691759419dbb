"""Play a Panda push episode and save it as a GIF.

    python -m lsts_jax.envs.panda --gif out.gif                     (the scripted pusher)
    python -m lsts_jax.envs.panda --gif random.gif --policy random --steps 60

Steps the MJX environment (one jitted control step, called from a Python loop: on a CPU the
compile takes a minute or two, then about ten control steps a second) and draws every state
with MuJoCo's offscreen renderer. Unless ``MUJOCO_GL`` is set, it uses EGL on a machine with an
NVIDIA device and OSMesa elsewhere; without a working backend it says so and exits with 1.
"""

import argparse
import os
import sys


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--gif", required=True, help="output GIF path")
    ap.add_argument("--policy", choices=("scripted", "random"), default="scripted")
    ap.add_argument("--steps", type=int, default=100, help="control steps (40 ms each)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--size", type=int, nargs=2, default=(320, 240), metavar=("W", "H"))
    args = ap.parse_args(argv)

    if args.steps < 1:
        ap.error("--steps must be at least 1")
    # MuJoCo reads MUJOCO_GL once, when first imported, which happens only below.
    os.environ.setdefault("MUJOCO_GL", "egl" if os.path.exists("/dev/nvidia0") else "osmesa")

    import jax

    from .core import make
    from .render import RenderUnavailable, render_frames, save_gif
    from .scripted import scripted_action

    env, params = make()
    step = jax.jit(env.step_env)
    policy = jax.jit(scripted_action)
    key = jax.random.key(args.seed)
    key, sub = jax.random.split(key)
    obs, state = jax.jit(env.reset_env)(sub, params)
    states = [state]
    for _ in range(args.steps):
        key, k_act, k_step = jax.random.split(key, 3)
        action = (policy(obs) if args.policy == "scripted"
                  else jax.random.uniform(k_act, (4,), minval=-1.0, maxval=1.0))
        obs, state, _, _, info = step(k_step, state, action, params)
        states.append(state)
        labels = info["labels"]
    try:
        frames = render_frames(env, jax.tree.map(lambda *xs: jax.numpy.stack(xs), *states),
                               height=args.size[1], width=args.size[0])
    except RenderUnavailable as e:
        print(e, file=sys.stderr)
        return 1
    save_gif(args.gif, frames, fps=round(1 / env.control_dt))
    final = " ".join(f"{n}={int(v)}" for n, v in zip(env.predicate_names, labels))
    print(f"wrote {args.gif}: {len(frames)} frames; final labels {final}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
