#!/usr/bin/env bash
# Sourced by benchmarks/gpu_run.sh: `prepare_work` makes the folder the commands run in ($work,
# default /tmp/b): a fresh copy of benchmarks/, the runs/ an earlier call left there, and what
# .resume/ carried back in. Apart so that tests/test_packaging.py can run it on stand-in files.
#
# A machine kept warm between calls keeps its /tmp, so runs/ stays from the call before: a row
# whose checkpoint is too large to return (the arm's five-trial rows, QRM's 68 heads on Table 2)
# goes on through a chain of calls on one warm machine. .resume/ (whatever an earlier call
# returned) then adds only what is missing or newer there: tar's --keep-newer-files leaves a
# checkpoint written after the returned one in place (and says so). On a fresh machine runs/
# starts empty and .resume/ alone resumes rows, as before.
work=${work:-/tmp/b}
resume=${resume:-.resume}

prepare_work() {
    local kept="$work.runs.kept"
    rm -rf "$kept"
    if [ -d "$work/runs" ]; then
        echo "=== $work/runs kept from an earlier call on this machine"
        mv "$work/runs" "$kept"
    fi
    rm -rf "$work" && mkdir -p "$work" && cp -r benchmarks "$work/" || return 1
    [ -d "$kept" ] && mv "$kept" "$work/runs"
    touch "$work/.start"
    local t
    for t in "$resume"/*.tgz; do
        [ -f "$t" ] && tar -xzf "$t" --keep-newer-files -C "$work"
    done
    if ls "$resume"/checkpoints.tgz.part* >/dev/null 2>&1; then
        cat "$resume"/checkpoints.tgz.part* | tar -xzf - --keep-newer-files -C "$work"
    fi
    return 0
}
