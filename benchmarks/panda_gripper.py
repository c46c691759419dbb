"""Panda push: does the gripper's state decide whether a push moves a cube?

    python -m benchmarks.panda_gripper                  # 64 layouts from the push start
    python -m benchmarks.panda_gripper --layouts 256 --start low

The arm's fingers close along world y and open 8 cm apart, twice a cube's width; the palm is
above a cube's top at pushing height. So a push with open fingers can pass around the cube
instead of moving it. The paper's action has a binary gripper command, and HER's exploration
around an untrained actor's output near 0 flips it about every other step. This runs the
hand-written pusher (envs/panda/scripted.py: approach behind cube 1, push it along the line to
its goal at 1 cm a step) in plain C MuJoCo physics (envs/panda/cphysics.py, the env's own
controller, thousands of control steps a second on a CPU) with the gripper command replaced:
closed every step (the pusher's own), open every step, or open with a probability per step
(0.5: exploration around an output of 0; 0.15: a closing actor under random_eps 0.3 uniform
actions), and, for comparison, the env's ``gripper="closed"`` rule, which ignores the command.
Per rule: in how many layouts cube 1 reaches its goal within ``--steps`` control steps, and
the median step. Writes benchmarks/results/panda_gripper_<device>.json (config, versions,
device, seed) and prints a table.
"""

from __future__ import annotations

import functools

import jax
import numpy as np

from lsts_jax.envs.panda.layout import GRIPPERS, STARTS

try:
    from benchmarks import scripted_pusher
except ImportError:      # run as a script: benchmarks/ itself is on the path
    import scripted_pusher
# rule name -> (env gripper rule, probability that a step's command is "open")
RULES = {"command closed": ("action", 0.0), "open with p 0.15": ("action", 0.15),
         "open with p 0.5": ("action", 0.5), "command open": ("action", 1.0),
         "env gripper=closed, command open": ("closed", 1.0)}


def _command(commands, t, action):
    """`action` with its gripper command a[3] replaced by step t's of `commands`."""
    action[3] = commands[t]
    return action


def main(argv=None):
    ap = scripted_pusher.parser(__doc__, "panda_gripper", steps=100, per="rule")
    ap.add_argument("--start", default="push", choices=tuple(STARTS),
                    help="the arm's start keyframe")
    args = scripted_pusher.parse(ap, argv)
    from lsts_jax.envs.panda.core import PandaPush

    envs = {g: PandaPush(start=args.start, gripper=g) for g in GRIPPERS}
    keys = jax.random.split(jax.random.key(args.seed), args.layouts)
    rng = np.random.default_rng(args.seed)
    rows = []
    for name, (gripper, p_open) in RULES.items():
        commands = [np.where(rng.random(args.steps) < p_open, -1.0, 1.0) for _ in keys]
        row = scripted_pusher.push_row(envs[gripper], keys, args.steps,
                                       [functools.partial(_command, c) for c in commands])
        rows.append({"rule": name, "gripper": gripper, "p_open": p_open, **row})
    config = {"layouts": args.layouts, "steps": args.steps, "start": args.start,
              "seed": args.seed, "policy": "envs/panda/scripted.py, C MuJoCo physics"}
    title = (f"Scripted pusher from the {args.start} start, {args.layouts} layouts, "
             f"{args.steps} control steps: cube 1 at its goal")
    scripted_pusher.report("panda_gripper", title, config, rows, "gripper rule", list(RULES),
                           args.out)
    return rows


if __name__ == "__main__":
    main()
