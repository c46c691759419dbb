"""`python -m lsts_jax.run`: options, run directory, resume, and one-sentence errors."""

import dataclasses
import json
import os
import subprocess
import sys
from types import SimpleNamespace

import jax
import numpy as np
import pytest

from lsts_jax.config import ConfigError, RunConfig, parse_config
from lsts_jax.run import main
from lsts_jax.trainer import CurveSchedule, Run

SMALL = ["--domain", "gridworld", "--map", "key_corridor", "--trials", "2", "--seed", "0",
         "--num-envs", "8", "--rollout-len", "64", "--minibatches", "2", "--lr", "1e-3",
         "--window", "40", "--eval-episodes", "20", "--budget", "3e5", "--progress", "false"]


def cli(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "lsts_jax.run", *args], capture_output=True,
                          text=True, timeout=timeout)


@pytest.fixture(scope="module")
def lsts_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    r = cli(*SMALL, "--method", "lsts", "--out", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    return out, r


def test_lsts_run_directory(lsts_run):
    out, r = lsts_run
    s = json.loads((out / "summary.json").read_text())
    assert {"domain", "method", "settings", "trials", "interactions_mean", "interactions_sd",
            "final_success_mean", "final_success_sd"} <= set(s)
    assert s["method"] == "lsts" and len(s["trials"]) == 2
    for t in s["trials"]:
        assert {"seed", "converged", "interactions", "final_success", "path"} <= set(t)
        assert t["converged"] and t["path"] == [[0, 1], [1, 2], [2, 3]]
        assert t["final_success"] >= 0.9
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["config"]["method"] == "lsts" and cfg["versions"]["jax"] and cfg["device"]
    lines = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    assert {"step", "trial", "edge", "q", "success", "interactions"} <= set(lines[0])
    assert (out / "curves.npz").exists()
    assert (out / "plots" / "curves.png").exists() and (out / "plots" / "dag.png").exists()
    assert "interactions_mean" in r.stdout


def assert_resumes_to(out, run_dir):
    """`--resume run_dir` ends with the trials of the uninterrupted run in `out`."""
    res = cli("--resume", str(run_dir))
    assert res.returncode == 0, res.stderr[-2000:]
    want = json.loads((out / "summary.json").read_text())
    got = json.loads((run_dir / "summary.json").read_text())
    assert got["trials"] == [dict(t) for t in want["trials"]]


def assert_frozen_state_stored_as_begun(saved, start, now, frozen) -> bool:
    """Optimiser leaves (trials, policies first) as a checkpoint stores them: a frozen
    policy's as they began, every other's, and every step count, as they are now. Returns
    whether any frozen policy's state had moved (there was something to store as it began)."""
    moved = False
    for s_leaf, i_leaf, n_leaf in zip(*(jax.tree.leaves(t) for t in (saved, start, now))):
        if s_leaf.ndim == 2:                   # Adam's step counts: kept, small
            np.testing.assert_array_equal(s_leaf, n_leaf)
            continue
        np.testing.assert_array_equal(s_leaf[frozen], i_leaf[frozen])
        np.testing.assert_array_equal(s_leaf[~frozen], n_leaf[~frozen])
        moved |= not np.array_equal(n_leaf[frozen], i_leaf[frozen])
    return moved


def test_resume_ends_with_the_same_summary(lsts_run, tmp_path):
    out, _ = lsts_run
    cfg, _ = parse_config(SMALL + ["--method", "lsts", "--out", str(tmp_path),
                                   "--checkpoint-every", "3"])
    r = Run(cfg)
    # the calls before the resume ran on a GPU: config.json goes on naming it
    h100 = {"platform": "gpu", "kind": "NVIDIA H100 80GB HBM3", "count": 1}
    (tmp_path / "config.json").write_text(json.dumps({"config": cfg.to_dict(), "device": h100}))
    assert r.train(stop_after=7) is False      # "killed" after 7 teacher steps
    del r
    assert_resumes_to(out, tmp_path)
    devices = json.loads((tmp_path / "config.json").read_text())["devices"]
    assert len(devices) == 2 and devices[0] == h100 and devices[1]["platform"] == "cpu"


@pytest.fixture(scope="module")
def dirl_c_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("dirl_c")
    r = cli(*SMALL, "--method", "dirl_c", "--edge-budget", "1e5", "--out", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    return out, r


@pytest.mark.parametrize("method", ["lsts", "dirl_c"])
def test_a_resume_past_a_learnt_edge_is_exact_without_its_training_state(method, request,
                                                                         tmp_path):
    """A checkpoint stores a learnt edge's Adam moments as they began (nothing trains that
    edge again: Teacher.frozen, LSTS's learnt edges and DiRL's evaluated ones; its step count
    stays), and the run resumed from it still ends with the same summary as one never
    interrupted."""
    out, _ = request.getfixturevalue(f"{method}_run")
    budget = ["--edge-budget", "1e5"] if method == "dirl_c" else []
    cfg, _ = parse_config(SMALL + ["--method", method, "--out", str(tmp_path),
                                   "--checkpoint-every", "0", *budget])
    r = Run(cfg)
    (tmp_path / "config.json").write_text(json.dumps({"config": cfg.to_dict()}))
    while not r._frozen_policies().any():
        assert r.train(stop_after=1) is False
    frozen = r._frozen_policies()
    assert not frozen.all()                    # some edge of a trial still trains
    r.save_checkpoint()
    saved = r.read_checkpoint(str(tmp_path))["carry"].opt_state
    start, now = r._initial_carry().opt_state, r.full_carry().opt_state
    # the learnt edge had trained: there was state to store as it began
    assert assert_frozen_state_stored_as_begun(saved, start, now, frozen)
    del r
    assert_resumes_to(out, tmp_path)


def test_a_checkpoint_once_the_wall_time_has_passed(tmp_path):
    """--checkpoint-seconds S writes a checkpoint at the first teacher step S seconds after
    the last one (or the start), whatever --checkpoint-every says (0 here: never by steps)."""
    cfg, _ = parse_config(SMALL + ["--method", "lsts", "--out", str(tmp_path),
                                   "--checkpoint-every", "0", "--checkpoint-seconds", "3600"])
    r = Run(cfg)
    ckpt = tmp_path / "checkpoints" / "last.pkl"
    r.train(stop_after=1)
    assert not ckpt.exists()                  # an hour has not passed
    r.checkpointed -= 3600                    # now it has
    r.train(stop_after=1)
    assert ckpt.exists() and r.read_checkpoint(str(tmp_path))["step"] == 2
    r.train(stop_after=1)                     # the clock starts again at the checkpoint
    assert r.read_checkpoint(str(tmp_path))["step"] == 2


def test_compaction_parks_finished_trials(tmp_path):
    """Once at most half the batch is live, finished trials leave the running batch: their
    parked carries stay as they were, every trial still evaluates, and a checkpoint taken
    after the compaction restores the same batch and numbers."""
    args = SMALL[:SMALL.index("--trials")] + ["--trials", "3"] + SMALL[SMALL.index("--seed"):]
    cfg, _ = parse_config(args + ["--method", "lsts", "--out", str(tmp_path),
                                  "--checkpoint-every", "0"])
    r = Run(cfg)
    r.train(stop_after=2)
    r.teachers[1].done = True
    r._compact()
    assert r.live == [0, 1, 2]            # 2 of 3 still learning: more than half, no change
    r._curve_point()
    before = jax.device_get(r.carry)
    r.teachers[2].done = True
    r._compact()
    assert r.live == [0] and r.parked is not None
    parked = r.full_carry()
    r._curve_point()                      # evaluates the running batch only, on its carry
    first, second = (np.array(c["success"]) for c in r.eval_curve)
    np.testing.assert_array_equal(second[1:], first[1:])    # parked: their last point
    for a, b in zip(jax.tree.leaves(before), jax.tree.leaves(parked)):
        np.testing.assert_array_equal(a, b)                 # evaluation left training alone
    r.train()
    full = r.full_carry()
    assert all(x.shape[0] == 3 for x in jax.tree.leaves(full))
    for a, b in zip(jax.tree.leaves(parked), jax.tree.leaves(full)):
        np.testing.assert_array_equal(a[1:], b[1:])          # parked trials untouched
    r.save_checkpoint()
    again = Run(cfg)
    again.load_checkpoint(str(tmp_path))
    assert again.live == [0]
    # the checkpoint holds every leaf but the training state of frozen policies (all of a
    # finished trial's), which it stores as it began
    frozen, start, back = r._frozen_policies(), r._initial_carry(), again.full_carry()
    assert frozen[1:].all()
    for a, b in zip(jax.tree.leaves(full.replace(opt_state=())),
                    jax.tree.leaves(back.replace(opt_state=()))):
        np.testing.assert_array_equal(a, b)
    assert_frozen_state_stored_as_begun(back.opt_state, start.opt_state, full.opt_state, frozen)
    s = r.write_outputs()
    assert s["trials"][0]["converged"] and s["trials"][0]["final_success"] >= 0.9
    assert len(s["trials"]) == 3


def test_a_trials_evaluation_stops_counting_at_its_own_episodes(tmp_path):
    """The batch evaluates until its slowest trial has `episodes`; a quick trial's rate is
    from its own first chunks that reach them, not diluted by the chunks its neighbour needs."""
    cfg, _ = parse_config(SMALL + ["--method", "lsts", "--out", str(tmp_path)])
    r = Run(cfg)
    chunks = iter(range(100))

    def chunk(carry, plan):
        """Trial 0: 10 episodes a chunk, all won in the first; trial 1: 1 lost episode."""
        first = next(chunks) == 0
        return carry, SimpleNamespace(
            episodes=np.array([10.0, 1.0]), episode_successes=np.array([10.0 * first, 0.0]),
            eval_steps=np.array([50.0, 50.0]), segments=np.full((2, r.view.num_tasks), 2.0),
            successes=np.array([[2.0 * first] * r.view.num_tasks, [0.0] * r.view.num_tasks]))

    r._chunk = lambda train, sharding: chunk
    rate, steps, edge = r._evaluate(r.carry, [0, 1], 10)
    assert next(chunks) == 10                    # trial 1 needed 10 chunks
    np.testing.assert_array_equal(rate, [1.0, 0.0])
    np.testing.assert_array_equal(steps, [50.0, 500.0])
    np.testing.assert_array_equal(edge, [[1.0] * r.view.num_tasks, [0.0] * r.view.num_tasks])


def test_curve_schedule():
    fixed, geometric = CurveSchedule(10), CurveSchedule(10, 1.5)
    assert [s for s in range(1, 60) if s in fixed] == [10, 20, 30, 40, 50]
    # p -> max(p + 10, ceil(1.5 p)): 10, 20, 30, 45, 68, 102, ...
    assert [s for s in range(1, 110) if s in geometric] == [10, 20, 30, 45, 68, 102]
    assert 5 not in CurveSchedule(0)


def test_lfs_runs(tmp_path):
    r = cli(*SMALL[:-4], "--budget", "2e4", "--progress", "false", "--method", "lfs",
            "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["method"] == "lfs"
    assert all(t["converged"] or t["interactions"] >= 2e4 for t in s["trials"])


@pytest.mark.parametrize("args, fragment", [
    (["--methd", "lsts"], "unrecognized arguments: --methd"),
    (["--method", "nope"], "--method: choose one of"),
    (["--trials", "two"], "--trials: expected int, got 'two'"),
    (["--eta", "1.5"], "--eta: must lie in [0, 1]"),
    (["--checkpoint-seconds", "-1"], "--checkpoint-seconds: must be 0 (by steps only)"),
    (["--spec", "achieve dor_open"], "unknown predicate 'dor_open'"),
    (["--map", "atlantis"], "unknown gridworld map 'atlantis'"),
    (["--domain", "search_rescue", "--map", "key_corridor"],
     "--map: only the gridworld domain takes a map"),
    (["--domain", "turtlebot", "--domain-options", "foo=1"], "domain 'turtlebot' has no option"),
    (["--domain-options", "view_size"], "expected key=value, got 'view_size'"),
    (["--resume", "/nonexistent"], "--resume: /nonexistent/config.json is missing"),
])
def test_bad_options_exit_2(args, fragment, tmp_path, capsys):
    """In-process (`main`, as the command calls it), so that the cases cost one import."""
    try:
        code = main([*args, "--out", str(tmp_path / "x")])
    except SystemExit as exit_:             # argparse's own errors
        code = exit_.code
    assert code == 2
    assert fragment in capsys.readouterr().err
    assert not (tmp_path / "x" / "summary.json").exists()


def test_the_command_exits_2_with_one_sentence(tmp_path):
    """The real command: a bad spec is one sentence (and its caret line), exit 2, no traceback."""
    r = cli("--spec", "achieve dor_open", "--out", str(tmp_path / "x"), timeout=120)
    assert r.returncode == 2
    assert "unknown predicate 'dor_open'" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "x" / "summary.json").exists()


def test_recorded_settings_name_a_map_only_for_the_gridworld():
    """config.json (`to_dict`) names the map where there is a choice of maps, and what it
    records builds the same configuration again (what `--resume` does)."""
    for domain, has_map in (("gridworld", True), ("search_rescue", False)):
        cfg, _ = parse_config(["--domain", domain, "--out", "x"])
        d = cfg.to_dict()
        assert ("map" in d) == has_map
        assert RunConfig.from_dict(d) == cfg


def test_recorded_settings_name_the_reached_ring_where_it_counts(tmp_path):
    """config.json records `reached_buffer` in reached mode or where it was set, so that a run
    recorded before the option existed (Table 2's chain-mode checkpoints) still resumes
    (benchmarks/paper_table.py `_same_run`), and a reached-mode record without it rebuilds
    the ring of 64 it ran with."""
    from benchmarks.paper_table import _same_run

    for options, recorded in (([], False), (["--reset-mode", "reached"], True),
                              (["--reached-buffer", "32"], True)):
        cfg, _ = parse_config(["--out", str(tmp_path), *options])
        d = cfg.to_dict()
        assert ("reached_buffer" in d) == recorded
        assert RunConfig.from_dict(d) == cfg
    cfg, _ = parse_config(["--out", str(tmp_path)])
    earlier = {k: v for k, v in cfg.to_dict().items() if k != "reached_buffer"}
    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "checkpoints" / "last.pkl").write_bytes(b"")
    (tmp_path / "config.json").write_text(json.dumps({"config": earlier}))
    assert _same_run(str(tmp_path), cfg)
    old = {**earlier, "reset_mode": "reached"}
    assert RunConfig.from_dict(old).reached_buffer == 64
    reached, _ = parse_config(["--out", str(tmp_path), "--reset-mode", "reached"])
    (tmp_path / "config.json").write_text(json.dumps({"config": old}))
    assert not _same_run(str(tmp_path), reached)


def test_config_files(tmp_path):
    (tmp_path / "c.yaml").write_text("method: lsts_ct\ntrials: 3\nnum-envs: 32\n")
    cfg, _ = parse_config(["--config", str(tmp_path / "c.yaml"), "--trials", "4"])
    assert (cfg.method, cfg.trials, cfg.num_envs) == ("lsts_ct", 4, 32)
    (tmp_path / "c.json").write_text(json.dumps({"colour": "red"}))
    with pytest.raises(ConfigError, match="unknown option 'colour'"):
        parse_config(["--config", str(tmp_path / "c.json")])
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(ConfigError, match="not valid JSON"):
        parse_config(["--config", str(tmp_path / "bad.json")])


def test_presets_sit_under_config_files_and_flags(tmp_path, capsys):
    """`--preset panda` is the arm's learnt settings; a config file overrides it and a flag
    overrides both; every preset names only real options and validates; an unknown preset is
    one sentence and exit 2."""
    from lsts_jax.presets import PRESETS

    cfg, _ = parse_config(["--preset", "panda"])
    assert (cfg.domain, cfg.reset_mode, cfg.budget, cfg.num_envs, cfg.her_greedy_envs) == \
        ("panda", "reached", 4e6, 64, 8)
    assert cfg.spec == "achieve near1 ; achieve p1 ; achieve near2 ; achieve p2"
    (tmp_path / "c.json").write_text(json.dumps({"num_envs": 32, "her_batches": 160}))
    cfg, _ = parse_config(["--preset", "panda", "--config", str(tmp_path / "c.json"),
                           "--her-batches", "80", "--her-target-every", "40"])
    assert (cfg.num_envs, cfg.her_batches, cfg.her_batch_size) == (32, 80, 256)
    for name in PRESETS:
        parse_config(["--preset", name])
    assert main(["--preset", "nope"]) == 2
    assert "unknown preset 'nope'; choose from panda" in capsys.readouterr().err


def test_a_domain_note_on_its_own_spec_shows_only_when_the_run_keeps_that_spec(monkeypatch,
                                                                              capsys):
    """Panda's note (its paper spec learns nothing at HER's defaults; `--preset panda` does)
    is printed for a run on the domain's own spec, not for one that names another."""
    import lsts_jax.trainer as trainer
    from lsts_jax.domains.panda import DEFAULT_SPEC_NOTE

    assert "--preset panda" in DEFAULT_SPEC_NOTE
    make = trainer.make_domain

    def noted(name, **kwargs):
        domain = make(name, **kwargs)
        return dataclasses.replace(domain, notes={**domain.notes, "default_spec_note": "NOTE"})

    monkeypatch.setattr(trainer, "make_domain", noted)
    Run(parse_config(SMALL)[0])
    assert "NOTE" in capsys.readouterr().err
    Run(parse_config([*SMALL, "--spec", "achieve key"])[0])
    assert "NOTE" not in capsys.readouterr().err


def test_sharded_trials_match_unsharded(tmp_path):
    """Under 2 forced host devices, sharding the trial axis changes no number: 2 trials run
    sharded, and once compaction leaves 1 (which 2 devices do not divide) it runs unsharded."""
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    # both runs at once: each compiles for most of its time, on one core of its own
    procs = {shard: subprocess.Popen([sys.executable, "-m", "lsts_jax.run", *SMALL, "--method",
                                      "lsts", "--budget", "6e4", "--shard", shard,
                                      "--out", str(tmp_path / shard)],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                     text=True, env=env)
             for shard in ("true", "false")}
    for proc in procs.values():
        err = proc.communicate(timeout=600)[1]
        assert proc.returncode == 0, err[-2000:]
    sharded, plain = (json.loads((tmp_path / shard / "summary.json").read_text())
                      for shard in procs)
    assert sharded["trials"] == plain["trials"]


@pytest.mark.slow
def test_issue_command_lfs_nine_rooms(tmp_path):
    """The issue's own command, at its size: LFS on NineRooms, 2 trials, budget 2e5."""
    r = cli("--domain", "gridworld", "--method", "lfs", "--trials", "2", "--budget", "2e5",
            "--progress", "false", "--out", str(tmp_path), timeout=1800)
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads((tmp_path / "summary.json").read_text())
    assert all(t["interactions"] >= 2e5 or t["converged"] for t in s["trials"])
