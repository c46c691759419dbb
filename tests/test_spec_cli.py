"""`python -m lsts_jax.spec`: outputs, exit codes, one-sentence errors and no tracebacks."""

import json
import subprocess
import sys

import pytest

from lsts_jax.spec import to_json


def run(*args):
    return subprocess.run([sys.executable, "-m", "lsts_jax.spec", *args],
                          capture_output=True, text=True, timeout=120)


def test_json_matches_to_json(grid_spec, grid_predicates):
    r = run(grid_spec, "--predicates", ",".join(grid_predicates), "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout) == to_json(grid_spec, grid_predicates)


def test_summary_dot_and_png(tmp_path, grid_spec):
    r = run(grid_spec)
    assert r.returncode == 0 and "5 nodes, 5 edges, 2 q0 -> F paths" in r.stdout
    r = run(grid_spec, "--dot")
    assert r.returncode == 0 and r.stdout.startswith("digraph")
    png = tmp_path / "g.png"
    r = run(grid_spec, "--png", str(png))
    assert r.returncode == 0 and png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("args, fragment", [
    (["achieve a ;; achieve b"], "line 1, column 12"),
    (["achieve dor_open", "--predicates", "door_open,goal"], "did you mean 'door_open'"),
    (["achieve a", "--predicates", "a,b-c"], "'b-c' is not a valid predicate name"),
    (["achieve a", "--png", "/nonexistent-dir/x.png"], "cannot write /nonexistent-dir/x.png"),
])
def test_bad_input_exits_2_with_one_message(args, fragment):
    r = run(*args)
    assert r.returncode == 2
    assert fragment in r.stderr
    assert "Traceback" not in r.stderr and r.stdout == ""
