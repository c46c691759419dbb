"""The paper's Panda comparison (its learning-curve figure), regenerated: LSTS, DiRL^c and LFS
x trials on the MJX arm pushing two cubes, each with the off-policy HER Student (the paper's
DDPG + HER; `--learner auto` picks it for a continuous domain).

    python benchmarks/bench_panda.py              # GPU: 5 trials, budget 2e6
    python benchmarks/bench_panda.py --small      # a smoke run: 1 trial, 2e3 interactions

Interactions to a converged policy set, final whole-task success, curves and time-to-threshold
at 90 % (LSTS against DiRL^c: the paper reads 5e5 off its curves). MJX on a CPU compiles for
minutes and steps slowly, so --small only shows that the pipeline runs. Writes
benchmarks/results/bench_panda_<device>[_small].{json,md,png}; needs the `mjx` extra.
"""

from __future__ import annotations

try:
    from benchmarks.paper_table import Table, main
except ImportError:      # run as a script: benchmarks/ itself is on the path
    from paper_table import Table, main

PANDA = Table(
    name="bench_panda", domain="panda",
    rows={m: (m, ()) for m in ("lsts", "dirl_c", "lfs")},
    paper={},            # the paper gives curves only
    small=(1, 2e3, 1e3), full=(5, 2e6, 5e5), title="Panda push", threshold=0.9,
    paper_note="curves only (10 trials, PyBullet, DDPG + HER); LSTS reaches its threshold 5e5 "
               "interactions before DiRL^c, the best baseline.")

if __name__ == "__main__":
    main(PANDA)
