"""bench_panda's comparison on the planar surrogate of Panda push (`--domain planar_push`):
LSTS, DiRL^c and LFS x 5 trials with the HER Student, on a CPU in about an hour (--jobs 3;
64 min on 2 cores).

    python benchmarks/bench_planar_push.py --jobs 3   # 5 trials, budget 2.5e6 (CPU)
    python benchmarks/bench_planar_push.py --small    # a smoke run: 1 trial, 2e3 interactions

MJX is too slow on a CPU to learn the arm there, and no GPU probe of the arm has learnt yet
(docs/PANDA.md); the surrogate shares the arm task's geometry and rules (envs/panda/layout.py)
and asks of the methods what bench_panda asks. Every row runs the settings under which the
surrogate first learnt the whole task (docs/PANDA.md, "Planar push"): the helper spec
`achieve near1 ; achieve p1 ; achieve near2 ; achieve p2` (the pusher reaches behind a cube,
then pushes it), 8 envs and a 64x64 HER network (256-wide networks need about half the
interactions, docs/PANDA.md, but several times the CPU time per interaction; LFS's row alone
would take about five hours). Time-to-threshold at 50 % whole-task
success, not bench_panda's 90 %: LSTS stops training an edge once it converges, and its
converged trials of the 1.5e6 run ended at 0.75-0.87 from S0, so no mean curve crosses 90 %
(`--threshold` sets it). DiRL^c runs at bench_panda's edge cap, 5e5, too short for `p1` in
four of five trials; with `--edge-budget 1e6` it converges as fast as LSTS (docs/PANDA.md),
so the rows compare the methods at the arm benchmark's settings, not DiRL^c at its best. Writes
benchmarks/results/bench_planar_push_<device>[_small].{json,md,png}.
"""

from __future__ import annotations

import dataclasses

try:
    from benchmarks.bench_panda import PANDA
    from benchmarks.paper_table import main
except ImportError:      # run as a script: benchmarks/ itself is on the path
    from bench_panda import PANDA
    from paper_table import main

SETTINGS = ("--spec", "achieve near1 ; achieve p1 ; achieve near2 ; achieve p2",
            "--num-envs", "8", "--her-hidden", "64,64")

PLANAR_PUSH = dataclasses.replace(
    PANDA, name="bench_planar_push", domain="planar_push",
    rows={name: (m, SETTINGS) for name, (m, _) in PANDA.rows.items()},  # not the arm's own
    full=(5, 2.5e6, 5e5), title="Planar push (Panda surrogate)", threshold=0.5,
    paper_note="no paper numbers: the surrogate is this project's (the paper's Panda figure: "
               "LSTS reaches its threshold 5e5 interactions before DiRL^c).")

if __name__ == "__main__":
    main(PLANAR_PUSH)
