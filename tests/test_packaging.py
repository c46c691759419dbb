"""The wheel installs `lsts_jax` (with `lsts_jax.envs`) and no top-level `envs` module."""

import shutil
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    src = tmp_path_factory.mktemp("src")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    for pkg in ("lsts_jax", "envs"):
        shutil.copytree(ROOT / pkg, src / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    out = tmp_path_factory.mktemp("dist")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "-q", "-w", str(out), str(src)], check=True, capture_output=True)
    (whl,) = out.glob("lsts_jax-*.whl")
    return whl


def test_wheel_layout(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names}
    assert "lsts_jax" in tops and "envs" not in tops
    assert "lsts_jax/envs/__init__.py" in names and "lsts_jax/spec/parser.py" in names


def test_wheel_holds_every_package_of_the_tree(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for root, installed in (("lsts_jax", "lsts_jax"), ("envs", "lsts_jax/envs")):
        for init in (ROOT / root).rglob("__init__.py"):
            rel = init.relative_to(ROOT / root).as_posix()
            assert f"{installed}/{rel}" in names, f"{root}/{rel} is missing from the wheel"


def test_installed_wheel_imports_as_lsts_jax_envs(wheel, tmp_path):
    env = tmp_path / "venv"
    venv.create(env, with_pip=False)
    py = env / "bin" / "python"
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps",
                    "-q", str(wheel)], check=True, capture_output=True)
    # Dependencies come from this interpreter's site-packages, appended after the scratch one
    # (a plain path entry: the editable install's import hook there stays inactive).
    site = next((env / "lib").glob("python*/site-packages"))
    deps = [p for p in sys.path if p.endswith("site-packages")]
    (site / "deps.pth").write_text("\n".join(deps) + "\n")
    code = ("import lsts_jax, lsts_jax.envs, lsts_jax.spec, importlib.util as u;"
            "print(lsts_jax.__file__);"
            "print(u.find_spec('envs') is None)")
    r = subprocess.run([str(py), "-c", code], capture_output=True, text=True, cwd=tmp_path,
                       check=True)
    origin, no_envs = r.stdout.split()
    assert origin.startswith(str(env)) and no_envs == "True"


def test_gpu_run_refuses_a_missing_or_stale_package_wheel(tmp_path):
    """A GPU call runs .whl/pkg's code, not the carried tree's: gpu_run.sh stops, before it
    installs or runs anything, when that wheel is missing or was built from other sources."""
    def gpu_run():
        return subprocess.run(["bash", str(ROOT / "benchmarks" / "gpu_run.sh"), "echo ran"],
                              cwd=tmp_path, capture_output=True, text=True)

    r = gpu_run()
    assert r.returncode == 1 and "no package wheel" in r.stderr and "ran" not in r.stdout
    (tmp_path / ".whl" / "pkg").mkdir(parents=True)
    (tmp_path / ".whl" / "pkg" / "lsts_jax-0.1.0-py3-none-any.whl").touch()
    (tmp_path / ".whl" / "pkg" / "SOURCE").write_text("an older checkout\n")
    r = gpu_run()
    assert r.returncode == 1 and "other sources" in r.stderr and "ran" not in r.stdout
    # built from these sources: past the check, to the install (which this empty file fails)
    (tmp_path / ".whl" / "pkg" / "SOURCE").write_text(subprocess.run(
        ["bash", str(ROOT / "benchmarks" / "source_hash.sh")], capture_output=True, text=True,
        check=True).stdout)
    r = gpu_run()
    assert "gpu_run.sh:" not in r.stderr and "ran" not in r.stdout


