"""The paper's TurtleBot comparison (its learning-curve figure), regenerated: LSTS, LSTS^ct,
DiRL^c and LFS x trials on the partially observable arena, one shared Student.

    python benchmarks/bench_turtlebot.py            # GPU scale: 10 trials, budget 2e7
    python benchmarks/bench_turtlebot.py --small    # this CPU: 2 trials, budget 2e6

Interactions to a converged policy set, final whole-task success, curves and time-to-threshold
at 95 % (LSTS against the best baseline; the paper reads 2e6 between LSTS and DiRL^c off its
curves). Writes benchmarks/results/bench_turtlebot_<device>[_small].{json,md,png};
benchmarks/paper_table.py says what is in them. Any further option goes to every run, e.g.
`--domain-options frames=4` (a frame stack) or `--domain-options observation=depth`.
"""

from __future__ import annotations

try:
    from benchmarks.paper_table import Table, main
except ImportError:      # run as a script: benchmarks/ itself is on the path
    from paper_table import Table, main

TURTLEBOT = Table(
    name="bench_turtlebot", domain="turtlebot",
    rows={m: (m, ()) for m in ("lsts", "lsts_ct", "dirl_c", "lfs")},
    paper={},            # the paper gives curves only
    small=(2, 2e6, 5e5), full=(10, 2e7, 1e6), title="TurtleBot",
    paper_note="curves only (10 trials, PyBullet); LSTS reaches its threshold 2e6 "
               "interactions before DiRL^c, the best baseline; LSTS^ct is faster still.")

if __name__ == "__main__":
    main(TURTLEBOT)
