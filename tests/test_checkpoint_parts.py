"""benchmarks/checkpoint_parts.py: checkpoints larger than one GPU call returns or carries go
over several calls and come out bit for bit, or not at all."""

import os

import pytest

from benchmarks import checkpoint_parts as cp


def _row(work, name, size, finished=False):
    row = work / "runs" / "table" / name
    (row / "checkpoints").mkdir(parents=True)
    data = os.urandom(size)
    (row / "checkpoints" / "last.pkl").write_bytes(data)
    (row / "config.json").write_text(f'{{"row": "{name}"}}')
    if finished:
        os.utime(row / "checkpoints" / "last.pkl", (1e9, 1e9))
        (row / "table_row.json").write_text("{}")
    return data


def test_rows_go_out_over_calls_and_come_back_whole(tmp_path, monkeypatch):
    monkeypatch.setattr(cp, "PART", 2_000)
    device, outbox = tmp_path / "device", tmp_path / "outbox"
    small, large = _row(device, "small", 3_000), _row(device, "large", 5_000)
    _row(device, "done", 1_000, finished=True)
    manifest = cp.pack(str(device), str(outbox))
    assert [(r["row"], len(r["parts"])) for r in manifest["rows"]] == [
        ("runs/table/small", 2), ("runs/table/large", 3)]
    # the call's own collect, then the next calls on the warm machine, each returning at most
    # 4.5 kB: large (5.4 kB) goes over two of them
    calls = [tmp_path / f"call{i}" for i in range(3)]
    for c in calls:
        c.mkdir()
    (calls[0] / "ckpt.runs.table.gone.tgz.part00").write_bytes(b"an earlier collect's")
    assert cp.send(str(outbox), str(calls[0]), 0.0045, 6, first=True) == [
        "ckpt.runs.table.small.tgz.part00", "ckpt.runs.table.small.tgz.part01"]
    assert not (calls[0] / "ckpt.runs.table.gone.tgz.part00").exists()
    assert cp.send(str(outbox), str(calls[1]), 0.0045, 6, first=False) == [
        "ckpt.runs.table.large.tgz.part00", "ckpt.runs.table.large.tgz.part01"]
    assert cp.send(str(outbox), str(calls[2]), 0.0045, 6, first=False) == [
        "ckpt.runs.table.large.tgz.part02"]
    # here: merged into .resume/, where a part of an older snapshot goes
    resume = tmp_path / "resume"
    resume.mkdir()
    (resume / "ckpt.runs.table.old.tgz.part00").write_bytes(b"stale")
    merged, missing = cp.take(str(resume), [str(c) for c in calls])
    assert missing == {} and merged["made"] == manifest["made"]
    assert not (resume / "ckpt.runs.table.old.tgz.part00").exists()
    groups = cp.carry_groups(str(resume), 0.005, 7)
    assert groups[0][0].endswith(cp.MANIFEST) and len(groups) == 3
    assert sorted(os.path.basename(p) for g in groups for p in g) == sorted(os.listdir(resume))
    assert [os.path.basename(p) for g in cp.carry_groups(str(resume), 60, 7, "small")
            for p in g] == [cp.MANIFEST, "ckpt.runs.table.small.tgz.part00",
                            "ckpt.runs.table.small.tgz.part01"]
    # a fresh machine, one staging call per group: the manifest and small's two parts, then
    # two of large's three, then the last; a row none of whose parts came is left out, a row
    # with some of them refuses the call
    fresh, inbox = tmp_path / "fresh", tmp_path / "inbox"
    for i, group in enumerate(groups):
        carried = tmp_path / f"carried{i}"
        carried.mkdir()
        for p in group:
            os.link(p, carried / os.path.basename(p))
        _, missing = cp.stage([str(carried)], str(inbox))
        if i == 0:
            assert cp.unpack(str(tmp_path / "scratch"), str(inbox)) == ["runs/table/small"]
        if i == 1:
            with pytest.raises(cp.PartsError, match="large: ckpt.runs.table.large.tgz.part02"):
                cp.unpack(str(fresh), str(inbox))
            assert not fresh.exists()
    assert missing == {}
    assert cp.unpack(str(fresh), str(inbox)) == ["runs/table/small", "runs/table/large"]
    for name, data in (("small", small), ("large", large)):
        restored = fresh / "runs" / "table" / name
        assert (restored / "checkpoints" / "last.pkl").read_bytes() == data
        assert (restored / "config.json").read_text() == f'{{"row": "{name}"}}'
        assert (os.path.getmtime(restored / "checkpoints" / "last.pkl")
                == os.path.getmtime(device / "runs" / "table" / name / "checkpoints" / "last.pkl"))


