#!/usr/bin/env bash
# Runs benchmark commands on the GPU machine (the `device` tool) from a copy of the checkout.
#
# The GPU image lacks gymnax (and mujoco, mujoco-mjx, brax); they travel as wheels under .whl/
# (`make gpu-wheels`: benchmarks/gpu_wheels.sh, with the package's own wheel in .whl/pkg). Each
# argument is one command, run from a copy of benchmarks/ outside the checkout so that
# `lsts_jax` resolves to the installed wheel. The device returns at most 8 files, so every file
# the commands write under benchmarks/results/ and every runs/*/*/table_row.json goes into one
# archive, $OUT/results.tgz, refreshed every minute and after each command; each command runs
# under `timeout` with what is left of GPU_DEADLINE seconds (default 570), so one cut off keeps
# what came before, and a call the device itself cuts off returns the last minute's archives.
# Checkpoints of table rows still running go to $OUT as one archive per row in parts of 15 MB
# (the device returns files of at most 16 MiB) with a manifest, smallest row first up to
# CHECKPOINT_MB, the rest through further calls on the same warm machine
# (benchmarks/checkpoint_parts.py says how); merge every call's returned folder into .resume/
# (ignored; name it in carry) with `python -m benchmarks.checkpoint_parts take .resume DIR...`
# and the next call's `--reuse` picks the rows up there: more parts than a call carries go in
# through staging calls, `bash benchmarks/gpu_run.sh` with no command. On a machine kept warm
# between calls, runs/ stays from the call before (benchmarks/gpu_workdir.sh).
#
#   bash benchmarks/gpu_run.sh "python3 -m benchmarks.bench_student --gpu" \
#                              "python3 -m benchmarks.bench_lsts"
set -u
deadline=$(( $(date +%s) + ${GPU_DEADLINE:-570} ))
# The commands run the wheel's code, not the carried tree's: refuse before spending the call.
if ! ls .whl/pkg/*.whl >/dev/null 2>&1; then
    echo "gpu_run.sh: no package wheel in .whl/pkg: run make gpu-wheels and carry .whl/pkg" >&2
    exit 1
fi
if [ "$(cat .whl/pkg/SOURCE 2>/dev/null)" != "$(bash "$(dirname "$0")/source_hash.sh")" ]; then
    echo "gpu_run.sh: .whl/pkg was built from other sources than this tree's:" \
         "run make gpu-wheels" >&2
    exit 1
fi
# A warm machine may still hold an earlier call's install (its /tmp is kept while it is held):
# then a later call can leave .whl/mjx (37 MB) out of its carry, making room for a Panda
# checkpoint in .resume/. Said here so that the logs show whether it happens.
for p in mujoco gymnax; do
    [ -d "/tmp/site/$p" ] && echo "=== /tmp/site already holds $p (an earlier call's install)"
done
# One wheel per file name: the mjx set repeats some of the gridworld set.
WHEELS=$(ls .whl/gridbench/*.whl .whl/mjx/*.whl .whl/pkg/*.whl 2>/dev/null \
         | awk -F/ '!seen[$NF]++')
# shellcheck disable=SC2086
python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
    --target /tmp/site $WHEELS || exit 1
# the persistent compilation cache: rows of a table that build the same program compile once
export PYTHONPATH=/tmp/site PYTHONUNBUFFERED=1 JAX_COMPILATION_CACHE_DIR=/tmp/jax-cache
# GPU_DETERMINISTIC=1: no autotuning and deterministic kernels, so that a seed gives the same
# numbers in every call (without it the 1e7 and 5e7 Table 1 runs differed: docs/RESULTS.md).
# Not yet measured: its cost; it refuses max-pool gradients (the CNN torso).
if [ "${GPU_DETERMINISTIC:-0}" = 1 ]; then
    export XLA_FLAGS="${XLA_FLAGS:-} --xla_gpu_deterministic_ops=true"
fi
# /tmp/b: benchmarks/, the runs/ of an earlier call on this warm machine, and .resume/'s
# archives (finished rows, checkpoints of cut-off ones): benchmarks/gpu_workdir.sh
. "$(dirname "$0")/gpu_workdir.sh"
# No command: a staging call, which brings the checkpoint parts it carries in .resume/ into the
# warm machine's inbox, for a later call to unpack (more parts than one call carries)
if [ $# -eq 0 ]; then stage_parts; exit; fi
prepare_work || exit 1
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
out=${OUT:-/tmp/out} && mkdir -p "$out"

# collect [final]: the returned archives (benchmarks/gpu_collect.sh)
. "$(dirname "$0")/gpu_collect.sh"

# collect every minute until TERM. bash runs the trap only once a command under way has ended,
# so a stop never leaves a collect half-done beside the final one; `wait` on the sleep lets
# the trap run at once between collects.
collect_every_minute() {
    trap 'kill "$nap" 2>/dev/null; exit 0' TERM
    while true; do sleep 60 & nap=$!; wait "$nap"; collect; done
}

status=0
for cmd in "$@"; do
    left=$(( deadline - $(date +%s) ))
    if [ "$left" -le 10 ]; then echo "=== no time left for: $cmd"; status=124; continue; fi
    echo "=== $cmd (at most $left s)"
    start=$(date +%s)
    # while it runs, in case the device's own limit cuts the call short
    collect_every_minute & collector=$!
    (cd "$work" && timeout "$left" bash -c "$cmd") || status=$?
    kill "$collector" 2>/dev/null; wait "$collector" 2>/dev/null
    echo "=== took $(( $(date +%s) - start )) s (status $status)"
    collect final
done
# how large the compilation cache grew: whether carrying it to a later session's cold first
# call (minutes of compiles for eight rows in session 37) would fit the 64 MiB a call carries
cache_mb=$(du -sm /tmp/jax-cache 2>/dev/null | cut -f1)
cache_files=$(find /tmp/jax-cache -type f 2>/dev/null | wc -l)
echo "=== compilation cache: $cache_mb MB in $cache_files files"
exit $status
