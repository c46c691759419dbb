"""Checkpoints of unfinished table rows as files that GPU calls can return and carry, however
large: one archive per row in parts of 15 MB, and a manifest of every part's size and sha256.

A call returns at most 64 MiB in 8 files and carries at most 64 MiB with the tree, but five
Panda trials' checkpoint is about 190 MB, Table 2's graph rows 235 MB together and QRM's 318 MB
(session 43 lost LSTS's, LSTS^ct's and LSTS-expanded's at a session's end). A warm machine is
cheap to call (5-10 s a call past the first), so what does not fit one call goes over several:

- on the GPU machine, every collect (benchmarks/gpu_collect.sh) packs each unfinished row into
  the outbox ($work.outbox) and returns the manifest and the parts that fit, smallest row
  first; `send` in the next calls returns the rest (`python3 benchmarks/checkpoint_parts.py
  send /tmp/b.outbox "$OUT"`, nothing else in the command, on the same warm machine);
- here, `take` merges what the calls returned into .resume/ (the newest manifest wins; parts it
  does not list go) and prints which rows are whole and the carry groups for the next session;
- there again, in the next session, the calls carry .resume/ a carry group at a time (each
  group with .whl/pkg; the first call also with its other wheels): every call copies what it
  carried into the inbox ($work.inbox, kept while the machine is warm; `stage`), a staging call
  is `bash benchmarks/gpu_run.sh` with no command, and a call that runs commands first unpacks
  every row of the manifest (`unpack`), refusing while a part is missing or wrong, never over a
  newer checkpoint.

A row is unfinished while its checkpoint is newer than its table_row.json (a finished row
removes its checkpoint; one restored from an older archive is not newer). Stdlib only: it runs
on the GPU machine before anything is installed.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import os
import sys
import tarfile
import tempfile
import time

PART = 15_000_000                 # a returned file may be 16 MiB
MANIFEST = "checkpoints.manifest"
RESULTS = "results.tgz"
SENT = ".sent"


class PartsError(Exception):
    """A manifest's parts missing or not what it says: one sentence for the command line."""


def _write_atomic(path: str, data: bytes) -> None:
    """A file that a call cut off mid-way never leaves half-written under its name."""
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path) or ".", prefix=".tmp-")
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.replace(tmp, path)


def _copy_atomic(src: str, dest: str) -> None:
    with open(src, "rb") as f:
        _write_atomic(dest, f.read())


def _write_manifest(folder: str, manifest: dict) -> None:
    _write_atomic(os.path.join(folder, MANIFEST), json.dumps(manifest, indent=1).encode())


