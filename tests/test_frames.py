"""domains/frames.py: stacked observations over TurtleBot (and a teleporting gridworld)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lsts_jax.config import parse_config
from lsts_jax.domain import make_domain
from lsts_jax.domains.frames import Stacked, stack_frames
from lsts_jax.trainer import Run

K = 3


def _same(a, b):
    return all(np.array_equal(x, y) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))


def test_frames_follow_the_inner_env_step_by_step():
    inner = make_domain("turtlebot")
    stacked = make_domain("turtlebot", frames=K)
    key = jax.random.key(0)
    obs, state = inner.reset(key)
    frames, wrapped = stacked.reset(key)
    assert isinstance(wrapped, Stacked) and _same(wrapped.inner, state)
    assert all(_same(jax.tree.map(lambda f: f[i], frames), obs) for i in range(K))
    history = [obs]
    step_inner, step_stacked = jax.jit(inner.step), jax.jit(stacked.step)
    for t, action in enumerate([2, 0, 2, 1, 2]):          # forward, left, forward, right, ...
        k = jax.random.fold_in(key, t)
        obs, state, term = step_inner(k, state, action)
        frames, wrapped, term_s = step_stacked(k, wrapped, action)
        history.append(obs)
        assert bool(term) == bool(term_s) and _same(wrapped.inner, state)
        for i in range(K):                                # oldest first, newest last
            want = history[max(len(history) - K + i, 0)]
            assert _same(jax.tree.map(lambda f: f[i], frames), want), (t, i)
        np.testing.assert_array_equal(stacked.labels(wrapped), inner.labels(state))


def test_features_join_frames_on_channels_and_keep_the_newest_extra():
    inner = make_domain("turtlebot")
    stacked = make_domain("turtlebot", frames=K)
    frames, _ = stacked.reset(jax.random.key(1))
    frames = jax.tree.map(lambda f: f.at[-1].set(jnp.zeros_like(f[-1])), frames)  # distinct
    grid, extra = stacked.features(frames)
    assert grid.shape == (16, 32, 3 * K)
    for i in range(K):
        g, e = inner.features(jax.tree.map(lambda f: f[i], frames))
        np.testing.assert_array_equal(grid[..., 3 * i:3 * i + 3], g)
    np.testing.assert_array_equal(extra, e)               # the last frame's
    assert stacked.notes["frames"] == K and not stacked.quantitative


def test_teleport_starts_a_full_stack_and_k1_is_the_domain():
    grid = make_domain("gridworld")
    assert stack_frames(grid, 1) is grid
    with pytest.raises(ValueError, match="positive number"):
        stack_frames(grid, 0)
    stacked = stack_frames(grid, 2)
    placed = stacked.teleport(jax.random.key(0), jnp.int32(1))
    inner = grid.teleport(jax.random.key(0), jnp.int32(1))
    assert _same(placed.inner, inner) and stacked.quantitative
    obs = grid.observe(inner)
    assert _same(jax.tree.map(lambda f: f[0], stacked.observe(placed)), obs)
    assert _same(jax.tree.map(lambda f: f[1], stacked.observe(placed)), obs)


def test_run_option_reaches_the_student():
    cfg, _ = parse_config(["--domain", "turtlebot", "--domain-options", "frames=2",
                           "--method", "lfs", "--trials", "1"])
    assert Run(cfg).student.grid_shape == (16, 32, 6)
