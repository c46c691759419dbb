#!/usr/bin/env bash
# A Panda probe (docs/PANDA.md, "With the gripper blocked, HER learns to push on the arm"
# and "With 8 greedy envs, `p1` converges on the arm"): session 38's helper-spec probe from
# the push start with the gripper blocked and the targets updated every 40 gradient steps,
# which learnt `p1` to a training success of 0.7 but never converged it, now with 8 of its 64
# envs acting without exploration noise and alone filling the convergence window
# (--her-greedy-envs 8). Alone on the GPU (two probes side by side ran at about a third of
# the speed each). LSTS, 2 trials, budget 3e6. Session 40 ran it: `p1` converged in both
# trials, `near2` was then the slow edge.
#
#   bash benchmarks/gpu_run.sh "bash benchmarks/panda_probe_greedy.sh 540"
#   bash benchmarks/gpu_run.sh "bash benchmarks/panda_probe_greedy.sh 540 spots"
#
# The run lives under runs/, whence gpu_run.sh returns its checkpoint (28 MB for two trials
# at 1.9e6 interactions, 49 MB at 3e6) in parts (benchmarks/checkpoint_parts.py); its config,
# metrics and summary are copied to benchmarks/results/<name>/ (in results.tgz), its console
# output to the .log beside. With the returned files in .resume/ the same command resumes it:
# on a warm machine that still holds /tmp/site (gpu_run.sh says so), carry .whl/gridbench,
# .whl/pkg and .resume without .whl/mjx, or the call carries more than 64 MiB.
#
# $1: seconds the probe may run (default 540); cut off, it keeps what it wrote.
# $2: `spots` for the same probe with the pushing spots in the observation, so that HER
# relabels the near edges too (--domain-options ...,spots=true; session 40 ran the probe
# without and found `near2` the slow edge: docs/PANDA.md), under the name ..._greedy8_spots.
set -u
name=panda_probe_push_near_spec_closed_t40_greedy8 options=start=push,gripper=closed
case "${2:-}" in   # spots named either way: Panda's default is on since session 41
    "") options=$options,spots=false ;;
    spots) name=${name}_spots options=$options,spots=true ;;
    *) echo "panda_probe_greedy.sh: the variant must be empty or spots, got '$2'" >&2; exit 2 ;;
esac
run=runs/$name kept=benchmarks/results/$name
mkdir -p "$kept"
if [ -f "$run/checkpoints/last.pkl" ]; then
    [ -f "$kept/metrics.jsonl" ] && cp "$kept/metrics.jsonl" "$run/"
    what=(--resume "$run")
else
    what=(--domain panda --domain-options "$options"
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
