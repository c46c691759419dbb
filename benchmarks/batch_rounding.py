"""Which trial-batch sizes compute a trial's chunk alike: the measurement behind
docs/ARCHITECTURE.md's "A trial's numbers depend on its batch's size".

    python -m benchmarks.batch_rounding --tag grid_ppo -- --domain gridworld --map key_corridor
    python -m benchmarks.batch_rounding --tag planar_her_3x256 -- --domain planar_push \\
        --spec 'achieve near1 ; achieve p1 ; achieve near2 ; achieve p2' --num-envs 8 \\
        --her-hidden 256,256,256

Everything after ``--`` is a `python -m lsts_jax.run` command line (``--trials`` sets the full
batch, default 5). The run trains ``--steps`` teacher steps, so that the networks and buffers
are not at their initial values; then one training chunk runs from that carry for the full
batch and for every smaller batch of its first trials (what compaction leaves when the last
trials finish first), and trial 0's carry after each is compared with the full batch's. XLA
compiles a vmapped program per batch size and may round a size's arithmetic differently; RL
amplifies any difference, so a trial repeats across runs of other trial counts only where this
table says "equal". Writes benchmarks/results/batch_rounding_<device>_<tag>.json (config,
versions, device) and prints a table.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from lsts_jax import runio
from lsts_jax.config import parse_config
from lsts_jax.trainer import Run

RESULTS = Path(__file__).resolve().parent / "results"


def _rows(run: Run, sizes) -> list[dict]:
    """Trial 0's carry after one chunk at each batch size against the full batch's."""
    carry, plans = jax.device_get(run.carry), jax.device_get(run._plans())

    def chunk(n):
        def take(tree):
            return jax.tree.map(lambda x: jnp.asarray(np.asarray(x)[:n]), tree)
        return jax.device_get(run._chunk(True, run._sharding(n))(take(carry), take(plans))[0])

    full = jax.tree.leaves(chunk(run.cfg.trials))
    rows = []
    for n in sizes:
        diffs = [float(np.max(np.abs(np.asarray(a[0], float) - np.asarray(b[0], float)),
                              initial=0.0)) for a, b in zip(jax.tree.leaves(chunk(n)), full)]
        rows.append({"batch": n, "max_abs_diff": max(diffs),
                     "leaves_differing": sum(d > 0 for d in diffs), "leaves": len(diffs)})
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tag", required=True, help="names the result file")
    ap.add_argument("--steps", type=int, default=3, help="teacher steps before the comparison")
    ap.add_argument("run_args", nargs=argparse.REMAINDER,
                    help="after --: the lsts_jax.run options of the batch measured")
    args = ap.parse_args(argv)
    run_args = [a for a in args.run_args if a != "--"]
    if "--trials" not in run_args:
        run_args += ["--trials", "5"]
    with tempfile.TemporaryDirectory() as tmp:
        cfg, _ = parse_config(run_args + ["--out", tmp, "--progress", "false",
                                          "--checkpoint-every", "0"])
        run = Run(cfg)
        run.train(stop_after=args.steps)
        rows = _rows(run, range(1, cfg.trials))
    print(f"trial 0 after one chunk, against the batch of {cfg.trials}:")
    print("| batch | max abs diff | leaves differing |")
    print("|---:|---:|---:|")
    for r in rows:
        same = "equal" if r["leaves_differing"] == 0 else f"{r['leaves_differing']} / {r['leaves']}"
        print(f"| {r['batch']} | {r['max_abs_diff']:.3g} | {same} |")
    out = RESULTS / f"batch_rounding_{runio.device_tag()}_{args.tag}.json"
    created = runio.utc_now()
    runio.write_json(str(out), {"benchmark": "batch_rounding", "created": created,
                                "config": {"run_args": run_args, "steps": args.steps,
                                           "run": cfg.to_dict()},
                                **runio.provenance(), "rows": rows})
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
