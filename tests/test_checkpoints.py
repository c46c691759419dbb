"""Checkpoint files store a carry against the run's initial carry: exact, and small when most of
the carry is unchanged (lsts_jax.checkpoints)."""

import numpy as np
import pytest

from lsts_jax import checkpoints


def _carry(rng):
    return {"params": {"w": rng.normal(size=(3, 33, 40, 8)).astype(np.float32),
                       "b": np.zeros((3, 33, 8), np.float32)},
            "grid": rng.integers(0, 5, size=(3, 16, 7, 7), dtype=np.uint8),
            "done": np.zeros((3, 16), bool), "step": np.int32(0),
            "key": rng.integers(0, 2**32, size=(3, 2), dtype=np.uint32)}


def test_round_trip_is_bit_exact_and_small():
    rng = np.random.default_rng(0)
    initial = _carry(rng)
    carry = {k: v for k, v in initial.items()}
    w = initial["params"]["w"].copy()
    w[:, 2] += 1.0                                     # one edge of 33 trained
    b = initial["params"]["b"].copy()
    b[0, 0, :3] = [-0.0, np.nan, np.inf]               # bits a float compare would lose
    carry["params"] = {"w": w, "b": b}
    carry["done"] = initial["done"].copy()
    carry["done"][1, 4] = True
    carry["step"] = np.int32(7)
    state = {"step": 7, "carry": carry, "teachers": [{"q": [0.5]}]}
    data = checkpoints.encode(state, initial)
    back = checkpoints.decode(data, initial)
    assert back["step"] == 7 and back["teachers"] == [{"q": [0.5]}]
    for name in ("grid", "done", "step", "key"):
        assert back["carry"][name].dtype == carry[name].dtype
        np.testing.assert_array_equal(back["carry"][name], carry[name])
    for name in ("w", "b"):
        got, want = back["carry"]["params"][name], carry["params"][name]
        assert got.shape == want.shape
        assert np.array_equal(got.view(np.uint32), want.view(np.uint32))
    raw = sum(np.asarray(x).nbytes for x in (w, b, carry["grid"], carry["key"]))
    assert len(data) < raw / 10                        # 1 of 33 edges changed


def _ahead(initial, carry):
    """`initial` with "next" replaced by `carry`'s "obs" one row ahead, as HER's replay."""
    return dict(initial, next=np.roll(carry["obs"], -1, axis=1))


def test_a_leaf_stored_against_a_reference_from_other_leaves():
    """A next-observation leaf that is the next row's observation except at a few rows: exact
    (NaN and -0.0 included), a fraction of its size, and refused without its reference."""
    rng = np.random.default_rng(2)
    initial = {"obs": np.zeros((2, 300, 4, 6), np.float32),
               "next": np.zeros((2, 300, 4, 6), np.float32)}
    obs = rng.normal(size=initial["obs"].shape).astype(np.float32)
    obs[0, 50, 1, :2] = [np.nan, -0.0]
    nxt = np.roll(obs, -1, axis=1)
    nxt[:, ::25] = rng.normal(size=nxt[:, ::25].shape)   # segment ends: terminal observations
    carry = {"obs": obs, "next": nxt}
    data = checkpoints.encode({"carry": carry}, initial, _ahead)
    back = checkpoints.decode(data, initial, _ahead)["carry"]
    for name in carry:
        assert np.array_equal(back[name].view(np.uint32), carry[name].view(np.uint32))
    plain = checkpoints.encode({"carry": carry}, initial)
    assert len(data) < 0.6 * len(plain)
    with pytest.raises(ValueError, match="reference"):
        checkpoints.decode(data, initial)


def test_a_damaged_or_foreign_file_is_refused():
    initial = _carry(np.random.default_rng(1))
    data = checkpoints.encode({"carry": initial}, initial)
    with pytest.raises(ValueError, match="damaged"):
        checkpoints.decode(data[:-20], initial)
    with pytest.raises(ValueError, match="not a checkpoint"):
        checkpoints.decode(b"\x80\x05 a pickle", initial)
    other = dict(initial, grid=initial["grid"][:, :8])
    with pytest.raises(ValueError, match="initial"):
        checkpoints.encode({"carry": other}, initial)
