"""The paper's Panda comparison (its learning-curve figure), regenerated: LSTS, DiRL^c and LFS
x trials on the MJX arm pushing two cubes, each with the off-policy HER Student (the paper's
DDPG + HER; `--learner auto` picks it for a continuous domain).

    python benchmarks/bench_panda.py              # GPU: 5 trials, budget 4e6, DiRL's cap 2e6
    python benchmarks/bench_panda.py --small      # a smoke run: 1 trial, 2e3 interactions

Every row runs the settings under which the arm has learnt each edge it learnt (docs/PANDA.md,
"bench_panda's LSTS row with the spots"): the helper spec `achieve near1 ; achieve p1 ;
achieve near2 ; achieve p2` (reach behind a cube, then push it), Panda's default domain options
(the push start, the gripper blocked closed, the pushing spots), 64 envs a trial, 320 batches
of 256 a cycle, target networks every 40 gradient steps and 8 envs acting without exploration
noise (`--her-greedy-envs`). With the paper's spec and HER's defaults no edge was learnt in
1e6 interactions (docs/PANDA.md). Options after these override them: `--spec 'achieve p1 ;
achieve p2'` for the paper's spec, `--reset-mode reached` for DiRL's episode starts.
benchmarks/bench_panda_spots.sh runs one row at a time through GPU calls of 10 minutes.

Interactions to a converged policy set, final whole-task success, curves and time-to-threshold
at 90 % (LSTS against DiRL^c: the paper reads 5e5 off its curves; `--threshold` sets it, since
LSTS stops each of the four edges at eta = 0.93 and its whole task may stay below 90 %). MJX on
a CPU compiles for minutes and steps slowly, so --small only shows that the pipeline runs.
Writes benchmarks/results/bench_panda_<device>[_small].{json,md,png}; needs the `mjx` extra.
"""

from __future__ import annotations

try:
    from benchmarks.paper_table import Table, main
except ImportError:      # run as a script: benchmarks/ itself is on the path
    from paper_table import Table, main

SETTINGS = ("--spec", "achieve near1 ; achieve p1 ; achieve near2 ; achieve p2",
            "--domain-options", "start=push,gripper=closed,spots=true", "--num-envs", "64",
            "--her-batches", "320", "--her-batch-size", "256", "--her-target-every", "40",
            "--her-greedy-envs", "8", "--eval-episodes", "64")

PANDA = Table(
    name="bench_panda", domain="panda",
    rows={m: (m, SETTINGS) for m in ("lsts", "dirl_c", "lfs")},
    paper={},            # the paper gives curves only
    small=(1, 2e3, 1e3), full=(5, 4e6, 2e6), title="Panda push", threshold=0.9,
    paper_note="curves only (10 trials, PyBullet, DDPG + HER); LSTS reaches its threshold 5e5 "
               "interactions before DiRL^c, the best baseline.")

if __name__ == "__main__":
    main(PANDA)
