"""The paper's Panda comparison (its learning-curve figure), regenerated: LSTS, DiRL^c and LFS
x trials on the MJX arm pushing two cubes, each with the off-policy HER Student (the paper's
DDPG + HER; `--learner auto` picks it for a continuous domain).

    python benchmarks/bench_panda.py --reset-mode reached  # GPU: 5 trials, budget 4e6, cap 2e6
    python benchmarks/bench_panda.py --small               # smoke run: 1 trial, 2e3 interactions

Every row runs `--preset panda`'s settings (lsts_jax/presets.py), under which LSTS learnt the
arm's task in 5 of 5 trials (docs/PANDA.md, "bench_panda's LSTS row: five trials"): the helper
spec `achieve near1 ; achieve p1 ; achieve near2 ; achieve p2` (reach behind a cube, then push
it), Panda's default domain options (the push start, the gripper blocked closed, the pushing
spots), 64 envs a trial, 320 batches of 256 a cycle, target networks every 40 gradient steps
and 8 envs acting without exploration noise (`--her-greedy-envs`). With the paper's spec and
HER's defaults no edge was learnt in 1e6 interactions (docs/PANDA.md). Options after these
override them: `--spec 'achieve p1 ; achieve p2'` for the paper's spec, `--reset-mode reached`
for DiRL's episode starts (the preset's; `make bench-panda` passes it).
benchmarks/bench_panda_spots.sh runs one row at a time through GPU calls of 10 minutes.

Interactions to a converged policy set, final whole-task success, curves and time-to-threshold
at 90 % (LSTS against DiRL^c: the paper reads 5e5 off its curves; `--threshold` sets it), and
the first crossings of 50 % beside it (the table's `also_at`; `--also-at` names others), since
LSTS stops each of the four edges at eta = 0.93 and its whole task stays below 90 % (0.62-0.74
in the five trials on the H100). MJX on a CPU compiles for minutes and steps slowly, so
--small only shows that the pipeline runs.
Writes benchmarks/results/bench_panda_<device>[_small].{json,md,png}; needs the `mjx` extra.
"""

from __future__ import annotations

from lsts_jax.presets import as_flags, preset

try:
    from benchmarks.paper_table import Table, main
except ImportError:      # run as a script: benchmarks/ itself is on the path
    from paper_table import Table, main

# `--preset panda`'s options but those the table sets itself (the domain, the budgets) or
# takes as a run option (the reset mode: `--reset-mode reached` for the preset's, which
# `make bench-panda` passes), so that rows of either mode gather under their own key.
SETTINGS = as_flags({k: v for k, v in preset("panda").items()
                     if k not in ("domain", "budget", "edge_budget", "reset_mode")})

PANDA = Table(
    name="bench_panda", domain="panda",
    rows={m: (m, SETTINGS) for m in ("lsts", "dirl_c", "lfs")},
    paper={},            # the paper gives curves only
    small=(1, 2e3, 1e3), full=(5, 4e6, 2e6), title="Panda push", threshold=0.9, also_at=(0.5,),
    paper_note="curves only (10 trials, PyBullet, DDPG + HER); LSTS reaches its threshold 5e5 "
               "interactions before DiRL^c, the best baseline.")

if __name__ == "__main__":
    main(PANDA)