def test_unpacking_keeps_what_is_newer_or_finished_and_refuses_damage(tmp_path, monkeypatch):
    monkeypatch.setattr(cp, "PART", 2_000)
    device, inbox, warm = tmp_path / "device", tmp_path / "inbox", tmp_path / "warm"
    _row(device, "a", 3_000)
    _row(device, "b", 1_000)
    cp.pack(str(device), str(inbox))
    ran_on = warm / "runs" / "table" / "a" / "checkpoints" / "last.pkl"
    ran_on.parent.mkdir(parents=True)
    ran_on.write_bytes(b"ran on")                       # written after the archive
    (warm / "runs" / "table" / "b").mkdir(parents=True)
    (warm / "runs" / "table" / "b" / "table_row.json").write_text("{}")   # finished since
    assert cp.unpack(str(warm), str(inbox)) == ["runs/table/a"]
    assert ran_on.read_bytes() == b"ran on"
    assert not (warm / "runs" / "table" / "b" / "checkpoints").exists()
    part = inbox / "ckpt.runs.table.a.tgz.part01"
    part.write_bytes(part.read_bytes()[:-1] + b"x")
    with pytest.raises(cp.PartsError, match="runs/table/a: ckpt.runs.table.a.tgz.part01"):
        cp.unpack(str(tmp_path / "fresh"), str(inbox))
    cp.drop(str(inbox), ["runs/table/a"])
    assert not list(inbox.glob("ckpt.runs.table.a*"))
    assert cp.main(["drop", str(inbox), "runs/table/zzz"]) == 1


def test_an_unchanged_checkpoint_keeps_its_parts_and_a_finished_row_leaves(tmp_path):
    device, outbox = tmp_path / "device", tmp_path / "outbox"
    _row(device, "a", 1_000)
    first = cp.pack(str(device), str(outbox))
    part = outbox / first["rows"][0]["parts"][0]["file"]
    os.utime(part, (1e9, 1e9))
    assert cp.pack(str(device), str(outbox))["rows"] == first["rows"]
    assert os.path.getmtime(part) == 1e9                # not written again
    (device / "runs" / "table" / "a" / "table_row.json").write_text("{}")
    assert cp.pack(str(device), str(outbox))["rows"] == []
    assert not part.exists()


def test_take_keeps_rows_a_session_left_alone_and_drops_the_finished(tmp_path, monkeypatch):
    """.resume/ across sessions: a later session's manifest lists only the rows it ran; the
    others stay, a row whose table_row.json came back newer than its checkpoint goes, and a
    newer snapshot whose parts did not all come back leaves the whole older one in place."""
    import tarfile

    monkeypatch.setattr(cp, "PART", 2_000)
    one, resume = tmp_path / "one", tmp_path / "resume"
    _row(one, "a", 1_000)
    _row(one, "b", 1_000)
    _row(one, "c", 3_000)
    cp.pack(str(one), str(resume))
    two, call = tmp_path / "two", tmp_path / "call"
    _row(two, "b", 1_000)                                   # ran on in the later session
    c_new = _row(two, "c", 3_000)
    call.mkdir()
    cp.pack(str(two), str(call))
    next(call.glob("ckpt.runs.table.c.tgz.part01")).unlink()  # a send call that never came
    done = two / "runs" / "table" / "b" / "table_row.json"
    done.write_text("{}")                                   # b then finished
    with tarfile.open(call / cp.RESULTS, "w:gz") as t:
        t.add(done, "runs/table/b/table_row.json")
    merged, missing = cp.take(str(resume), [str(call)])
    assert [r["row"] for r in merged["rows"]] == ["runs/table/a", "runs/table/c"]
    assert missing == {}
    assert not list(resume.glob("ckpt.runs.table.b.*"))
    fresh = tmp_path / "fresh"
    cp.unpack(str(fresh), str(resume))
    assert (fresh / "runs/table/c/checkpoints/last.pkl").read_bytes() != c_new
    assert (fresh / "runs/table/c/checkpoints/last.pkl").read_bytes() == (
        one / "runs/table/c/checkpoints/last.pkl").read_bytes()
