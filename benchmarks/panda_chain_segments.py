"""Panda push: is the second push (`p2`) harder than the first for the arm itself?

    python -m benchmarks.panda_chain_segments                 # 64 layouts, push start
    python -m benchmarks.panda_chain_segments --layouts 256 --steps 400

On the arm, LSTS learnt the helper spec's `near1`, `p1` and `near2` by 1.1-1.4e6 interactions
but `p2` only to a training success of 0.33-0.46 after 2.6-2.9e6 more (session 41,
docs/PANDA.md), where on the planar surrogate `p2` costs what `p1` does. This runs the
hand-written pusher (envs/panda/scripted.py: each cube approached from above its pushing spot,
then pushed along the line to its goal), told to push cube 1 until `p1` first holds and cube 2
from then on, as the sub-tasks' policies would, in C MuJoCo physics from the domain's reset with
``gripper=closed`` and splits each episode into the helper spec's segments: `near1` from the
reset, `p1` from there, `near2` from there, `p2` from there, each the first step its predicate
holds after the previous one did (the Teacher's sub-tasks, whose episodes get 50 control steps
each). Per segment: in how many layouts it was reached, its median length in control steps,
and how many took at most the allocation. Also how far cube 2 had moved from its reset place
when `p1` first held, and in how many layouts cube 1 was still at its goal when `p2` first
held. Writes benchmarks/results/panda_chain_segments_<device>.json (config, versions, device,
seed) and prints a table.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from lsts_jax.envs.panda.layout import STARTS

try:
    from benchmarks import scripted_pusher
except ImportError:      # run as a script: benchmarks/ itself is on the path
    import scripted_pusher

SEGMENTS = ("near1", "p1", "near2", "p2")   # the helper spec, in order
COLUMN = {"p1": 0, "p2": 1, "near1": 2, "near2": 3}   # push_label_values' order


def episode(env, key, steps: int) -> dict:
    """One layout's segment lengths (None from the first segment not reached), cube 2's
    displacement when `p1` first held and whether cube 1 was at its goal when `p2` did."""
    from lsts_jax.envs.panda.cphysics import cube_positions, frame, scripted_steps
    from lsts_jax.envs.panda.layout import push_label_values

    lengths, seg, since, start2, moved2, kept1 = {}, 0, 0, None, None, None
    pushing = {"cube": 0}    # read before each step: cube 2 from the step after `p1` held
    for t, (data, goals) in enumerate(scripted_steps(env, key, steps,
                                                     cube=lambda *_: pushing["cube"])):
        cubes = cube_positions(env, data)
        start2 = cubes[1].copy() if start2 is None else start2
        values = np.asarray(push_label_values(jnp.asarray(cubes), jnp.asarray(goals),
                                              jnp.asarray(frame(env, data).pos)))
        while seg < len(SEGMENTS) and values[COLUMN[SEGMENTS[seg]]] > 0:
            lengths[SEGMENTS[seg]] = t + 1 - since
            since = t + 1
            if SEGMENTS[seg] == "p1":
                moved2 = float(np.linalg.norm((cubes[1] - start2)[:2]))
                pushing["cube"] = 1
            if SEGMENTS[seg] == "p2":
                kept1 = bool(values[COLUMN["p1"]] > 0)
            seg += 1
        if seg == len(SEGMENTS):
            break
    return {"lengths": {s: lengths.get(s) for s in SEGMENTS}, "cube2_moved_at_p1": moved2,
            "cube1_kept_at_p2": kept1}


def main(argv=None):
    ap = scripted_pusher.parser(__doc__, "panda_chain_segments", steps=300, per="run")
    ap.add_argument("--start", default="push", choices=tuple(STARTS),
                    help="the arm's start keyframe")
    ap.add_argument("--allocated", type=int, default=50,
                    help="control steps a sub-task episode gets (the domain's allocation)")
    args = scripted_pusher.parse(ap, argv)
    if args.allocated < 1:
        ap.error("--allocated must be positive")
    from lsts_jax.envs.panda.core import PandaPush

    env = PandaPush(start=args.start, gripper="closed")
    keys = jax.random.split(jax.random.key(args.seed), args.layouts)
    episodes = [episode(env, k, args.steps) for k in keys]
    rows = []
    for s in SEGMENTS:
        done = [e["lengths"][s] for e in episodes if e["lengths"][s] is not None]
        rows.append({"segment": s, "reached": len(done), "layouts": len(episodes),
                     "median_length": float(np.median(done)) if done else None,
                     "within_allocation": sum(n <= args.allocated for n in done)})
    moved = [e["cube2_moved_at_p1"] for e in episodes if e["cube2_moved_at_p1"] is not None]
    kept = [e["cube1_kept_at_p2"] for e in episodes if e["cube1_kept_at_p2"] is not None]
    summary = {"cube2_moved_at_p1_median_m": float(np.median(moved)) if moved else None,
               "cube2_moved_over_1cm_at_p1": sum(m > 0.01 for m in moved),
               "cube1_kept_at_p2": sum(kept), "p2_reached": len(kept)}
    config = {"layouts": args.layouts, "steps": args.steps, "start": args.start,
              "allocated": args.allocated, "seed": args.seed, "gripper": "closed",
              "policy": "envs/panda/scripted.py, C MuJoCo physics"}
    out = scripted_pusher.write("panda_chain_segments", config, rows, args.out,
                                summary=summary, episodes=episodes)
    print(f"Scripted pusher from the {args.start} start, gripper=closed, {args.layouts} "
          f"layouts, {args.steps} control steps: the helper spec's segments")
    print(f"{'segment':>8} {'reached':>9} {'median length':>14} {'<= ' + str(args.allocated):>7}")
    for r in rows:
        med = "-" if r["median_length"] is None else f"{r['median_length']:.0f}"
        print(f"{r['segment']:>8} {r['reached']:>4}/{r['layouts']:<4} {med:>14} "
              f"{r['within_allocation']:>7}")
    print(f"cube 2 moved over 1 cm by the time p1 held: {summary['cube2_moved_over_1cm_at_p1']}"
          f"/{len(moved)}; cube 1 still at its goal when p2 held: {summary['cube1_kept_at_p2']}"
          f"/{summary['p2_reached']}")
    print(f"wrote {out}")
    return rows, summary


if __name__ == "__main__":
    main()
