"""benchmarks/paper_table.py: a tiny table end to end, gathering rows with --reuse, and
benchmarks/pool_rows.py pooling two runs of it."""

import dataclasses
import json
import os
import shutil

import numpy as np
import pytest
from scipy import stats

from benchmarks import paper_table, pool_rows
from benchmarks.paper_table import Table
from lsts_jax import runio
from lsts_jax.config import parse_config
from lsts_jax.trainer import Run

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

    def counting(cfg, resume=None):
        calls.append(cfg.method)
        return real(cfg, resume)
    patch.setattr(paper_table, "run", counting)
    paper_table.main(TINY, ["--out", str(root / "runs"), *ARGS])
    yield root, calls
    patch.undo()


def test_a_stopped_trial_reads_its_final_evaluation_converged_or_not():
    """From its stop on, a trial's curve is its final evaluation whether or not it converged
    (DiRL^c stops unconverged with a path); before it, the last curve point at or before x."""
    npz = {"eval_interactions": np.array([[0, 0], [100, 100]]),
           "eval_success": np.array([[0.0, 0.0], [0.2, 0.5]])}
    grid = np.array([50, 100, 150, 300])
    got = paper_table.curve_on_grid(npz, grid, final_success=np.array([0.9, 0.1]),
                                    stopped_at=np.array([150, 300]))
    np.testing.assert_allclose(got, [[0.0, 0.2, 0.9, 0.9], [0.0, 0.5, 0.5, 0.1]])


def test_a_run_stopped_before_its_first_evaluation_has_a_curve():
    """A smoke run's budget can end before the first evaluation: curves.npz then has no curve
    points, and the curve is 0 until the stop and the final evaluation after it."""
    got = paper_table.curve_on_grid({}, np.array([50, 100, 150]), final_success=np.array([0.5]),
                                    stopped_at=np.array([100]))
    np.testing.assert_allclose(got, [[0.0, 0.5, 0.5]])


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("a, b, want", [
    ([0.0, 0.0, 0.0], [0.0, 0.0], (0.0, 1.0)),             # a smoke run: nothing to tell apart
    ([5e7, 5e7], [1e6, 1e6, 1e6], (np.inf, 0.0)),          # two values, no spread
    ([0.2, 0.2], [0.5, 0.5], (-np.inf, 0.0)),
    ([0.61, 0.70, 0.74], [0.76, 0.70, 0.84], None),       # spread: scipy's Welch test
    ([0.7], [0.76, 0.70, 0.84], (0.0, 1.0)),               # one trial: no variance to test
    ([0.82, 0.80, 0.86], [1.0, 1.0, 1.0], (-9.8270763, 0.01019692)),  # one without spread
])
def test_welch_decides_samples_without_spread_without_a_warning(a, b, want):
    got = paper_table.welch(a, b)
    if want is None:
        r = stats.ttest_ind(a, b, equal_var=False)
        want = (r.statistic, r.pvalue)
    assert (got["t"], got["p"]) == pytest.approx(want)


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
    assert [d["platform"] for d in result["cards"]["lfs_h50"]] == ["cpu"]   # run() recorded it
    assert len(result["mean_curves"]["lfs"]) == len(result["curve_grid"]) == 201
    md = (root / "results" / "tiny_cpu.md").read_text()
    assert "| lfs |" in md and "0 at 5e7" in md
    assert "| row | t | p |" not in md and "none: the table has no LSTS row" in md  # no test
    assert (root / "results" / "tiny_cpu.png").exists()
    assert result["first_crossing_also"] == {} and "crosses 95% at |\n" in md


def test_further_levels_add_a_first_crossing_column_each(built, monkeypatch):
    """`--also-at` adds a column and a JSON entry per level: each row's first crossing of its
    mean curve, or never (the tiny rows learn nothing, so never here; a crossing prints as
    the threshold's does)."""
    root, calls = built
    before = len(calls)
    monkeypatch.setattr(paper_table, "RESULTS", str(root / "results"))
    paper_table.main(TINY, ["--out", str(root / "runs"), "--reuse", "--tag", "also",
                            "--also-at", "0.5,1", *ARGS])
    assert len(calls) == before
    result = json.loads((root / "results" / "tiny_cpu_also.json").read_text())
    assert result["first_crossing_also"] == {"0.5": {"lfs": None, "lfs_h50": None},
                                             "1": {"lfs": None, "lfs_h50": None}}
    md = (root / "results" / "tiny_cpu_also.md").read_text()
    assert "| crosses 95% at | crosses 50% at | crosses 100% at |" in md
    assert "| never | never | never |" in md
    md = paper_table._markdown(TINY, result["rows"], result["first_crossing"], {}, {}, 1e7,
                               "f.png", 0.95, {"0.5": {"lfs": 2.32e6, "lfs_h50": None}}, [])
    assert "| never | 2.32e+06 |" in md and "| never | never |" in md


