"""Frame stacking for partially observable domains: the network sees the last k observations.

A camera frame alone hides motion and whatever left the field of view a step ago (TurtleBot's
keys behind the robot). Stacking the last k frames is the cheapest memory a feed-forward policy
can have, and it keeps the Student's chunk interface: the stack lives in the env state, so
resets, the reached-state buffer and teleport starts carry it like any other state.

`stack_frames(domain, k)` wraps a Domain: its env state becomes `Stacked(inner, frames)`, with
`frames` the observation pytree with a leading axis of k (oldest first; after a reset, k copies
of the first observation). Labels, quantitative labels and termination are the inner env's. The
network input is the inner features of every frame joined on the channel axis
(grid [H, W, k * C]); the extra vector is the newest frame's (what the robot holds now).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from flax import struct

from ..domain import Domain


@struct.dataclass
class Stacked:
    inner: object      # the wrapped env's state
    frames: object     # its observation pytree, every leaf with a leading axis of k


class FrameStackEnv:
    """The inner env with stacked observations (module docstring); gymnax's reset/step_env
    signatures, so Domain uses it as it uses any env."""

    def __init__(self, env, k: int):
        self.env, self.k = env, k
        self.predicate_names = env.predicate_names
        self.num_actions = env.num_actions
        if hasattr(env, "label_values"):
            self.label_values = lambda state, params: env.label_values(state.inner, params)

    def start(self, obs, state) -> Stacked:
        """The stack of a fresh episode: k copies of its first observation."""
        return Stacked(state, jax.tree.map(lambda x: jnp.stack([x] * self.k), obs))

    def reset(self, key, params):
        obs, state = self.env.reset(key, params)
        stacked = self.start(obs, state)
        return stacked.frames, stacked

    def step_env(self, key, state: Stacked, action, params):
        obs, inner, reward, terminated, info = self.env.step_env(key, state.inner, action,
                                                                 params)
        frames = jax.tree.map(lambda f, x: jnp.concatenate([f[1:], x[None]]), state.frames, obs)
        return frames, Stacked(inner, frames), reward, terminated, info

    def get_obs(self, state: Stacked, params=None):
        return state.frames

    def labels(self, state: Stacked, params):
        return self.env.labels(state.inner, params)


def stack_frames(domain: Domain, k: int) -> Domain:
    """`domain` whose observations are its last `k` frames (k = 1: the domain itself)."""
    if k < 1:
        raise ValueError(f"frames must be a positive number of observations, got {k}")
    if k == 1:
        return domain
    env = FrameStackEnv(domain.env, k)

    def features(frames):
        grids, extras = jax.vmap(domain.features)(frames)        # [k, H, W, C], [k, D]
        grid = jnp.moveaxis(grids, 0, -2).reshape(grids.shape[1:-1] + (-1,))
        return grid, extras[-1]

    teleport = None
    if domain.teleport is not None:
        def teleport(key, node):
            inner = domain.teleport(key, node)
            return env.start(domain.env.get_obs(inner, domain.params), inner)

    return dataclasses.replace(domain, env=env, features=features, teleport=teleport,
                               notes={**domain.notes, "frames": k})
