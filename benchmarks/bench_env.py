"""Random-action environment throughput: our NineRooms gridworld beside xland-minigrid.

    python benchmarks/bench_env.py            (or: python -m benchmarks.bench_env)

For each batch size, both environments run the same program: one jitted ``lax.scan`` of T
steps of a vmapped, auto-resetting ``step`` with uniformly random actions (6 for both), the
whole step output carried through the loop so the compiler can drop none of it (ours: the
observation, labels, flags; xminigrid: its TimeStep). The compile is timed apart (lower +
compile), then one warm-up run, then ``--repeats`` timed runs whose median gives steps per
second = batch * T / time. xminigrid's ``MiniGrid-DoorKey-8x8`` runs under its
``GymAutoResetWrapper`` (reset on the step that ends an episode, as gymnax does); install it
with the ``bench`` extra. Without it the run still measures ours and records it as missing.

Writes ``benchmarks/results/env_throughput_<device>.json`` (device: ``cpu``, ``gpu-h100`` ...)
atomically and prints a table.
"""

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp

from lsts_jax import runio
from lsts_jax.envs.gridworld import make

RESULTS = Path(__file__).resolve().parent / "results"
BATCH_SIZES = (1, 64, 1024, 8192)
NUM_ACTIONS = 6


def random_walk(env, params, actions, method="step"):
    """``factory(n, steps) -> run(key)``, the program every env benchmark times: reset n envs,
    then one ``lax.scan`` of T vmapped ``env.<method>`` calls on ``actions(key, n)`` (a batch of
    uniformly random actions), the whole step output carried through the loop so that the
    compiler can drop none of it."""
    step = jax.vmap(getattr(env, method), (0, 0, 0, None))

    def factory(n, steps):
        def run(key):
            key, reset_key = jax.random.split(key)
            _, state = jax.vmap(env.reset, (0, None))(jax.random.split(reset_key, n), params)
            shape = jax.eval_shape(lambda k: actions(k, n), key)
            first = step(jax.random.split(key, n), state, jnp.zeros(shape.shape, shape.dtype),
                         params)

            def body(carry, _):
                out, key = carry
                key, k_act, k_step = jax.random.split(key, 3)
                return (step(jax.random.split(k_step, n), out[1], actions(k_act, n), params),
                        key), None

            return jax.lax.scan(body, (first, key), None, length=steps)[0]

        return run

    return factory


def discrete_actions(num_actions):
    """``actions(key, n)`` for ``random_walk``: n actions uniform over ``num_actions``."""
    return lambda key, n: jax.random.randint(key, (n,), 0, num_actions)


def ours_program(n, steps):
    return random_walk(*make("nine_rooms"), discrete_actions(NUM_ACTIONS))(n, steps)


def xminigrid_program(n, steps):
    import xminigrid
    from xminigrid.wrappers import GymAutoResetWrapper

    env, params = xminigrid.make("MiniGrid-DoorKey-8x8")
    env = GymAutoResetWrapper(env)
    step = jax.vmap(env.step, (None, 0, 0))

    def run(key):
        key, reset_key = jax.random.split(key)
        timestep = jax.vmap(env.reset, (None, 0))(params, jax.random.split(reset_key, n))

        def body(carry, _):
            timestep, key = carry
            key, k_act = jax.random.split(key)
            actions = jax.random.randint(k_act, (n,), 0, NUM_ACTIONS)
            return (step(params, timestep, actions), key), None

        return jax.lax.scan(body, (timestep, key), None, length=steps)[0]

    return run


def measure(program, n, steps, repeats, seed):
    """Compile seconds, then the median steps/s over ``repeats`` runs after one warm-up."""
    key = jax.random.key(seed)
    t0 = time.perf_counter()
    compiled = jax.jit(program(n, steps)).lower(key).compile()
    compile_s = time.perf_counter() - t0
    jax.block_until_ready(compiled(key))  # warm-up
    times = []
    for r in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(jax.random.key(seed + 1 + r)))
        times.append(time.perf_counter() - t0)
    median = statistics.median(times)
    return {"steps_per_s": n * steps / median, "median_s": median, "compile_s": compile_s,
            "times_s": times}


