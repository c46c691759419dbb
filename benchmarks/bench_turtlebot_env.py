"""TurtleBot arena throughput: environment steps per second with random actions, 1 ... 8192 robots.

    python -m benchmarks.bench_turtlebot_env             (or: make bench-turtlebot-env)
    python -m benchmarks.bench_turtlebot_env --batch-sizes 1 1024 8192

Three variants per batch size, each one jitted ``lax.scan`` of T steps of a vmapped step with
uniformly random actions over the 6, the whole step output carried through the loop so that the
compiler can drop none of it: ``image`` (the 16 x 32 camera, gymnax's auto-resetting ``step``,
as benchmarks/bench_env.py runs the gridworld), ``image-step_env`` (the camera through
``step_env``, no reset: what the task layer runs, one render a step instead of gymnax's two, as
its ``step`` also renders the reset observation it may select) and ``depth`` (the 32-ray scan,
auto-resetting ``step``). Timing is bench_env's ``measure``: the compile timed apart (lower +
compile), one warm-up run, then the median of ``--repeats`` (>= 3) timed runs; steps per second
= batch * T / time. On a CPU the default sizes stop at 1024 robots, which keeps the run within a
few minutes; ``--batch-sizes`` overrides.

Writes ``benchmarks/results/turtlebot_env_<device>.json`` (config, versions, device, seed) and
prints a table.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import jax

from benchmarks.bench_env import discrete_actions, measure, random_walk
from lsts_jax import runio
from lsts_jax.envs.turtlebot import make

RESULTS = Path(__file__).resolve().parent / "results"
BATCH_SIZES = (1, 16, 256, 1024, 4096, 8192)
CPU_MAX_BATCH = 1024
VARIANTS = {"image": ("image", "step"), "image-step_env": ("image", "step_env"),
            "depth": ("depth", "step")}


def program(variant: str):
    """``factory(n, steps) -> run(key)``, bench_env's random walk, for one variant."""
    observation, method = VARIANTS[variant]
    env, params = make(observation)
    return random_walk(env, params, discrete_actions(env.num_actions), method)


def default_sizes() -> list[int]:
    cpu = jax.devices()[0].platform == "cpu"
    return [n for n in BATCH_SIZES if not cpu or n <= CPU_MAX_BATCH]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--batch-sizes", type=int, nargs="+",
                    help=f"default {list(BATCH_SIZES)} (on a CPU up to {CPU_MAX_BATCH})")
    ap.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=list(VARIANTS))
    ap.add_argument("--steps-per-repeat", type=int, default=2 ** 15,
                    help="env steps (batch * T) per timed run; T is kept within [16, 4096]")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path,
                    help="JSON path (default results/turtlebot_env_<device>.json)")
    args = ap.parse_args(argv)
    if args.repeats < 3:
        ap.error("--repeats must be at least 3 (the median of fewer is not worth reporting)")
    sizes = args.batch_sizes or default_sizes()
    load_before = os.getloadavg()[0]

    rows = []
    for n in sizes:
        steps = max(16, min(4096, args.steps_per_repeat // n))
        for variant in args.variants:
            r = measure(program(variant), n, steps, args.repeats, args.seed)
            rows.append({"batch": n, "variant": variant, "T": steps, **r})
            print(f"batch {n} {variant}: {r['steps_per_s']:,.0f} steps/s "
                  f"(compile {r['compile_s']:.1f} s)", file=sys.stderr, flush=True)

    device = runio.device_tag()
    out = args.out or RESULTS / f"turtlebot_env_{device}.json"
    config = {"batch_sizes": sizes, "variants": {v: VARIANTS[v] for v in args.variants},
              "steps_per_repeat": args.steps_per_repeat, "repeats": args.repeats,
              "statistic": "median", "seed": args.seed, "actions": "uniform random over 6",
              "env": "lsts_jax turtlebot, default layout, 16 x 32 camera / 32-ray scan, "
                     "inventory vector",
              "program": "jit(lax.scan(T steps of vmap(step or step_env)))"}
    created = runio.utc_now()
    # the 1-minute load average around the run: a shared host's figures depend on it
    load = {"before": load_before, "after": os.getloadavg()[0], "cpu_count": os.cpu_count()}
    runio.write_json(str(out), {"benchmark": "turtlebot_env", "created": created,
                                "config": config, **runio.provenance(), "host_load": load,
                                "rows": rows})

    print(f"\nTurtleBot env steps per second on {device} ({jax.devices()[0].device_kind}), "
          f"median of {args.repeats}")
    print(f"{'batch':>6} {'T':>5}" + "".join(f" {v:>16}" for v in args.variants)
          + "   compile (s)")
    for n in sizes:
        mine = {r["variant"]: r for r in rows if r["batch"] == n}
        print(f"{n:>6} {mine[args.variants[0]]['T']:>5}"
              + "".join(f" {mine[v]['steps_per_s']:>16,.0f}" for v in args.variants)
              + "   " + " / ".join(f"{mine[v]['compile_s']:.1f}" for v in args.variants))
    print(f"wrote {out}")
    return rows


if __name__ == "__main__":
    main()
