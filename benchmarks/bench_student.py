"""Student training throughput: environment interactions per second, PPO updates included.

NineRooms, the easy-key edge (q0 -> q2) in chain mode from S0, for trials x envs-per-trial
configurations. Each configuration compiles once (timed apart), then runs `--chunks` chunks per
repeat; the figure is the median over `--repeats` repeats. Ratios are to the smallest
configuration measured in the same run (1 trial x 16 envs, separate-torso MLP); each size runs
with separate actor and critic torsos (the default) and with one shared torso (`--shared-torso
true`, about 40 % less update compute); the authors' implementation is
quoted by the issue at about 1.1k interactions/s on a 2-core CPU (one env, batch-1 inference),
shown beside ours as a reference, not re-measured here.

    python benchmarks/bench_student.py                 # CPU grid: 1, 10 trials x 16/64/256 envs
    python benchmarks/bench_student.py --gpu           # adds 10 trials x 1024 and 4096 envs
    python benchmarks/bench_student.py --unroll 1 8 32 # Table 1's shape (10 trials x 16 envs)
                                                       # at each scan unroll; ratios to the first

`--unroll` is for the GPU, where a table's small batches are latency-bound: every iteration of a
scan's loop costs kernel launches and a check of the loop condition, so unrolling the rollout,
advantage and minibatch loops can buy speed without changing a number (tests/test_student.py).
It writes student_unroll_<device>.json.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np

from lsts_jax import runio
from lsts_jax.domain import make_domain
from lsts_jax.episodes import GraphView, Plan
from lsts_jax.spec import compile_spec
from lsts_jax.student.ppo import PPOConfig, Student

AUTHORS_CPU = 1.1e3


def measure(trials, envs, torso, shared, chunks, repeats, rollout_len=128, unroll=1):
    domain = make_domain("gridworld")
    compiled = compile_spec(domain.spec, domain.predicates)
    view = GraphView(domain, compiled, allocated=100, reset_mode="chain")
    cfg = PPOConfig(num_envs=envs, rollout_len=rollout_len, updates_per_chunk=1, torso=torso,
                    shared_torso=shared, unroll=unroll)
    student = Student(domain, view, cfg, max_learners=1, max_acting=compiled.graph.depth)
    easy = [i for i, e in enumerate(compiled.graph.edges) if str(e.reach).startswith("easy")][0]
    probs = np.zeros((view.num_nodes, view.num_policies), np.float32)
    probs[0, easy] = 1.0
    trainable = np.zeros(view.num_policies, bool)
    trainable[easy] = True
    plan = Plan(jnp.asarray(probs), jnp.asarray(trainable), jnp.int32(0))
    plans = jax.tree.map(lambda x: jnp.stack([x] * trials), plan)
    keys = jax.random.split(jax.random.PRNGKey(0), trials)
    chunk = student.compiled_chunk()
    t0 = time.perf_counter()
    carry = student.init_trials(keys, plans)
    carry, stats = chunk(carry, plans)
    jax.block_until_ready(stats)
    compile_s = time.perf_counter() - t0
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(chunks):
            carry, stats = chunk(carry, plans)
        jax.block_until_ready(stats)
        rates.append(trials * cfg.chunk_interactions * chunks / (time.perf_counter() - t0))
    success = float(np.asarray(stats.successes[:, easy]).sum()
                    / max(np.asarray(stats.segments[:, easy]).sum(), 1))
    return {"trials": trials, "envs_per_trial": envs, "network": cfg.network,
            "rollout_len": rollout_len, "unroll": unroll,
            "chunk_interactions_per_trial": cfg.chunk_interactions,
            "compile_s": round(compile_s, 2), "interactions_per_s": statistics.median(rates),
            "repeats": rates, "last_chunk_success": success}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--gpu", action="store_true", help="the GPU grid (adds 1024 envs, cnn)")
    ap.add_argument("--chunks", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--unroll", type=int, nargs="+", default=None,
                    help="only 10 trials x 16 envs (Table 1's shape), at each of these unrolls")
    args = ap.parse_args()
    # (trials, envs per trial, torso, shared torso, unroll): both MLPs at every CPU size
    grid = [(t, n, "mlp", shared, 1) for shared in (False, True) for t in (1, 10)
            for n in (16, 64, 256)]
    if args.gpu:
        grid.append((1, 64, "cnn", False, 1))  # on CPUs XLA's convolutions are far too slow
        # (10, 1024, "cnn") is left out: on the H100 (jax 0.11.2) XLA's autotuner hit
        # CUDA_ERROR_ILLEGAL_ADDRESS compiling the vmapped convolutions' backward pass.
        grid += [(10, n, "mlp", shared, 1) for shared in (False, True) for n in (1024, 4096)]
    if args.unroll:
        grid = [(10, 16, "mlp", False, u) for u in args.unroll]
    rows = []
    for trials, envs, torso, shared, unroll in grid:
        r = measure(trials, envs, torso, shared, args.chunks, args.repeats, unroll=unroll)
        rows.append(r)
        print(f"{trials:>3} trials x {envs:>5} envs {r['network']:>18} unroll {unroll:>3}: "
              f"{r['interactions_per_s']:>12,.0f} interactions/s  (compile {r['compile_s']} s)",
              flush=True)
    base = rows[0]["interactions_per_s"]
    for r in rows:
        r["ratio_to_first"] = r["interactions_per_s"] / base
        r["ratio_to_authors_1.1k"] = r["interactions_per_s"] / AUTHORS_CPU
    first = f"{grid[0][0]}x{grid[0][1]} unroll {grid[0][4]}"
    print(f"\n| trials | envs | network | unroll | interactions/s | x ({first}) "
          "| x authors' 1.1k | compile s |")
    print("|---:|---:|---|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['trials']} | {r['envs_per_trial']} | {r['network']} | {r['unroll']} | "
              f"{r['interactions_per_s']:,.0f} | {r['ratio_to_first']:.2f} | "
              f"{r['ratio_to_authors_1.1k']:.1f} | {r['compile_s']} |")
    name = "student_unroll" if args.unroll else "student_throughput"
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results",
                       f"{name}_{runio.device_tag()}.json")
    runio.write_json(out, {"benchmark": name, "domain": "gridworld",
                           "edge": "q0->q2 easy key, chain mode", "seed": 0,
                           "config": vars(args), **runio.provenance(), "rows": rows})
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