def test_reuse_reads_rows_back_only_for_the_same_settings(built):
    root, calls = built
    before = len(calls)
    paper_table.main(TINY, ["--out", str(root / "runs"), "--reuse", *ARGS])
    assert len(calls) == before                       # nothing ran again
    # an option that lays the program out differently changes no number: rows still match
    paper_table.main(TINY, ["--out", str(root / "runs"), "--reuse", "--unroll", "4", *ARGS])
    assert len(calls) == before
    assert paper_table._numbers_options(["--unroll", "4", "--horizon", "50", "--unroll=2"]) \
        == ["--horizon", "50"]
    runs = str(root / "runs")
    key = json.loads((root / "runs" / "lfs" / "table_row.json").read_text())["key"]
    assert paper_table._saved_row(TINY, runs, "lfs", key) is not None
    assert paper_table._saved_row(TINY, runs, "lfs", {**key, "budget": 2048.0}) is None
    assert paper_table._saved_row(TINY, runs, "absent", key) is None


def test_a_row_read_back_names_the_options_it_ran_with_that_differ_now(built, tmp_path, capsys):
    """The key holds the table's settings, not a row's own options (bench_panda's come from a
    preset): a row whose config.json records another value is read back with a warning that
    names the option; an unchanged row, or one without config.json, without any."""
    root, _ = built
    shutil.copytree(root / "runs" / "lfs", tmp_path / "lfs")
    key = json.loads((tmp_path / "lfs" / "table_row.json").read_text())["key"]
    options = key["run_options"]
    assert paper_table._saved_row(TINY, str(tmp_path), "lfs", key, options, warn=True)
    assert capsys.readouterr().err == ""
    record = json.loads((tmp_path / "lfs" / "config.json").read_text())
    record["config"]["window"] += 1
    (tmp_path / "lfs" / "config.json").write_text(json.dumps(record))
    assert paper_table._saved_row(TINY, str(tmp_path), "lfs", key, options, warn=True)
    assert "row lfs under" in (err := capsys.readouterr().err) and "values of window" in err
    record["config"]["colour"] = "red"            # an option this code does not know
    (tmp_path / "lfs" / "config.json").write_text(json.dumps(record))
    assert paper_table._saved_row(TINY, str(tmp_path), "lfs", key, options, warn=True)
    assert "config.json (unreadable)" in capsys.readouterr().err
    (tmp_path / "lfs" / "config.json").unlink()
    assert paper_table._saved_row(TINY, str(tmp_path), "lfs", key, options, warn=True)
    assert capsys.readouterr().err == ""


def test_the_edge_budget_decides_reuse_only_for_the_methods_it_changes(built, tmp_path):
    """A table that reruns DiRL^c at another cap reads its LFS row back; a DiRL^c row saved
    at one cap is not taken for another."""
    root, _ = built
    saved = json.loads((root / "runs" / "lfs" / "table_row.json").read_text())
    key = saved["key"]
    other_cap = {**key, "edge_budget": 2 * key["edge_budget"]}
    assert paper_table._saved_row(TINY, str(root / "runs"), "lfs", other_cap) is not None
    table = dataclasses.replace(TINY, rows={"dirl_c": ("dirl_c", ())})
    (tmp_path / "dirl_c").mkdir()
    runio.write_json(str(tmp_path / "dirl_c" / "table_row.json"), saved)
    assert paper_table._saved_row(table, str(tmp_path), "dirl_c", key) is not None
    assert paper_table._saved_row(table, str(tmp_path), "dirl_c", other_cap) is None


