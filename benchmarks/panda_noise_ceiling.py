"""Panda push: what training success can a good pushing policy show under HER's exploration?

    python -m benchmarks.panda_noise_ceiling                 # 64 layouts, 50 control steps
    python -m benchmarks.panda_noise_ceiling --layouts 256 --steps 100

LSTS converges an edge when its training window (the last 100 sub-task outcomes, collected
with exploration) reaches eta. DDPG + HER explores with a uniform action on a fraction
``random_eps`` of steps and Gaussian noise of std ``noise_eps`` on the rest (baselines'
0.3 and 0.2, student/her.py's ``ddpg_exploration``). On the arm a stray 5 cm displacement
beside a cube can knock it off its line, so the window may stay below eta however good the
policy is. This runs the hand-written pusher (envs/panda/scripted.py) in C MuJoCo physics
(envs/panda/cphysics.py, the env's own controller) from the push start with the gripper
blocked closed, its every action passed through ``ddpg_exploration`` under several settings,
for the allocation's 50 control steps: in how many layouts cube 1 reaches its goal, an upper
estimate of the `p1` window's ceiling for a policy as good as the pusher (the pusher also has
to approach the cube first, which the edge's chain start has done for it).
Writes benchmarks/results/panda_noise_ceiling_<device>.json (config, versions, device, seed)
and prints a table.
"""

from __future__ import annotations

import functools

import jax

from lsts_jax.domains.panda import STEPS_PER_SUBTASK
from lsts_jax.student.her import HERConfig, ddpg_exploration

try:
    from benchmarks import scripted_pusher
except ImportError:      # run as a script: benchmarks/ itself is on the path
    import scripted_pusher
# (random_eps, noise_eps): none, baselines' (the runs'), and each half of it alone or smaller
SETTINGS = ((0.0, 0.0), (0.3, 0.2), (0.3, 0.0), (0.0, 0.2), (0.1, 0.1), (0.1, 0.2))


@functools.lru_cache
def _explore(random_eps: float, noise_eps: float):
    cfg = HERConfig(random_eps=random_eps, noise_eps=noise_eps)
    return jax.jit(functools.partial(ddpg_exploration, cfg=cfg))


def _explored(random_eps, noise_eps, key, t, action):
    """The pusher's `action` at step t as DDPG would explore around it."""
    return _explore(random_eps, noise_eps)(action, jax.random.fold_in(key, t))


def main(argv=None):
    ap = scripted_pusher.parser(__doc__, "panda_noise_ceiling", steps=STEPS_PER_SUBTASK,
                                per="setting")          # default: a sub-task's allocation
    args = scripted_pusher.parse(ap, argv)
    from lsts_jax.envs.panda.core import PandaPush

    env = PandaPush(start="push", gripper="closed")
    layout_keys = jax.random.split(jax.random.key(args.seed), args.layouts)
    noise_keys = jax.random.split(jax.random.key(args.seed + 1), args.layouts)
    rows = []
    for random_eps, noise_eps in SETTINGS:
        row = scripted_pusher.push_row(env, layout_keys, args.steps,
                                       [functools.partial(_explored, random_eps, noise_eps, k)
                                        for k in noise_keys])
        rows.append({"random_eps": random_eps, "noise_eps": noise_eps, **row})
    config = {"layouts": args.layouts, "steps": args.steps, "start": "push",
              "gripper": "closed", "seed": args.seed,
              "policy": "envs/panda/scripted.py through student/her.py's ddpg_exploration, "
                        "C MuJoCo physics"}
    title = (f"Scripted pusher from the push start, gripper closed, {args.layouts} layouts, "
             f"{args.steps} control steps: cube 1 at its goal")
    scripted_pusher.report("panda_noise_ceiling", title, config, rows, "random_eps / noise_eps",
                           [f"{r['random_eps']} / {r['noise_eps']}" for r in rows], args.out)
    return rows


if __name__ == "__main__":
    main()
