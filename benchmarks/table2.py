"""Table 2 of the paper, regenerated: search and rescue (24 DAG paths), one shared Student.

The paper's rows (LSTS, LFS, GSRS, QRM, TSCL) plus LSTS^ct, DiRL and DiRL^c, and LSTS on the
same spec with `any_order` written out as the plain `or` of its 24 orderings
(`lsts_expanded`, `--any-order expanded`: 120 sub-tasks against the lattice's 33), where the
discard rule has the most to prune.

    python benchmarks/table2.py            # GPU scale: 10 trials, budget 5e7
    python benchmarks/table2.py --small    # this CPU: 2 trials, budget 5e5

At full size the table runs on the hall-key variant of the building with whole sub-task
episodes (`--domain-options key=hall --chunk-updates 16`, its `setting`): the only setting in
which LSTS completed the task on the CPU (9 of 10 trials, at (11.32 +- 1.70)e6 over the nine;
docs/RESULTS.md, "LSTS on the hall-key variant"). On the default map, with the key in the far
corner, no door edge after the extinguisher has a random success (docs/SEARCH_RESCUE.md) and
none of LSTS's 14 CPU trials learnt the task, so a table there compares zeros; it stays one
option away (`--domain-options key=corner --chunk-updates 1 --tag corner`). `--small` keeps
the default map and teacher step: at its budget no row learns the task on either map, and it
only shows that every row runs.

Writes benchmarks/results/table2_<device>[_small].{json,md,png}; benchmarks/paper_table.py says
what is in them and how `--reuse` gathers a table over several calls. Any further option goes
to every run (as `python -m lsts_jax.run` options).
"""

from __future__ import annotations

try:
    from benchmarks.paper_table import PLAIN_ROWS, Table, main
except ImportError:      # run as a script: benchmarks/ itself is on the path
    from paper_table import PLAIN_ROWS, Table, main

TABLE2 = Table(
    name="table2", domain="search_rescue",
    rows={**PLAIN_ROWS, "lsts_expanded": ("lsts", ("--any-order", "expanded"))},
    # the paper's Table 2 (interactions mean, sd, success); the whole-task methods spent 5e7
    paper={"lsts": (8.61e6, 0.12e6, "0.87 +- 0.04"), "lfs": (None, None, "0 +- 0 at 5e7"),
           "gsrs": (None, None, "0.05 +- 0.04 at 5e7"), "qrm": (None, None, "0.05 +- 0.04 at 5e7"),
           "tscl": (None, None, "0 +- 0 at 5e7")},
    small=(2, 5e5, 1e5), full=(10, 5e7, 5e5), title="Search and rescue",
    setting=("--domain-options", "key=hall", "--chunk-updates", "16"))

if __name__ == "__main__":
    main(TABLE2)
