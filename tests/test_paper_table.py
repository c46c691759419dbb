"""benchmarks/paper_table.py: a tiny table end to end, and gathering rows with --reuse."""

import json

import pytest

from benchmarks import paper_table
from benchmarks.paper_table import Table

TINY = Table(name="tiny", domain="gridworld",
             rows={"lfs": ("lfs", ()), "lfs_h50": ("lfs", ("--horizon", "50"))},
             paper={"lfs": (None, None, "0 at 5e7")}, small=(1, 4096, 2048),
             full=(1, 4096, 2048), title="tiny")
ARGS = ["--num-envs", "8", "--rollout-len", "16", "--eval-episodes", "4",
        "--curve-episodes", "4"]


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The tiny table, run once for the module (two rows), and the count of runs it made."""
    root = tmp_path_factory.mktemp("table")
    patch = pytest.MonkeyPatch()
    patch.setattr(paper_table, "RESULTS", str(root / "results"))
    calls, real = [], paper_table.run

    def counting(cfg):
        calls.append(cfg.method)
        return real(cfg)
    patch.setattr(paper_table, "run", counting)
    paper_table.main(TINY, ["--out", str(root / "runs"), *ARGS])
    yield root, calls
    patch.undo()


def test_table_files(built):
    root, calls = built
    assert calls == ["lfs", "lfs"]
    result = json.loads((root / "results" / "tiny_cpu.json").read_text())
    rows = {r["method"]: r for r in result["rows"]}
    assert set(rows) == {"lfs", "lfs_h50"}
    assert rows["lfs"]["sub_tasks"] is None           # a whole-task method
    assert rows["lfs"]["interactions_mean"] >= 4096
    config = json.loads((root / "runs" / "lfs_h50" / "config.json").read_text())
    assert config["config"]["horizon"] == 50          # the row's own options reached its run
    assert result["config"]["domain"] == "gridworld" and result["device"]["platform"] == "cpu"
    assert len(result["mean_curves"]["lfs"]) == len(result["curve_grid"]) == 201
    md = (root / "results" / "tiny_cpu.md").read_text()
    assert "| lfs |" in md and "0 at 5e7" in md
    assert (root / "results" / "tiny_cpu.png").exists()


def test_reuse_reads_rows_back_only_for_the_same_settings(built):
    root, calls = built
    before = len(calls)
    paper_table.main(TINY, ["--out", str(root / "runs"), "--reuse", *ARGS])
    assert len(calls) == before                       # nothing ran again
    path = root / "runs" / "lfs" / "table_row.json"
    key = json.loads(path.read_text())["key"]
    assert paper_table._saved_row(str(path), key) is not None
    assert paper_table._saved_row(str(path), {**key, "budget": 2048.0}) is None
    assert paper_table._saved_row(str(root / "runs" / "absent.json"), key) is None


def test_rows_from_different_devices_are_refused(built, tmp_path):
    root, _ = built
    out = tmp_path / "runs"
    for name in TINY.rows:
        row = json.loads((root / "runs" / name / "table_row.json").read_text())
        if name == "lfs_h50":
            row["provenance"]["device"] = {"platform": "gpu", "kind": "NVIDIA H100 80GB HBM3"}
        (out / name).mkdir(parents=True)
        (out / name / "table_row.json").write_text(json.dumps(row))
    with pytest.raises(SystemExit, match="different devices"):
        paper_table.main(TINY, ["--out", str(out), "--reuse", *ARGS])


def test_unknown_row_is_one_clear_error(capsys):
    with pytest.raises(SystemExit):
        paper_table.main(TINY, ["--methods", "lfs,qrm"])
    assert "unknown row 'qrm'" in capsys.readouterr().err
