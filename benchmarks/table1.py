"""Table 1 of the paper, regenerated: every method x trials on NineRooms, one shared Student.

    python benchmarks/table1.py            # GPU scale: 10 trials, budget 5e7
    python benchmarks/table1.py --small    # this CPU: 3 trials, budget 5e5, <= 30 min

Writes benchmarks/results/table1_<device>[_small].{json,md,png}; benchmarks/paper_table.py says
what is in them and how `--reuse` gathers a table over several calls. Any further option goes
to every run (as `python -m lsts_jax.run` options).
"""

from __future__ import annotations

try:
    from benchmarks.paper_table import PLAIN_ROWS, Table, main
except ImportError:      # run as a script: benchmarks/ itself is on the path
    from paper_table import PLAIN_ROWS, Table, main

FAILS = (None, None, "0-0.05 at 5e7")
TABLE1 = Table(
    name="table1", domain="gridworld", rows=PLAIN_ROWS,
    # the paper's Table 1: interactions mean, sd, success; None where it gives none
    paper={"lsts": (2.72e6, 0.31e6, 0.96), "lsts_ct": (2.45e6, 0.25e6, None),
           "dirl_c": (4.06e6, 0.37e6, None), "dirl": (5.47e6, 0.40e6, None),
           "qrm": FAILS, "gsrs": FAILS, "tscl": FAILS, "lfs": FAILS},
    small=(3, 5e5, 1e5), full=(10, 5e7, 5e5), title="NineRooms")

if __name__ == "__main__":
    main(TABLE1)