def xminigrid_version():
    try:
        import xminigrid
    except Exception as e:  # an optional extra: absent, or broken against this jax
        return None, f"{type(e).__name__}: {e}"
    return getattr(xminigrid, "__version__", "unknown"), None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--batch-sizes", type=int, nargs="+", default=list(BATCH_SIZES))
    ap.add_argument("--steps-per-repeat", type=int, default=2 ** 20,
                    help="env steps (batch * T) per timed run; T is kept within [64, 16384]")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-xminigrid", action="store_true", help="measure ours only")
    ap.add_argument("--out", type=Path,
                    help="JSON path (default results/env_throughput_<device>.json)")
    args = ap.parse_args(argv)
    if args.repeats < 3:
        ap.error("--repeats must be at least 3 (the median of fewer is not worth reporting)")

    xmg_version, xmg_missing = (None, "skipped (--no-xminigrid)") if args.no_xminigrid \
        else xminigrid_version()
    device = runio.device_tag()
    rows = []
    for n in args.batch_sizes:
        steps = max(64, min(16384, args.steps_per_repeat // n))
        ours = measure(ours_program, n, steps, args.repeats, args.seed)
        xmg = None if xmg_version is None else measure(xminigrid_program, n, steps, args.repeats,
                                                      args.seed)
        ratio = None if xmg is None else ours["steps_per_s"] / xmg["steps_per_s"]
        rows.append({"batch": n, "steps_per_repeat": steps, "ours": ours, "xminigrid": xmg,
                     "ratio": ratio})
        theirs = "" if xmg is None else \
            f", xminigrid {xmg['steps_per_s']:,.0f}, ratio {ratio:.2f}"
        print(f"batch {n}: ours {ours['steps_per_s']:,.0f} steps/s{theirs}", file=sys.stderr,
              flush=True)

    payload = {
        "benchmark": "env_throughput",
        "created": runio.utc_now(),
        **runio.provenance(),
        "host_cpus": {"cpu_count": os.cpu_count(), "machine": platform.machine()},
        "xminigrid_version": xmg_version,
        "xminigrid_unavailable": xmg_missing,
        "config": {
            "ours": "lsts_jax gridworld nine_rooms 10x10, full-grid observation, labels, "
                    "gymnax auto-reset step",
            "baseline": "xminigrid MiniGrid-DoorKey-8x8, 7x7 egocentric observation, "
                        "GymAutoResetWrapper",
            "actions": f"uniform random over {NUM_ACTIONS}",
            "program": "jit(lax.scan(T steps of vmap(step)))",
            "repeats": args.repeats, "statistic": "median", "seed": args.seed,
            "batch_sizes": args.batch_sizes,
        },
        "results": rows,
    }
    out = args.out or RESULTS / f"env_throughput_{device}.json"
    runio.write_json(str(out), payload)

    print(f"\nenvironment steps per second on {device} ({jax.devices()[0].device_kind}), "
          f"median of {args.repeats}")
    print(f"{'batch':>6} {'T':>6} {'ours':>14} {'xminigrid':>14} {'ratio':>7} "
          f"{'compile ours/xmg (s)':>21}")
    for r in rows:
        xmg = r["xminigrid"]
        print(f"{r['batch']:>6} {r['steps_per_repeat']:>6} {r['ours']['steps_per_s']:>14,.0f} "
              + (f"{'n/a':>14} {'n/a':>7} {r['ours']['compile_s']:>10.2f} / n/a" if xmg is None else
                 f"{xmg['steps_per_s']:>14,.0f} {r['ratio']:>7.2f} "
                 f"{r['ours']['compile_s']:>10.2f} / {xmg['compile_s']:.2f}"))
    print(f"wrote {out}")
    return payload


if __name__ == "__main__":
    main()