def test_a_cut_off_row_resumes_and_ends_as_if_uninterrupted(built, tmp_path, monkeypatch):
    """A row killed mid-run (a GPU call's time limit) goes on from its checkpoint under
    --reuse, and its trials end exactly as the row run in one go; its wall times add up."""
    root, _ = built
    monkeypatch.setattr(paper_table, "CHECKPOINT_EVERY", 4)
    real = paper_table.run

    def cut_off(cfg, resume=None):
        r = Run(cfg)
        runio.write_json(os.path.join(cfg.out, "config.json"), {"config": cfg.to_dict()})
        r.train(stop_after=10)                 # checkpointed at step 8, then "killed"
        raise KeyboardInterrupt
    monkeypatch.setattr(paper_table, "run", cut_off)
    out = tmp_path / "runs"
    with pytest.raises(KeyboardInterrupt):
        paper_table.main(TINY, ["--out", str(out), "--methods", "lfs", *ARGS])
    assert (out / "lfs" / "checkpoints" / "last.pkl").exists()
    resumed = []
    monkeypatch.setattr(paper_table, "run", lambda cfg, resume=None: resumed.append(resume)
                        or real(cfg, resume))
    paper_table.main(TINY, ["--out", str(out), "--methods", "lfs", "--reuse", *ARGS])
    assert resumed == [str(out / "lfs")]
    assert not (out / "lfs" / "checkpoints").exists()       # the row file holds it now
    got = json.loads((out / "lfs" / "table_row.json").read_text())
    want = json.loads((root / "runs" / "lfs" / "table_row.json").read_text())
    assert got["curve"] == want["curve"]
    for k in ("interactions_mean", "final_success_mean", "converged"):
        assert got["row"][k] == want["row"][k]


def test_jobs_run_rows_in_processes_of_their_own(built, tmp_path):
    """--jobs 2: both rows at once, each in a spawned process; the table gathers them and
    they equal the rows run one after the other."""
    root, _ = built
    paper_table.main(TINY, ["--out", str(tmp_path), "--jobs", "2", "--rows-only", *ARGS])
    for name in TINY.rows:
        got = json.loads((tmp_path / name / "table_row.json").read_text())
        want = json.loads((root / "runs" / name / "table_row.json").read_text())
        assert got["curve"] == want["curve"] and got["row"]["trials"] == want["row"]["trials"]


H100 = {"platform": "gpu", "kind": "NVIDIA H100 80GB HBM3", "count": 1}
H200 = {"platform": "gpu", "kind": "NVIDIA H200", "count": 1}


def _rows_on(root, out, devices):
    """The built rows copied to `out`, each row's provenance edited to name `devices[row]`:
    a record (one device, as rows recorded before they kept a history) or a list."""
    for name in TINY.rows:
        row = json.loads((root / "runs" / name / "table_row.json").read_text())
        record = devices[name]
        row["provenance"].pop("devices", None)
        row["provenance"].update({"devices": record} if isinstance(record, list)
                                 else {"device": record})
        (out / name).mkdir(parents=True)
        (out / name / "table_row.json").write_text(json.dumps(row))


def test_rows_of_several_cards_gather_into_one_table_that_names_them(built, tmp_path,
                                                                     monkeypatch):
    """An H200 row beside one begun on an H100 and finished on an H200: one table, named by
    both cards, whose markdown and JSON say which row ran where (interactions compare across
    cards; wall times do not)."""
    root, _ = built
    monkeypatch.setattr(paper_table, "RESULTS", str(tmp_path / "results"))
    _rows_on(root, tmp_path / "runs", {"lfs": H200, "lfs_h50": [H100, H200]})
    paper_table.main(TINY, ["--out", str(tmp_path / "runs"), "--reuse", *ARGS])
    result = json.loads((tmp_path / "results" / "tiny_gpu-h100-h200.json").read_text())
    assert result["cards"] == {"lfs": [H200], "lfs_h50": [H100, H200]}
    md = (tmp_path / "results" / "tiny_gpu-h100-h200.md").read_text()
    assert "(lfs on gpu-h200; lfs_h50 on gpu-h100 then gpu-h200)" in md


def test_rows_of_one_card_name_no_cards_and_rows_of_two_platforms_are_refused(
        built, tmp_path, monkeypatch):
    root, _ = built
    monkeypatch.setattr(paper_table, "RESULTS", str(tmp_path / "results"))
    _rows_on(root, tmp_path / "h100", {"lfs": H100, "lfs_h50": [H100]})
    paper_table.main(TINY, ["--out", str(tmp_path / "h100"), "--reuse", *ARGS])
    assert "more than one card" not in (tmp_path / "results" / "tiny_gpu-h100.md").read_text()
    cpu = json.loads((root / "runs" / "lfs" / "table_row.json").read_text())["provenance"]
    _rows_on(root, tmp_path / "mixed", {"lfs": cpu["device"], "lfs_h50": H100})
    with pytest.raises(SystemExit, match=r"different platforms \(rows ran on cpu and gpu-h100"):
        paper_table.main(TINY, ["--out", str(tmp_path / "mixed"), "--reuse", *ARGS])


