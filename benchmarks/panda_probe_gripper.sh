#!/usr/bin/env bash
# The Panda helper-spec probe from the push start with the gripper blocked closed, under two HER
# update schemes side by side on one GPU (docs/PANDA.md, "The gripper decides the push"):
# session 36's 80 batches of 2,048 with one target update per cycle, which learnt `p1` to 0.2
# with the paper's binary gripper, and session 37's 320 batches of 256 with a target update
# every 40, which learnt `near1` 2-3x faster and `p1` not at all. Each gets 2 trials of LSTS and
# writes benchmarks/results/panda_probe_push_near_spec_closed{,_t40}/ and its progress to the
# .log beside it. The GPU steps these latency-bound programs side by side (Table 1 runs eight
# processes), so the two cost about one call; memory is not preallocated, so both fit.
#
#   bash benchmarks/gpu_run.sh "bash benchmarks/panda_probe_gripper.sh 480"
#
# $1: seconds each probe may run (default 480); a probe cut off keeps its metrics.jsonl.
set -u
limit=${1:-480}
export XLA_PYTHON_CLIENT_PREALLOCATE=false
probe() {  # name, then HER options
    local out=benchmarks/results/$1
    shift
    timeout "$limit" python3 -m lsts_jax.run --domain panda \
        --domain-options start=push,gripper=closed,spots=false \
        --spec 'achieve near1 ; achieve p1 ; achieve near2 ; achieve p2' --method lsts \
        --trials 2 --budget 1.5e6 --num-envs 64 --progress true --eval-episodes 64 \
        --out "$out" "$@" > "$out.log" 2>&1
    echo "$out: status $?"
}
probe panda_probe_push_near_spec_closed --her-batches 80 --her-batch-size 2048 &
probe panda_probe_push_near_spec_closed_t40 --her-batches 320 --her-batch-size 256 \
    --her-target-every 40 &
wait
for log in benchmarks/results/panda_probe_push_near_spec_closed*.log; do
    echo "== $log"; tail -c 400 "$log" | tr '\r' '\n' | tail -n 3
done
