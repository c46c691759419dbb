#!/usr/bin/env bash
# The next Panda probe (docs/PANDA.md, "With the gripper blocked, HER learns to push on the
# arm"): session 38's helper-spec probe from the push start with the gripper blocked and the
# targets updated every 40 gradient steps, which learnt `p1` to a training success of 0.7 but
# never converged it, now with 8 of its 64 envs acting without exploration noise and alone
# filling the convergence window (--her-greedy-envs 8). Alone on the GPU (two probes side by
# side ran at about a third of the speed each). LSTS, 2 trials, budget 3e6.
#
#   bash benchmarks/gpu_run.sh "bash benchmarks/panda_probe_greedy.sh 540"
#
# The run lives under runs/, whence gpu_run.sh returns its checkpoint (about 28 MB for two
# trials) as checkpoints.tgz.partNN; its config, metrics and summary are copied to
# benchmarks/results/panda_probe_push_near_spec_closed_t40_greedy8/ (in results.tgz), its
# console output to the .log beside. With both archives in .resume/ the same command
# resumes it: on a warm machine that still holds /tmp/site (gpu_run.sh says so), carry
# .whl/gridbench, .whl/pkg and .resume without .whl/mjx, or the call carries more than 64 MiB.
#
# $1: seconds the probe may run (default 540); cut off, it keeps what it wrote.
set -u
name=panda_probe_push_near_spec_closed_t40_greedy8
run=runs/$name kept=benchmarks/results/$name
mkdir -p "$kept"
if [ -f "$run/checkpoints/last.pkl" ]; then
    [ -f "$kept/metrics.jsonl" ] && cp "$kept/metrics.jsonl" "$run/"
    what=(--resume "$run")
else
    what=(--domain panda --domain-options start=push,gripper=closed
          --spec 'achieve near1 ; achieve p1 ; achieve near2 ; achieve p2' --method lsts
          --trials 2 --budget 3e6 --num-envs 64 --progress true --eval-episodes 64
          --her-batches 320 --her-batch-size 256 --her-target-every 40 --her-greedy-envs 8
          --out "$run")
fi
# the run's small files into $kept: every 30 s while it runs, so that a call the device cuts
# off before `timeout` ends (less device time left than asked) still returns the windows up
# to then in results.tgz, and once more at the end
keep() {
    for f in config.json metrics.jsonl summary.json; do
        [ -f "$run/$f" ] && cp "$run/$f" "$kept/"
    done
}
(while sleep 30; do keep; done) & keeper=$!
timeout "${1:-540}" python3 -m lsts_jax.run "${what[@]}" >> "$kept.log" 2>&1
echo "$run: status $?"
kill "$keeper" && wait "$keeper" 2>/dev/null
keep
tail -c 400 "$kept.log" | tr '\r' '\n' | tail -n 3