@pytest.mark.parametrize("argv, message", [(["--methods", "lfs,qrm"], "unknown row 'qrm'"),
                                           (["--threshold", "95"], "success rate in (0, 1]"),
                                           (["--also-at", "0.5,2"], "success rates in (0, 1]"),
                                           (["--also-at", "half"], "comma-separated list")])
def test_bad_options_are_one_clear_error(capsys, argv, message):
    with pytest.raises(SystemExit):
        paper_table.main(TINY, argv)
    assert message in capsys.readouterr().err


@pytest.fixture(scope="module")
def seed1(built, tmp_path_factory):
    """The tiny table's rows run again at seed 1: a second source to pool with the first."""
    out = tmp_path_factory.mktemp("seed1") / "runs"
    paper_table.main(TINY, ["--out", str(out), "--rows-only", "--seed", "1", *ARGS])
    return out


def test_runs_at_other_seeds_pool_into_one_row_per_method(built, seed1, tmp_path,
                                                           monkeypatch):
    """pool_rows: every trial of both runs in one row, Welch tests over the pooled trials
    (no LSTS row: the first row is the reference), the sources and their seeds recorded."""
    root, _ = built
    monkeypatch.setattr(pool_rows, "RESULTS", str(tmp_path))
    pool_rows.main([str(root / "runs"), str(seed1), "--name", "pooled"])
    got = json.loads((tmp_path / "pooled.json").read_text())
    rows = {r["method"]: r for r in got["rows"]}
    assert set(rows) == set(TINY.rows) and got["reference"] == "lfs"
    for name, r in rows.items():
        want = [t["interactions"] for src in (root / "runs", seed1)
                for t in json.loads((src / name / "summary.json").read_text())["trials"]]
        assert r["trials"] == 2 and r["interactions"] == want
        assert r["interactions_mean"] == pytest.approx(np.mean(want))
        seeds = [s for src in got["sources"][name] for s in src["seeds"]]
        assert len(set(seeds)) == 2
    t = got["t_tests"]["lfs_h50"]["final_success"]
    want = stats.ttest_ind(rows["lfs"]["final_success"], rows["lfs_h50"]["final_success"],
                           equal_var=False)
    assert t["t"] == pytest.approx(float(np.nan_to_num(want.statistic)))
    assert len(got["mean_curves"]["lfs"]) == len(got["curve_grid"]) == 201
    assert "| lfs_h50 | 2 |" in (tmp_path / "pooled.md").read_text()
    assert (tmp_path / "pooled.png").exists()


def _edited_copy(src, dst, name, edit):
    """`src` copied to `dst` with row `name`'s table_row.json changed by `edit`."""
    shutil.copytree(src, dst)
    path = dst / name / "table_row.json"
    saved = json.loads(path.read_text())
    edit(saved)
    path.write_text(json.dumps(saved))
    return dst


@pytest.mark.parametrize("at_seed1, edit, message", [
    (False, lambda s: None, "trial seed .* comes in more than one source"),
    (True, lambda s: s["key"].update(budget=2048.0), "ran other settings"),
    (True, lambda s: s["provenance"].update(devices=[{"platform": "gpu", "kind": "NVIDIA H100"}]),
     r"different platforms \(rows ran on cpu and gpu-h100\)")],
    ids=["same seeds", "other settings", "other platform"])
def test_pooling_refuses_what_is_not_one_experiment(built, seed1, tmp_path, monkeypatch,
                                                    at_seed1, edit, message):
    """The same seeds twice, other settings, another platform: one clear refusal, no file."""
    root, _ = built
    monkeypatch.setattr(pool_rows, "RESULTS", str(tmp_path / "results"))
    other = _edited_copy(seed1 if at_seed1 else root / "runs", tmp_path / "other", "lfs", edit)
    with pytest.raises(SystemExit, match=message):
        pool_rows.main([str(root / "runs"), str(other), "--name", "bad"])
    assert not (tmp_path / "results").exists()


