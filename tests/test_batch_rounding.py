"""benchmarks/batch_rounding.py: the chunk it compares is the run's own, and deterministic."""

import json

from benchmarks import batch_rounding
from test_run import SMALL


def test_the_full_batch_computes_itself_alike_and_the_file_says_so(tmp_path, monkeypatch):
    monkeypatch.setattr(batch_rounding, "RESULTS", tmp_path)
    batch_rounding.main(["--tag", "t", "--steps", "1", "--", *SMALL, "--method", "lsts"])
    out = json.loads((tmp_path / "batch_rounding_cpu_t.json").read_text())
    assert [r["batch"] for r in out["rows"]] == [1]          # SMALL runs 2 trials
    assert out["config"]["run"]["trials"] == 2 and out["versions"]["jax"]
    cfg = batch_rounding.parse_config([*SMALL, "--method", "lsts", "--out", str(tmp_path)])[0]
    run = batch_rounding.Run(cfg)
    run.train(stop_after=1)
    (same,) = batch_rounding._rows(run, [cfg.trials])       # the full batch against itself
    assert same["leaves_differing"] == 0 and same["max_abs_diff"] == 0.0
