#!/usr/bin/env bash
# The next Panda probe (docs/PANDA.md, "With the gripper blocked, HER learns to push on the
# arm"): session 38's helper-spec probe from the push start with the gripper blocked and the
# targets updated every 40 gradient steps, which learnt `p1` to a training success of 0.7 but
# never converged it, now with 8 of its 64 envs acting without exploration noise and alone
# filling the convergence window (--her-greedy-envs 8). Alone on the GPU (two probes side by
# side ran at about a third of the speed each). LSTS, 2 trials, budget 3e6; files in
# benchmarks/results/panda_probe_push_near_spec_closed_t40_greedy8/ and its .log.
#
#   bash benchmarks/gpu_run.sh "bash benchmarks/panda_probe_greedy.sh 540"
#
# $1: seconds the probe may run (default 540); cut off, it keeps its metrics.jsonl.
set -u
out=benchmarks/results/panda_probe_push_near_spec_closed_t40_greedy8
timeout "${1:-540}" python3 -m lsts_jax.run --domain panda \
    --domain-options start=push,gripper=closed \
    --spec 'achieve near1 ; achieve p1 ; achieve near2 ; achieve p2' --method lsts \
    --trials 2 --budget 3e6 --num-envs 64 --progress true --eval-episodes 64 \
    --her-batches 320 --her-batch-size 256 --her-target-every 40 --her-greedy-envs 8 \
    --out "$out" > "$out.log" 2>&1
echo "$out: status $?"
tail -c 400 "$out.log" | tr '\r' '\n' | tail -n 3