def test_bench_panda_rows_run_the_settings_the_arm_learnt_under():
    """`make bench-panda` runs the three rows with the settings of every converged arm probe
    (docs/PANDA.md), not the paper's spec at HER's defaults, under which the arm learnt nothing;
    options given after them (the paper's spec) still win; the planar surrogate keeps its own."""
    from benchmarks.bench_panda import PANDA
    from benchmarks.bench_planar_push import PLANAR_PUSH

    assert set(PANDA.rows) == {"lsts", "dirl_c", "lfs"} and PANDA.full == (5, 4e6, 2e6)
    assert (PANDA.threshold, PANDA.also_at) == (0.9, (0.5,))  # LSTS's whole task stays below 90 %
    for method, options in PANDA.rows.values():
        cfg, _ = parse_config(["--domain", "panda", "--method", method, *options])
        assert cfg.spec == "achieve near1 ; achieve p1 ; achieve near2 ; achieve p2"
        assert cfg.domain_options == "start=push,gripper=closed,spots=true"
        assert (cfg.num_envs, cfg.her_batches, cfg.her_batch_size, cfg.her_target_every,
                cfg.her_greedy_envs, cfg.eval_episodes) == (64, 320, 256, 40, 8, 64)
    paper, _ = parse_config(["--domain", "panda", *PANDA.rows["lsts"][1],
                             "--spec", "achieve p1 ; achieve p2"])
    assert paper.spec == "achieve p1 ; achieve p2"
    # a reached-mode row runs what `--preset panda` runs, but for the budgets the table sets
    _, budget, edge_budget = PANDA.full
    sizes = ["--budget", str(budget), "--edge-budget", str(edge_budget)]
    row, _ = parse_config(["--domain", "panda", *PANDA.rows["lsts"][1], "--reset-mode",
                           "reached", *sizes])
    assert row == parse_config(["--preset", "panda", *sizes])[0]
    for method, options in PLANAR_PUSH.rows.values():
        cfg, _ = parse_config(["--domain", "planar_push", "--method", method, *options])
        assert (cfg.num_envs, cfg.her_greedy_envs, cfg.domain_options) == (8, 0, "")


class _InlineProcess:
    """A stand-in for a spawned process that runs its target at start (no new interpreter)."""

    def __init__(self, target, args):
        self.target, self.args, self.exitcode = target, args, None

    def start(self):
        self.target(*self.args)
        self.exitcode = 0

    def is_alive(self):
        return False


def test_a_tables_setting_goes_into_every_full_size_row_once_and_not_into_small(
        tmp_path, monkeypatch):
    """A table's `setting` runs before the command line's options at full size, in every row
    and once also when --jobs hands the rows to processes of their own; --small leaves it out."""
    table = dataclasses.replace(TINY, setting=("--horizon", "60"))
    monkeypatch.setattr(paper_table, "RESULTS", str(tmp_path / "results"))
    monkeypatch.setattr(paper_table.multiprocessing, "get_context",
                        lambda method: type("Inline", (), {"Process": _InlineProcess}))
    for argv, want in ((["--jobs", "2"], ["--horizon", "60", *ARGS]), (["--small"], ARGS)):
        out = tmp_path / argv[0].lstrip("-")
        paper_table.main(table, ["--out", str(out), "--rows-only", *argv, *ARGS])
        for name in table.rows:
            saved = json.loads((out / name / "table_row.json").read_text())
            assert saved["key"]["run_options"] == want
        horizon = json.loads((out / "lfs" / "config.json").read_text())["config"]["horizon"]
        assert horizon == (60 if argv[0] == "--jobs" else 0)
    # the table's files name the setting its rows ran under
    paper_table.main(table, ["--out", str(tmp_path / "jobs"), "--reuse", *ARGS])
    assert "Every row ran with `--horizon 60 --num-envs 8" in (
        tmp_path / "results" / "tiny_cpu.md").read_text()


def test_table2_gathers_the_hall_key_rows_the_gpu_ran(monkeypatch, capsys):
    """`make table2`'s setting is that of the GPU rows under
    benchmarks/results/table2_gpu-h100_hall_key_rows/: --reuse reads them back as they are,
    with nothing run again and no option named as changed."""
    from benchmarks.table2 import TABLE2

    def refuse(cfg, resume=None):
        raise AssertionError(f"row {cfg.method} ran again")
    monkeypatch.setattr(paper_table, "run", refuse)
    # not paper_table.RESULTS, which the module's `built` fixture points elsewhere
    rows = os.path.join(os.path.dirname(__file__), "..", "benchmarks", "results",
                        "table2_gpu-h100_hall_key_rows")
    paper_table.main(TABLE2, ["--out", rows, "--reuse", "--rows-only",
                              "--methods", "gsrs,lfs,tscl"])
    assert "ran with other values" not in capsys.readouterr().err
    assert TABLE2.setting == ("--domain-options", "key=hall", "--chunk-updates", "16")
