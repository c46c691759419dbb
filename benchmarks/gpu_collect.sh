#!/usr/bin/env bash
# Sourced by benchmarks/gpu_run.sh: `collect [final]` gathers what a GPU call returns from the
# work folder ($work, default /tmp/b, where the commands ran) into $out. Apart so that
# tests/test_packaging.py can run it on a folder of stand-in files.
work=${work:-/tmp/b}
parts_py="$(dirname "${BASH_SOURCE[0]}")/checkpoint_parts.py"

# Gathers into $out every new result file and what --reuse needs to resume a row cut off
# mid-run (a later call carries it in .resume/). Each archive is written under a temporary name
# and renamed, so a call killed at its limit (whose $OUT still comes back) returns the last
# whole archive, never a half-written one. A run's checkpoints stay out of results.tgz, also
# those of a run written under benchmarks/results/ (`lsts_jax.run --out benchmarks/results/..`):
# two Panda probes' replay buffers made it larger than the 16 MiB a returned file may be, and
# the call lost its results (session 22). Of a row under runs/, its small files come back too:
# pool_rows and the per-edge comparisons read its summary, and a resumed row appends to the
# metrics it finds (a metrics.jsonl over 4 MB, ten trials' long rows, stays behind).
collect() {
    (cd "$work" && find benchmarks/results runs -newer .start -type f \
        \( -path 'benchmarks/results/*' -o -name table_row.json -o -name summary.json \
           -o -name config.json -o -name curves.npz -o \( -name metrics.jsonl -size -4M \) \) \
        -not -path '*/checkpoints/*' 2>/dev/null \
        | tar -czf "$out/.results.tgz" -T -) && mv "$out/.results.tgz" "$out/results.tgz"
    if [ "$(wc -c < "$out/results.tgz")" -gt 16000000 ]; then
        echo "=== results.tgz is over 16 MB: the device will not return it" >&2
    fi
    # The unfinished rows' checkpoints (benchmarks/checkpoint_parts.py): each row packed into
    # parts in $work.outbox, and the parts that fit CHECKPOINT_MB (default 60 of the 64
    # MiB a call returns) into $out, smallest first, with the manifest of every row's parts.
    # Session 41's four Table 2 rows were 231 MB together, QRM's 318 MB raw of it; the rest
    # comes back through `checkpoint_parts send` in the next calls on the same warm machine,
    # which the last collect says.
    local quiet=--quiet
    [ -n "${1:-}" ] && quiet=
    python3 "$parts_py" pack "$work" "$work.outbox" \
        && python3 "$parts_py" send "$work.outbox" "$out" --first $quiet
}