def test_gpu_collect_returns_the_checkpoints_that_fit_smallest_first(tmp_path):
    """What a GPU call returns (benchmarks/gpu_collect.sh): every new result file and a run's
    summary and metrics, never its checkpoint, in results.tgz; the unfinished rows' checkpoints
    packed in the outbox, the manifest and, smallest row first, the parts that fit
    CHECKPOINT_MB, and the last collect names each row with parts left; a finished row's checkpoint
    (older than its table_row.json: .resume/ restored it on a warm machine) neither comes back
    nor takes room."""
    import json
    import os
    import tarfile

    work, out = tmp_path / "b", tmp_path / "out"
    (work / "benchmarks" / "results").mkdir(parents=True)
    out.mkdir()
    (work / ".start").touch()
    for name, size in (("big", 1_800_000), ("small", 400_000), ("mid", 1_200_000),
                       ("done", 300_000)):
        run = work / "runs" / "table" / name
        (run / "checkpoints").mkdir(parents=True)
        (run / "checkpoints" / "last.pkl").write_bytes(os.urandom(size))
        for f in ("config.json", "summary.json", "metrics.jsonl"):
            (run / f).write_text("{}\n")
    done = work / "runs" / "table" / "done"
    os.utime(done / "checkpoints" / "last.pkl", (1e9, 1e9))
    (done / "table_row.json").write_text("{}\n")
    (work / "runs" / "table" / "mid" / "plots").mkdir()
    (work / "runs" / "table" / "mid" / "plots" / "curves.png").write_bytes(b"png")
    (work / "benchmarks" / "results" / "row.json").write_text("{}\n")
    script = ROOT / "benchmarks" / "gpu_collect.sh"
    r = subprocess.run(["bash", "-c", f". {script}; collect final"],
                       env={"PATH": "/usr/bin:/bin", "work": str(work), "out": str(out),
                            "CHECKPOINT_MB": "2"}, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    with tarfile.open(out / "results.tgz") as t:
        results = set(t.getnames())
    assert "benchmarks/results/row.json" in results
    assert {f"runs/table/{n}/{f}" for n in ("big", "small", "mid")
            for f in ("config.json", "summary.json", "metrics.jsonl")} <= results
    assert not any("checkpoints" in n or "plots" in n for n in results)
    manifest = json.loads((out / "checkpoints.manifest").read_text())
    assert [row["row"] for row in manifest["rows"]] == [
        "runs/table/small", "runs/table/mid", "runs/table/big"]
    assert sorted(p.name for p in out.glob("ckpt.*")) == [
        "ckpt.runs.table.mid.tgz.part00", "ckpt.runs.table.small.tgz.part00"]
    assert (work.parent / "b.outbox" / "ckpt.runs.table.big.tgz.part00").exists()
    assert "runs/table/big (2 MB)" in r.stderr and "send" in r.stderr
    assert "small" not in r.stderr and "done" not in r.stderr


def test_gpu_workdir_keeps_a_warm_machine_s_runs_and_adds_what_resume_lacks(tmp_path):
    """The folder a GPU call runs in (benchmarks/gpu_workdir.sh): a fresh benchmarks/, the
    runs/ of the call before on a warm machine (a row whose checkpoint was too large to return
    goes on), and .resume/'s results and checkpoint parts for what is missing, never over a
    newer file; a row of the manifest whose parts were not carried is left out and named."""
    import os
    import tarfile

    from benchmarks import checkpoint_parts

    work, resume, made = tmp_path / "b", tmp_path / "resume", tmp_path / "made"
    for rel, text in (("runs/t/big/checkpoints/last.pkl", "returned"),
                      ("runs/t/small/checkpoints/last.pkl", "small"),
                      ("runs/t/done/table_row.json", "{}")):
        (made / rel).parent.mkdir(parents=True, exist_ok=True)
        (made / rel).write_text(text)
        os.utime(made / rel, (1e9, 1e9))
    checkpoint_parts.pack(str(made), str(resume))
    with tarfile.open(resume / "results.tgz", "w:gz") as t:
        t.add(made / "runs/t/done/table_row.json", "runs/t/done/table_row.json")
    script = ROOT / "benchmarks" / "gpu_workdir.sh"

    def prepare():
        return subprocess.run(["bash", "-c", f". {script}; prepare_work"], cwd=ROOT,
                              env={"PATH": "/usr/bin:/bin", "work": str(work),
                                   "resume": str(resume)}, capture_output=True, text=True)

    r = prepare()     # a fresh machine: .resume/ alone
    assert r.returncode == 0, r.stderr
    assert (work / "runs/t/big/checkpoints/last.pkl").read_text() == "returned"
    assert (work / "benchmarks" / "gpu_workdir.sh").exists() and (work / ".start").exists()
    # the row ran on past what came back, and wrote something the archives do not hold
    (work / "runs/t/big/checkpoints/last.pkl").write_text("ran on")
    (work / "runs/t/big/metrics.jsonl").write_text("{}\n")
    (work / "benchmarks" / "stale.txt").write_text("from the call before")
    (work / "runs/t/small/checkpoints/last.pkl").unlink()
    r = prepare()     # the next call on the same warm machine
    assert r.returncode == 0, r.stderr
    assert "kept from an earlier call" in r.stdout
    assert (work / "runs/t/big/checkpoints/last.pkl").read_text() == "ran on"
    assert (work / "runs/t/big/metrics.jsonl").exists()
    assert (work / "runs/t/small/checkpoints/last.pkl").read_text() == "small"
    assert (work / "runs/t/done/table_row.json").exists()
    assert not (work / "benchmarks" / "stale.txt").exists()
    # a fresh machine again, to which .resume/ did not carry a row the manifest lists
    (resume / "ckpt.runs.t.small.tgz.part00").unlink()
    for path in (work, tmp_path / "b.inbox"):
        shutil.rmtree(path)
    r = prepare()
    assert r.returncode == 0, r.stderr
    assert "runs/t/small: its checkpoint was not carried" in r.stdout
    assert (work / "runs/t/big/checkpoints/last.pkl").read_text() == "returned"
    assert not (work / "runs/t/small").exists()


def test_bench_panda_spots_runs_one_fixed_row_or_refuses_in_one_sentence(tmp_path):
    """benchmarks/bench_panda_spots.sh (the arm's table rows over several GPU calls): each row
    one call of bench_panda with its fixed settings (the table's own, so that rows of other
    calls and seeds gather into one table) and no others; seed 0 passes no --seed, `reached`
    adds the reset mode; a bad argument exits 2 with one sentence before anything runs."""
    stand_in = tmp_path / "bin" / "python3"
    stand_in.parent.mkdir()
    stand_in.write_text('#!/bin/bash\necho "python3 $*"\n')
    stand_in.chmod(0o755)

    def script(*args):
        return subprocess.run(["bash", str(ROOT / "benchmarks" / "bench_panda_spots.sh"), *args],
                              cwd=tmp_path, capture_output=True, text=True,
                              env={"PATH": f"{stand_in.parent}:/usr/bin:/bin"})

    first = script("chain", "lsts")
    assert first.returncode == 0
    assert first.stdout.strip() == ("python3 -m benchmarks.bench_panda --methods lsts --trials 2 "
                                    "--budget 4e6 --reuse --rows-only --out runs/bench_panda_rows")
    later = script("reached", "dirl_c", "1", "3")
    assert later.returncode == 0
    assert later.stdout.strip().endswith(
        "--methods dirl_c --trials 3 --budget 4e6 --reuse --rows-only "
        "--out runs/bench_panda_reached_rows_seed1 --seed 1 --reset-mode reached")
    longer = script("chain", "lsts", "0", "2", "6e6")
    assert "--budget 6e6" in longer.stdout
    assert "--out runs/bench_panda_rows_budget6e6" in longer.stdout
    for bad in (("teleport", "lsts"), ("chain", "qrm"), ("chain", "lsts", "x"),
                ("chain", "lsts", "0", "2", "lots")):
        r = script(*bad)
        assert r.returncode == 2 and r.stdout == "" and len(r.stderr.strip().splitlines()) == 1
