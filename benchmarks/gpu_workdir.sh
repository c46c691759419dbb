#!/usr/bin/env bash
# Sourced by benchmarks/gpu_run.sh: `prepare_work` makes the folder the commands run in ($work,
# default /tmp/b): a fresh copy of benchmarks/, the runs/ an earlier call left there, and what
# .resume/ carried back in. Apart so that tests/test_packaging.py can run it on stand-in files.
#
# A machine kept warm between calls keeps its /tmp, so runs/ stays from the call before: a row
# goes on through a chain of calls on one warm machine. .resume/ (whatever earlier calls
# returned, merged by `python -m benchmarks.checkpoint_parts take`) then adds only what is
# missing or newer there: results.tgz through tar's --keep-newer-files, the rows' checkpoint
# parts through checkpoint_parts.py (never over a newer checkpoint). The parts may be more than
# one call carries: each call's .resume/ goes into $inbox (kept while the machine is warm) by
# `stage_parts`, and only a call that runs commands unpacks them: every row carried whole,
# naming a row not carried at all, refusing while a row has only some of its parts. On a fresh
# machine runs/ starts empty and .resume/ alone resumes rows.
work=${work:-/tmp/b}
resume=${resume:-.resume}
inbox=${inbox:-$work.inbox}
parts_py="$(dirname "${BASH_SOURCE[0]}")/checkpoint_parts.py"

# What .resume/ carried (results.tgz, the manifest, checkpoint parts) into $inbox, which a
# warm machine keeps between calls; says which rows are whole there.
stage_parts() {
    python3 "$parts_py" stage "$inbox" "$resume"
}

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
    stage_parts || return 1
    local t
    for t in "$inbox"/*.tgz; do
        [ -f "$t" ] && tar -xzf "$t" --keep-newer-files -C "$work"
    done
    python3 "$parts_py" unpack "$work" "$inbox"
}
