"""Shared fixtures: the paper's gridworld objective and its domain's predicate order."""

import os
import shutil
import tempfile

import pytest

GRID_SPEC = ("((achieve hard_key or achieve easy_key) ; achieve door_open ; achieve goal) "
             "ensuring !lava")
GRID_PREDICATES = ("hard_key", "easy_key", "door_open", "goal", "lava")


@pytest.fixture
def grid_spec():
    return GRID_SPEC


@pytest.fixture
def grid_predicates():
    return GRID_PREDICATES


def pytest_configure(config):
    """One XLA compilation cache for the whole session, shared with the runs that tests start in
    subprocesses: most of the suite's time is compiling, and many tests (and their `python -m
    lsts_jax.run` children) build the same programs. The xdist workers inherit it from the
    controller, which configures first; an entry one worker reads while another is still
    writing it fails to decompress, and JAX then warns and compiles it again. A fresh directory
    per session, so a run never reads another checkout's programs; compiled programs give the
    same numbers as uncached ones, so no test's result depends on it."""
    # Most of the suite's time is XLA optimising programs that then run for a second or two: its
    # LLVM passes cost more than they save here (1.5x on a typical test, measured on 2 cores).
    # Every test compares programs compiled under the same flags, so none depends on it.
    os.environ.setdefault("JAX_DISABLE_MOST_OPTIMIZATIONS", "1")
    # JAX caches only programs that took at least a second to compile; with the optimiser off
    # most of the suite's programs take less, and compiling them again and again was a third of
    # the suite's time (tests/test_baselines.py + test_run.py, serial: 562 s -> 357 s with 0).
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
    if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
        config._xla_cache = tempfile.mkdtemp(prefix="lsts-jax-xla-")
        os.environ["JAX_COMPILATION_CACHE_DIR"] = config._xla_cache


def pytest_unconfigure(config):
    if getattr(config, "_xla_cache", None):
        shutil.rmtree(config._xla_cache, ignore_errors=True)
