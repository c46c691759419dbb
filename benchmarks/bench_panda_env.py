"""Panda push (MJX) throughput: control steps per second with random actions, beside brax's pusher.

    python -m benchmarks.bench_panda_env              (or: make bench-panda-env)
    python -m benchmarks.bench_panda_env --batch-sizes 1 64 1024 4096 --out /tmp/x.json

For each batch size, each environment runs one jitted ``lax.scan`` of T steps of a vmapped,
auto-resetting step with uniform random actions in [-1, 1], the whole step output carried
through the loop so the compiler can drop none of it. Ours: gymnax's ``step`` of
lsts_jax.envs.panda (IK + 8 physics steps of 5 ms per control step, observation, labels; the
auto-reset draws a new layout every step, as gymnax does). Brax's ``pusher`` (7-DoF arm, one
object, 5 physics steps of 10 ms per step) on its ``mjx`` backend, under brax's own
``EpisodeWrapper`` / ``VmapWrapper`` / ``AutoResetWrapper`` (``brax.envs.create``): only the env,
since brax 0.14.2's trainers call ``jax.device_put_replicated``, gone in jax 0.10. Timing is
bench_env's ``measure``: the compile timed apart (lower + compile), one warm-up run, then the
median of ``--repeats`` (>= 3) timed runs; steps per second = batch * T / time, and physics steps
per second that times the physics steps per env step.

MJX on a CPU is slow to compile and to run, so there the default sizes are 1 and 4 with short
scans; ``--time-budget`` stops before a size once the run has used that many seconds (the rest
are recorded as skipped). The JSON, ``benchmarks/results/panda_env_<device>.json`` (config,
versions, device, seed), is rewritten after every size, so a run cut short keeps what it
measured.
"""

from __future__ import annotations

import argparse
import sys
import time
from importlib import metadata
from pathlib import Path

import jax

from benchmarks.bench_env import measure, random_walk
from lsts_jax import runio

RESULTS = Path(__file__).resolve().parent / "results"
GPU_SIZES = (1, 64, 1024, 4096)
CPU_SIZES = (1, 4)


def uniform_actions(key, n):
    """``actions(key, n)`` for bench_env's ``random_walk``: (dx, dy, dz, gripper) in [-1, 1]."""
    return jax.random.uniform(key, (n, 4), minval=-1.0, maxval=1.0)


def ours_program(n, steps):
    from lsts_jax.envs.panda import make   # mujoco is an optional extra

    return random_walk(*make(), uniform_actions)(n, steps)


def brax_pusher(n):
    from brax import envs

    return envs.create("pusher", backend="mjx", episode_length=1000, auto_reset=True,
                       batch_size=n)


def brax_program(n, steps):
    env = brax_pusher(n)

    def run(key):
        key, reset_key = jax.random.split(key)
        state = env.reset(reset_key)  # VmapWrapper splits the key over the batch

        def body(carry, _):
            state, key = carry
            key, k_act = jax.random.split(key)
            actions = jax.random.uniform(k_act, (n, env.action_size), minval=-1.0, maxval=1.0)
            return (env.step(state, actions), key), None

        return jax.lax.scan(body, (state, key), None, length=steps)[0]

    return run


def brax_status():
    """(version, physics steps per env step, None) or (version, None, why it is unavailable)."""
    try:
        version = metadata.version("brax")
        pusher = brax_pusher(1).unwrapped
        return version, round(pusher.dt / pusher.sys.opt.timestep), None
    except Exception as e:  # noqa: BLE001 (optional and old against this jax: record why)
        return None, None, f"{type(e).__name__}: {e}"


