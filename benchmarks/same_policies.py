"""Which policies two runs trained alike: their last checkpoints compared policy by policy, bit
for bit.

Why: some methods are one process until a known point. On a single-path spec LSTS and DiRL^c
train the same edge in the same chunks until the first edge converges, where DiRL^c spends
chunks evaluating it (frozen) and LSTS goes on to the next edge. Whether a later difference
between their results comes from the learning or only from the random streams parting then is
a question about the networks, and these are in the checkpoints: the tool rebuilds each run's
carry (lsts_jax.checkpoints stores it against the initial carry, rebuilt from the run's
config) and prints, per trial and policy, whether its networks and observation normaliser
are the same bits in both runs, and else which leaf differs first, and how many optimiser
steps each took. (Optimiser moments and HER's targets are not compared: a checkpoint stores a
frozen policy's as they began, and one run may have frozen a policy the other still trains.)

    python -m benchmarks.same_policies RUN_A RUN_B [--json FILE]

(RUN_A, RUN_B: run folders with checkpoints/last.pkl; `--json` also writes the rows with both
runs' configs and this machine's provenance.)

Runs with other trial seeds, another Student or other networks have nothing to compare: the
tool says so in one sentence and exits 1.
"""

from __future__ import annotations

import argparse
import sys

import jax
import numpy as np

from lsts_jax import runio
from lsts_jax.checkpoints import bits
from lsts_jax.config import RunConfig
from lsts_jax.trainer import Run

# the carry fields that define a policy's actions, one entry per policy (leaves [trials,
# policies, ...]); the optimiser state only for its step count
PER_POLICY = ("params", "norm")


def load(run_dir: str):
    """(the Run rebuilt from `run_dir`'s config, its last checkpoint's state)."""
    run = Run(RunConfig.of_run(run_dir))
    return run, run.read_checkpoint(run_dir)


def policy_leaves(carry, trial: int, policy: int, fields=PER_POLICY) -> dict:
    """{leaf path: the trial's and policy's slice} over the carry's per-policy `fields`."""
    out = {}
    for field in fields:
        if hasattr(carry, field):
            for path, leaf in jax.tree_util.tree_leaves_with_path(getattr(carry, field)):
                out[field + jax.tree_util.keystr(path)] = np.asarray(leaf)[trial, policy]
    return out


def steps_taken(leaves: dict) -> int | None:
    """The optimiser's step count of one policy (optax's Adam `count`), where it has one."""
    counts = [int(v) for k, v in leaves.items() if k.startswith("opt_state") and
              k.endswith(".count")]
    return max(counts) if counts else None


def compare(a, b) -> list[dict]:
    """Per trial and policy: identical or not, the first differing leaf, both step counts."""
    (run_a, state_a), (run_b, state_b) = a, b
    if run_a.trial_seeds != run_b.trial_seeds:
        raise ValueError("the runs have other trial seeds: their policies never started alike")
    view = run_a.view
    rows = []
    for t, seed in enumerate(run_a.trial_seeds):
        for k in range(view.num_policies):
            la = policy_leaves(state_a["carry"], t, k)
            lb = policy_leaves(state_b["carry"], t, k)
            if la.keys() != lb.keys() or any(la[n].shape != lb[n].shape for n in la):
                raise ValueError("the runs' policies have other shapes (another Student or "
                                 "other networks): nothing to compare")
            differs = [n for n in la if not np.array_equal(bits(la[n]), bits(lb[n]))]
            name = view.task_name(k) if view.num_policies == view.num_tasks else "shared"
            steps = [steps_taken(policy_leaves(state["carry"], t, k, ("opt_state",)))
                     for state in (state_a, state_b)]
            rows.append({"trial": t, "seed": seed, "policy": name, "identical": not differs,
                         "first_difference": differs[0] if differs else None,
                         "steps": steps})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.same_policies",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs=2, metavar="RUN", help="two run folders with checkpoints")
    ap.add_argument("--json", help="also write the comparison here (JSON)")
    args = ap.parse_args(argv)
    try:
        loaded = [load(r) for r in args.runs]
        rows = compare(*loaded)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    steps = [s["step"] for _, s in loaded]
    print(f"checkpoints at teacher step {steps[0]} ({args.runs[0]}) and {steps[1]} "
          f"({args.runs[1]})")
    print("| trial | policy | bit-identical | first leaf that differs | optimiser steps |")
    print("|---:|---|---|---|---|")
    for r in rows:
        print(f"| {r['trial']} | {r['policy']} | {'yes' if r['identical'] else 'no'} | "
              f"{r['first_difference'] or ''} | {r['steps'][0]} / {r['steps'][1]} |")
    if args.json:
        runio.write_json(args.json, {
            "runs": [{"dir": d, "step": s["step"], "config": s["config"]}
                     for d, (_, s) in zip(args.runs, loaded)],
            "rows": rows, **runio.provenance()})
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