def _sha(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def unfinished_rows(work: str) -> list[tuple[str, int]]:
    """(row folder relative to `work`, checkpoint bytes) of every row under work/runs whose
    checkpoint is newer than its table_row.json (or has none), smallest first."""
    rows = []
    for top, dirs, files in os.walk(os.path.join(work, "runs")):
        dirs.sort()
        if os.path.basename(top) != "checkpoints" or "last.pkl" not in files:
            continue
        row = os.path.dirname(top)
        ckpt, done = os.path.join(top, "last.pkl"), os.path.join(row, "table_row.json")
        if os.path.exists(done) and os.path.getmtime(done) > os.path.getmtime(ckpt):
            continue
        rows.append((os.path.relpath(row, work), os.path.getsize(ckpt)))
    return sorted(rows, key=lambda r: (r[1], r[0]))


def read_manifest(folder: str) -> dict | None:
    path = os.path.join(folder, MANIFEST)
    if not os.path.exists(path):
        return None
    try:
        with open(path) as f:
            return json.load(f)
    except ValueError:
        raise PartsError(f"{path} is not a manifest (damaged in transfer?)") from None


def pack(work: str, outbox: str) -> dict:
    """Every unfinished row of `work` as parts in `outbox`, and the manifest listing them; a
    row whose checkpoint has not changed since the last pack keeps its parts."""
    os.makedirs(outbox, exist_ok=True)
    old = {r["row"]: r for r in (read_manifest(outbox) or {"rows": []})["rows"]}
    rows = []
    for row, size in unfinished_rows(work):
        prev = old.get(row)
        if prev and prev["mtime"] == os.path.getmtime(
                os.path.join(work, row, "checkpoints", "last.pkl")) and all(
                os.path.exists(os.path.join(outbox, p["file"])) for p in prev["parts"]):
            rows.append(prev)
            continue
        try:    # one open: the run may replace the file (atomically) or finish meanwhile
            ckpt = open(os.path.join(work, row, "checkpoints", "last.pkl"), "rb")
        except FileNotFoundError:
            continue
        buf = io.BytesIO()
        with ckpt, tarfile.open(fileobj=buf, mode="w:gz", compresslevel=1) as t:
            info = t.gettarinfo(arcname=f"{row}/checkpoints/last.pkl", fileobj=ckpt)
            t.addfile(info, ckpt)
            mtime = info.mtime
            config = os.path.join(work, row, "config.json")
            if os.path.exists(config):
                t.add(config, f"{row}/config.json")
        data, stem = buf.getvalue(), "ckpt." + row.replace(os.sep, ".") + ".tgz.part"
        parts = []
        for i in range(0, len(data), PART):
            piece = data[i:i + PART]
            name = f"{stem}{i // PART:02d}"
            _write_atomic(os.path.join(outbox, name), piece)
            parts.append({"file": name, "bytes": len(piece),
                          "sha256": hashlib.sha256(piece).hexdigest()})
        rows.append({"row": row, "checkpoint_bytes": size, "mtime": mtime, "parts": parts})
    manifest = {"made": time.time(), "rows": rows}
    _write_manifest(outbox, manifest)
    _prune(outbox, manifest)
    return manifest


def _prune(folder: str, manifest: dict) -> None:
    """Removes the folder's parts that `manifest` does not list (rows finished or dropped)."""
    listed = {p["file"] for r in manifest["rows"] for p in r["parts"]}
    for name in os.listdir(folder):
        if name.startswith("ckpt.") and name not in listed:
            os.unlink(os.path.join(folder, name))


def send(outbox: str, out: str, cap_mb: float, max_files: int, first: bool,
         quiet: bool = False) -> list[str]:
    """Copies the next parts not yet sent (with `first`, from the smallest row again, in
    place of the parts an earlier collect of the call left in `out`), smallest row first, up
    to `cap_mb` and `max_files` parts, then the manifest; unless `quiet`, names the rows with
    parts left. A row larger than one call returns goes over several. Returns the parts sent."""
    manifest = read_manifest(outbox)
    if manifest is None:
        raise PartsError(f"{outbox} holds no manifest: no collect has packed checkpoints there")
    sent_path = os.path.join(outbox, SENT)
    sent = set() if first or not os.path.exists(sent_path) else set(open(sent_path).read().split())
    if first:
        for name in os.listdir(out):
            if name.startswith("ckpt."):
                os.unlink(os.path.join(out, name))
    total, now, left = 0, [], {}
    for r in manifest["rows"]:
        for p in r["parts"]:
            key = f"{p['file']}:{p['sha256']}"        # a part of this snapshot, not an older one
            if key in sent:
                continue
            if total + p["bytes"] <= cap_mb * 1e6 and len(now) < max_files:
                _copy_atomic(os.path.join(outbox, p["file"]), os.path.join(out, p["file"]))
                total += p["bytes"]
                now.append(key)
            else:
                left[r["row"]] = left.get(r["row"], 0) + p["bytes"]
    _copy_atomic(os.path.join(outbox, MANIFEST), os.path.join(out, MANIFEST))
    _write_atomic(sent_path, "\n".join(sorted(sent | set(now))).encode())
    if left and not quiet:
        print("=== checkpoint parts not yet returned: " + ", ".join(
              f"{row} ({size / 1e6:.0f} MB)" for row, size in left.items())
              + f"; on this warm machine, call `python3 benchmarks/checkpoint_parts.py send "
              f"{outbox} \"$OUT\"` for more", file=sys.stderr)
    return [k.split(":")[0] for k in now]


def _locate(manifest: dict, folders: list[str]) -> tuple[dict, dict]:
    """({part file: path holding it whole}, {row: [missing or wrong parts]})."""
    found, missing = {}, {}
    for r in manifest["rows"]:
        for p in r["parts"]:
            path = next((os.path.join(f, p["file"]) for f in folders
                         if os.path.exists(os.path.join(f, p["file"]))
                         and os.path.getsize(os.path.join(f, p["file"])) == p["bytes"]
                         and _sha(os.path.join(f, p["file"])) == p["sha256"]), None)
            if path is None:
                missing.setdefault(r["row"], []).append(p["file"])
            else:
                found[p["file"]] = path
    return found, missing


def _merged_manifest(folders: list[str]) -> dict | None:
    """Every row of the folders' manifests, each at its newest entry whose parts are all
    there (else its newest): a session that carried some rows returns a manifest of those
    alone, the others' entries stay, and a snapshot whose parts did not all come back does not
    replace a whole older one."""
    manifests = [m for m in (read_manifest(f) for f in folders) if m is not None]
    if not manifests:
        return None
    entries: dict[str, list[dict]] = {}
    for m in manifests:
        for r in m["rows"]:
            entries.setdefault(r["row"], []).append(r)
    rows = []
    for candidates in entries.values():
        candidates.sort(key=lambda r: -r["mtime"])
        rows.append(next((r for r in candidates if not _locate({"rows": [r]}, folders)[1]),
                         candidates[0]))
    return {"made": max(m["made"] for m in manifests),
            "rows": sorted(rows, key=lambda r: (r["checkpoint_bytes"], r["row"]))}


def _gather(manifest: dict, sources: list[str], dest: str) -> dict:
    """The manifest and the parts it lists from `sources` into `dest`; returns the rows still
    missing parts there (those whole in neither)."""
    _write_manifest(dest, manifest)
    found, missing = _locate(manifest, [*sources, dest])
    for name, path in found.items():
        if os.path.abspath(os.path.dirname(path)) != os.path.abspath(dest):
            _copy_atomic(path, os.path.join(dest, name))
    return missing


def stage(sources: list[str], inbox: str) -> tuple[dict | None, dict]:
    """Copies the archives of result files (results.tgz), the merged manifest and the parts
    in `sources` into `inbox`; returns the manifest and the rows still missing parts there."""
    os.makedirs(inbox, exist_ok=True)
    for src in sources:
        for name in os.listdir(src) if os.path.isdir(src) else []:
            if name.endswith(".tgz") and os.path.abspath(src) != os.path.abspath(inbox):
                _copy_atomic(os.path.join(src, name), os.path.join(inbox, name))
    manifest = _merged_manifest([inbox, *sources])
    return (None, {}) if manifest is None else (manifest, _gather(manifest, sources, inbox))


def unpack(work: str, inbox: str) -> list[str]:
    """Extracts the rows of the inbox's manifest into `work`, never over a file as new or
    newer there (a warm machine's checkpoint that went on past the archive). A row finished
    there since its checkpoint, or none of whose parts were carried, is left out, and says so;
    a row with some of its parts refuses the call, touching nothing."""
    manifest = read_manifest(inbox)
    if manifest is None:
        return []
    found, missing = _locate(manifest, [inbox])
    rows, partial = [], {}
    for r in manifest["rows"]:
        done = os.path.join(work, r["row"], "table_row.json")
        if os.path.exists(done) and os.path.getmtime(done) > r["mtime"]:
            print(f"=== {r['row']}: finished here since its checkpoint, not restored")
        elif len(missing.get(r["row"], ())) == len(r["parts"]):
            print(f"=== {r['row']}: its checkpoint was not carried; a command that runs the "
                  "row starts it again")
        elif r["row"] in missing:
            partial[r["row"]] = missing[r["row"]]
        else:
            rows.append(r)
    if partial:
        raise PartsError("checkpoint parts missing or damaged: " + "; ".join(
            f"{row}: {', '.join(parts)}" for row, parts in partial.items())
            + ". Carry them (python -m benchmarks.checkpoint_parts status .resume lists them) "
            "or start them again (python -m benchmarks.checkpoint_parts drop .resume ROW)")
    for r in rows:
        data = b"".join(open(found[p["file"]], "rb").read() for p in r["parts"])
        with tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as t:
            for m in t.getmembers():
                if not m.isfile() or m.name.startswith("/") or ".." in m.name.split("/"):
                    raise PartsError(f"{r['row']}: its archive holds {m.name!r}, not a row file")
                dest = os.path.join(work, m.name)
                if os.path.exists(dest) and os.path.getmtime(dest) >= m.mtime:
                    print(f"=== {m.name}: the one here is as new or newer, kept")
                    continue
                os.makedirs(os.path.dirname(dest), exist_ok=True)
                _write_atomic(dest, t.extractfile(m).read())
                os.utime(dest, (m.mtime, m.mtime))
    return [r["row"] for r in rows]


def _merge_results(dest: str, archives: list[str]) -> dict[str, float]:
    """One results.tgz holding every file of `archives`, the newest copy of each; returns the
    mtime of each row's table_row.json there (row folder: mtime)."""
    files: dict[str, tuple[float, bytes]] = {}
    for a in archives:
        with tarfile.open(a) as t:
            for m in t.getmembers():
                if m.isfile() and (m.name not in files or files[m.name][0] <= m.mtime):
                    files[m.name] = (m.mtime, t.extractfile(m).read())
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as t:
        for name in sorted(files):
            info = tarfile.TarInfo(name)
            info.mtime, info.size = files[name][0], len(files[name][1])
            t.addfile(info, io.BytesIO(files[name][1]))
    _write_atomic(os.path.join(dest, RESULTS), buf.getvalue())
    return {os.path.dirname(n): files[n][0] for n in files
            if os.path.basename(n) == "table_row.json"}


def take(dest: str, calls: list[str]) -> tuple[dict | None, dict]:
    """Merges the folders GPU calls returned into `dest` (.resume/): their results.tgz into
    one, the manifests into one (`_merged_manifest`) less the rows whose table_row.json in the
    results is newer than their checkpoint (finished), and its parts; parts it does not list
    go."""
    os.makedirs(dest, exist_ok=True)
    finished = {}
    archives = [os.path.join(f, RESULTS) for f in [dest, *calls]
                if os.path.exists(os.path.join(f, RESULTS))]
    if archives:
        finished = _merge_results(dest, archives)
    manifest = _merged_manifest([dest, *calls])
    if manifest is None:
        return None, {}
    manifest["rows"] = [r for r in manifest["rows"]
                        if finished.get(r["row"], float("-inf")) <= r["mtime"]]
    missing = _gather(manifest, calls, dest)
    _prune(dest, manifest)
    return manifest, missing


def drop(folder: str, rows: list[str]) -> None:
    """Takes `rows` out of the folder's manifest with their parts: they start again."""
    manifest = read_manifest(folder)
    listed = {r["row"] for r in (manifest or {"rows": []})["rows"]}
    unknown = [r for r in rows if r not in listed]
    if unknown:
        raise PartsError(f"{folder}'s manifest lists no row {', '.join(unknown)}")
    manifest["rows"] = [r for r in manifest["rows"] if r["row"] not in rows]
    _write_manifest(folder, manifest)
    _prune(folder, manifest)


def carry_groups(folder: str, cap_mb: float, max_paths: int,
                 only: str = "") -> list[list[str]]:
    """The folder's manifest, results and parts (of the rows whose folder contains `only`:
    a session need not carry rows it does not run) as carry lists of at most `cap_mb` and
    `max_paths` paths each, the manifest and results in the first."""
    manifest = read_manifest(folder)
    names = [n for n in (MANIFEST, RESULTS) if os.path.exists(os.path.join(folder, n))]
    if manifest:
        names += [p["file"] for r in manifest["rows"] if only in r["row"] for p in r["parts"]]
    groups, size = [[]], 0
    for n in names:
        s = os.path.getsize(os.path.join(folder, n))
        if groups[-1] and (size + s > cap_mb * 1e6 or len(groups[-1]) >= max_paths):
            groups.append([])
            size = 0
        groups[-1].append(os.path.join(folder, n))
        size += s
    return groups if groups[0] else []


def _report(manifest: dict | None, missing: dict, folder: str, cap_mb: float | None,
            only: str = "") -> None:
    """Each row of the manifest, whole or which parts it lacks; with `cap_mb`, the folder's
    carry groups (here, for the next session's calls) of the rows `only` selects."""
    if manifest is None:
        print(f"{folder}: no checkpoint manifest")
        return
    for r in manifest["rows"]:
        size = sum(p["bytes"] for p in r["parts"]) / 1e6
        state = (f"missing {', '.join(missing[r['row']])}" if r["row"] in missing
                 else "whole")
        print(f"{r['row']}: {len(r['parts'])} parts, {size:.1f} MB, {state}")
    for i, g in enumerate(carry_groups(folder, cap_mb, 7, only) if cap_mb else []):
        print(f"carry group {i + 1}: {json.dumps(g)}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="verb", required=True)
    p = sub.add_parser("pack", help="GPU: the unfinished rows of WORK into OUTBOX")
    p.add_argument("work")
    p.add_argument("outbox")
    p = sub.add_parser("send", help="GPU: the manifest and the next parts into OUT")
    p.add_argument("outbox")
    p.add_argument("out")
    p.add_argument("--cap-mb", type=float, default=float(os.environ.get("CHECKPOINT_MB", 60)))
    p.add_argument("--max-files", type=int, default=6)
    p.add_argument("--first", action="store_true", help="start again from the smallest row")
    p.add_argument("--quiet", action="store_true", help="do not name the rows left")
    p = sub.add_parser("stage", help="GPU: carried parts into INBOX")
    p.add_argument("inbox")
    p.add_argument("sources", nargs="+")
    p = sub.add_parser("unpack", help="GPU: every row of INBOX's manifest into WORK")
    p.add_argument("work")
    p.add_argument("inbox")
    p = sub.add_parser("take", help="here: merge returned call folders into DEST (.resume)")
    p.add_argument("dest")
    p.add_argument("calls", nargs="+")
    p.add_argument("--cap-mb", type=float, default=50)
    p = sub.add_parser("drop", help="here: take ROWs out of FOLDER's manifest, to start again")
    p.add_argument("folder")
    p.add_argument("rows", nargs="+")
    p = sub.add_parser("status", help="here: which rows FOLDER holds whole, the carry groups")
    p.add_argument("folder")
    p.add_argument("--cap-mb", type=float, default=50)
    p.add_argument("--only", default="", help="carry groups of the rows whose folder has this")
    a = ap.parse_args(argv)
    try:
        if a.verb == "pack":
            pack(a.work, a.outbox)
        elif a.verb == "send":
            send(a.outbox, a.out, a.cap_mb, a.max_files, a.first, a.quiet)
        elif a.verb == "stage":
            manifest, missing = stage(a.sources, a.inbox)
            _report(manifest, missing, a.inbox, None)
        elif a.verb == "unpack":
            for row in unpack(a.work, a.inbox):
                print(f"=== {row}: checkpoint restored")
        elif a.verb == "take":
            _report(*take(a.dest, a.calls), a.dest, a.cap_mb)
        elif a.verb == "drop":
            drop(a.folder, a.rows)
        else:
            manifest = read_manifest(a.folder)
            _report(manifest, _locate(manifest, [a.folder])[1] if manifest else {}, a.folder,
                    a.cap_mb, a.only)
    except (PartsError, OSError, tarfile.TarError) as e:
        print(f"checkpoint_parts: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