def versions():
    found = {}
    for pkg in ("mujoco", "mujoco-mjx", "brax"):
        try:
            found[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            found[pkg] = None
    return found


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    on_cpu = jax.devices()[0].platform == "cpu"
    ap.add_argument("--batch-sizes", type=int, nargs="+",
                    default=list(CPU_SIZES if on_cpu else GPU_SIZES))
    ap.add_argument("--steps-per-repeat", type=int, default=64 if on_cpu else 2 ** 18,
                    help="env steps (batch * T) per timed run; T is kept within [--min-t, --max-t]")
    ap.add_argument("--min-t", type=int, default=16 if on_cpu else 64)
    ap.add_argument("--max-t", type=int, default=16 if on_cpu else 256)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--time-budget", type=float,
                    help="seconds after which no further batch size is started (default: none)")
    ap.add_argument("--no-brax", action="store_true", help="measure ours only")
    ap.add_argument("--out", type=Path, help="JSON path (default results/panda_env_<device>.json)")
    args = ap.parse_args(argv)
    if args.repeats < 3:
        ap.error("--repeats must be at least 3 (the median of fewer is not worth reporting)")

    from lsts_jax.envs.panda import PandaPush

    substeps = PandaPush().substeps
    brax_version, brax_frames, brax_missing = ((None, None, "skipped (--no-brax)")
                                               if args.no_brax else brax_status())
    out = args.out or RESULTS / f"panda_env_{runio.device_tag()}.json"
    payload = {
        "benchmark": "panda_env_throughput",
        "created": runio.utc_now(),
        **runio.provenance(), "physics_versions": versions(), "brax_unavailable": brax_missing,
        "config": {
            "ours": f"lsts_jax.envs.panda PandaPush: gymnax auto-resetting step, DLS IK + "
                    f"{substeps} MJX steps of 5 ms per control step, obs + labels",
            "baseline": f"brax {brax_version} pusher, backend mjx, brax.envs.create(episode_length="
                        f"1000, auto_reset=True, batch_size=n), {brax_frames} MJX steps of 10 ms "
                        f"per env step",
            "actions": "uniform random in [-1, 1] (ours 4-D, pusher 7-D)",
            "program": "jit(lax.scan(T steps of the batched step)), output carried",
            "repeats": args.repeats, "statistic": "median", "seed": args.seed,
            "batch_sizes": args.batch_sizes, "steps_per_repeat": args.steps_per_repeat,
            "time_budget_s": args.time_budget,
        },
        "results": [], "skipped_batch_sizes": [],
    }
    started = time.perf_counter()
    for n in args.batch_sizes:
        if args.time_budget is not None and time.perf_counter() - started > args.time_budget:
            payload["skipped_batch_sizes"].append(n)
            continue
        steps = max(args.min_t, min(args.max_t, args.steps_per_repeat // n))
        ours = measure(ours_program, n, steps, args.repeats, args.seed)
        ours["physics_steps_per_s"] = ours["steps_per_s"] * substeps
        brax = None if brax_version is None else measure(brax_program, n, steps, args.repeats,
                                                         args.seed)
        if brax is not None:
            brax["physics_steps_per_s"] = brax["steps_per_s"] * brax_frames
        payload["results"].append({"batch": n, "T": steps, "ours": ours, "brax_pusher": brax})
        runio.write_json(str(out), payload)
        print(f"batch {n}: ours {ours['steps_per_s']:,.0f} control steps/s "
              f"(compile {ours['compile_s']:.1f} s)"
              + ("" if brax is None else f", brax pusher {brax['steps_per_s']:,.0f} steps/s "
                                         f"(compile {brax['compile_s']:.1f} s)"),
              file=sys.stderr, flush=True)
    runio.write_json(str(out), payload)
    print_table(payload)
    print(f"wrote {out}")
    return payload


def print_table(payload):
    print(f"\nPanda push vs brax pusher on {payload['device']['kind']}, "
          f"median of {payload['config']['repeats']}")
    print(f"{'batch':>6} {'T':>4} {'ours steps/s':>13} {'(physics/s)':>13} {'pusher steps/s':>15} "
          f"{'(physics/s)':>13} {'compile ours / pusher (s)':>26}")
    for r in payload["results"]:
        o, b = r["ours"], r["brax_pusher"]
        other = ("n/a", "n/a", "n/a") if b is None else (
            f"{b['steps_per_s']:,.0f}", f"{b['physics_steps_per_s']:,.0f}", f"{b['compile_s']:.1f}")
        print(f"{r['batch']:>6} {r['T']:>4} {o['steps_per_s']:>13,.0f} "
              f"{o['physics_steps_per_s']:>13,.0f} {other[0]:>15} {other[1]:>13} "
              f"{o['compile_s']:>15.1f} / {other[2]}")


if __name__ == "__main__":
    main()
