#!/usr/bin/env bash
# bench_panda's rows on the arm, one at a time, with the settings every converged arm probe used
# (benchmarks/bench_panda.py's SETTINGS since session 43; docs/PANDA.md, "bench_panda's LSTS row
# with the spots"): the helper spec, the push start, the gripper blocked closed, the pushing
# spots in the observation, 64 envs, 320 batches of 256, targets every 40 gradient steps, 8
# greedy envs; bench_panda's budget of 4e6 by default and DiRL's edge budget 2e6 for every row,
# so that rows of several calls, seeds and sessions gather into one table (`python -m
# benchmarks.bench_panda --reuse --out runs/<name>` with the row's mode options) or pool
# (`python -m benchmarks.pool_rows`); on whichever of an H100 or an H200 comes (`kind`
# nvidia-h200): interaction counts compare across cards, and a table or pool of rows from both
# is named gpu-h100-h200 and says which row (or resumed part of one) ran on which.
# One row per call chain, alone on the GPU:
#
#   bash benchmarks/gpu_run.sh "bash benchmarks/bench_panda_spots.sh chain lsts 1 3"
#   bash benchmarks/gpu_run.sh "bash benchmarks/bench_panda_spots.sh reached lsts"
#
# $1: reset mode, chain (the paper's) or reached (DiRL's: an edge's episodes start from stored
#     states that reached its source node, so `p2`'s do not first walk the three edges before
#     it; the last 1024 per node, lsts_jax/episodes.py); $2: the row (lsts, dirl_c, lfs);
#     $3: --seed (default 0); $4: trials (default 2); $5: the budget per trial (default 4e6;
#     another adds _budget<it> to the name).
# The row runs under runs/bench_panda[_reached]_rows[_seedN][_budgetB]/<row>/, whence
# gpu_run.sh returns its summary and metrics, and its checkpoint in parts (two trials' at
# 1.76e6 interactions was 54 MB, five trials' about 190 MB at 4e6: benchmarks/checkpoint_parts.py);
# the same command resumes it, on a warm machine from the runs/ the call before left there
# (carry .whl/pkg alone: its /tmp/site holds the rest; benchmarks/gpu_workdir.sh), else from
# .resume/. Console output goes to the .log beside benchmarks/results/<that name>.
set -u
# Named apart from sessions 41-42's rows (bench_panda_helper_spots[_reached]_rows), which ran
# the same settings as options of the command line, so their keys differ, and reached mode's
# with the ring of 64 states per node it then had.
case "${1:-}" in
    chain) mode=() name=bench_panda_rows ;;
    reached) mode=(--reset-mode reached) name=bench_panda_reached_rows ;;
    *) echo "bench_panda_spots.sh: the reset mode must be chain or reached, got '${1:-}'" >&2
       exit 2 ;;
esac
case "${2:-}" in
    lsts | dirl_c | lfs) ;;
    *) echo "bench_panda_spots.sh: the row must be lsts, dirl_c or lfs, got '${2:-}'" >&2
       exit 2 ;;
esac
seed=${3:-0} trials=${4:-2} budget=${5:-4e6}
if ! [[ "$seed" =~ ^[0-9]+$ && "$trials" =~ ^[1-9][0-9]*$ ]]; then
    echo "bench_panda_spots.sh: the seed and trial count must be whole numbers," \
         "got '$seed' and '$trials'" >&2
    exit 2
fi
if ! [[ "$budget" =~ ^[1-9][0-9]*(\.[0-9]+)?(e[0-9]+)?$ ]]; then
    echo "bench_panda_spots.sh: the budget must be a positive number like 6e6, got '$budget'" >&2
    exit 2
fi
[ "$budget" = 4e6 ] || name=${name}_budget$budget
# seed 0 passes no --seed, as session 41's first LSTS row ran (a table compares run options)
seeding=()
[ "$seed" = 0 ] || { name=${name}_seed$seed; seeding=(--seed "$seed"); }
mkdir -p benchmarks/results
python3 -m benchmarks.bench_panda --methods "$2" --trials "$trials" --budget "$budget" \
    --reuse --rows-only --out "runs/$name" "${seeding[@]}" "${mode[@]}" \
    2>&1 | tee -a "benchmarks/results/$name.log"
exit "${PIPESTATUS[0]}"
