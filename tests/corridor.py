"""A tiny corridor domain for Student tests, independent of the gridworld engine.

Cells 0..L-1, the agent starts in the middle; actions left, right, stay. Predicates: `left`
(at cell 0), `right` (at cell L-1), `mid_right` (at cell L-2), `pit` (never true unless the map
puts one: cell `pit_cell`, terminal). Observation: one-hot position as a [1, L, 1] grid.
"""

import jax
import jax.numpy as jnp
from flax import struct

from lsts_jax.domain import Domain


@struct.dataclass
class CorridorState:
    pos: jax.Array
    t: jax.Array


@struct.dataclass
class CorridorParams:
    length: int = struct.field(pytree_node=False, default=7)
    pit_cell: int = struct.field(pytree_node=False, default=-1)


class Corridor:
    predicate_names = ("left", "right", "mid_right", "pit")

    def reset(self, key, params):
        s = CorridorState(jnp.int32(params.length // 2), jnp.int32(0))
        return self.get_obs(s, params), s

    def get_obs(self, state, params):
        return jax.nn.one_hot(state.pos, params.length, dtype=jnp.uint8)

    def step_env(self, key, state, action, params):
        pos = jnp.clip(state.pos + jnp.array([-1, 1, 0])[action], 0, params.length - 1)
        s = CorridorState(pos.astype(jnp.int32), state.t + 1)
        term = pos == params.pit_cell
        return self.get_obs(s, params), s, jnp.float32(0), term, {}

    def labels(self, state, params):
        n = params.length
        return jnp.array([state.pos == 0, state.pos == n - 1, state.pos == n - 2,
                          state.pos == params.pit_cell])


def corridor_domain(length=7, pit_cell=-1, spec="achieve right"):
    params = CorridorParams(length, pit_cell)

    def teleport(key, node):
        return CorridorState(jnp.where(node == 0, length // 2, length - 2).astype(jnp.int32),
                             jnp.int32(0))

    return Domain("corridor", Corridor(), params, Corridor.predicate_names, spec, 3,
                  lambda obs: (obs.reshape(1, length, 1), jnp.zeros((0,), jnp.float32)),
                  teleport=teleport)
