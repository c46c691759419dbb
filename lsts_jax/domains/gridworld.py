"""Built-in domains: how each environment meets the task layer (lsts_jax.domain.Domain).

NineRooms (`gridworld`, map `nine_rooms`): the paper's released 10x10 map; `key_corridor` is a
one-row key -> door -> goal map for quick CPU checks of whole runs. Network input: the (object,
colour, state) image scaled by 1/10 (less the outer wall ring, which never changes), plus one-hot
direction and the carried item (object, colour, name id) scaled by 1/10 (the original omitted the
carried item). Hand-placed starts per node of the default
spec's graph reproduce the authors' `ninerooms2.py`: q1 at (1,1) holding the hard key;
q2 at (7,7) holding the easy key with the hard key at (1,1) or (2,1); q3 at (4,1) with the door
open (holding the easy key); q0 and q4 the ordinary start.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ..domain import Domain, register
from ..envs.gridworld import make as make_grid
from ..envs.gridworld import objects as O

NINE_ROOMS_SPEC = ("((achieve hard_key or achieve easy_key) ; achieve door_open ; "
                   "achieve goal) ensuring !lava")


def grid_features(obs, crop: int = 0):
    """Grid observation -> (image / 10, [one-hot direction, carried item / 10]); `crop` cells
    are cut from every side of the image (see `features_for`)."""
    image = obs["image"]
    if crop:
        image = image[crop:-crop, crop:-crop]
    grid = image.astype(jnp.float32) / 10.0
    extra = jnp.concatenate([jax.nn.one_hot(obs["direction"], 4),
                             obs["carrying"].astype(jnp.float32) / 10.0])
    return grid, extra


def features_for(params, view_size: int):
    """The map's network input: a full-grid image loses its outer ring when that ring is wall
    in every cell. Those cells never change, so they carry no information, yet on NineRooms
    they are 36 of the 100 cells that the first dense layer (most of the network's compute)
    would read."""
    obj = np.asarray(params.grid)[..., O.OBJ]
    ring = np.concatenate([obj[0], obj[-1], obj[:, 0], obj[:, -1]])
    closed = not view_size and min(obj.shape) > 2 and bool((ring == O.WALL).all())
    return functools.partial(grid_features, crop=1) if closed else grid_features


def _nine_rooms_teleport(env, params):
    def cell(state, x, y):
        return state.grid[y, x]

    def take(state, x, y):
        """Hold the key lying at (x, y): the cell empties, the item goes to the hands."""
        c = cell(state, x, y)
        grid = state.grid.at[y, x].set(jnp.array([O.EMPTY, 0, 0, 0], jnp.uint8))
        return state.replace(grid=grid, carry=jnp.stack([c[O.OBJ], c[O.COLOUR], c[O.NAME]]))

    def teleport(key, node):
        k_reset, k_spot = jax.random.split(key)
        _, s0 = env.reset_env(k_reset, params)
        hard = take(s0, 1, 1).replace(pos=jnp.array([1, 1], jnp.int32))
        easy = take(s0, 7, 7).replace(pos=jnp.array([7, 7], jnp.int32))
        moved = easy.grid.at[1, 2].set(easy.grid[1, 1]).at[1, 1].set(easy.grid[1, 2])
        easy = easy.replace(grid=jnp.where(jax.random.bernoulli(k_spot), moved, easy.grid))
        door = take(s0, 7, 7)
        door = door.replace(grid=door.grid.at[1, 3, O.STATE].set(O.OPEN),
                            pos=jnp.array([4, 1], jnp.int32))
        states = [s0, hard, easy, door, door]
        index = jnp.clip(node, 0, len(states) - 1)
        return jax.tree.map(lambda *xs: jnp.stack(xs)[index], *states)

    return teleport


GRID_SPECS = {"nine_rooms": NINE_ROOMS_SPEC,
              "key_corridor": "achieve key ; achieve door_open ; achieve goal"}


@register("gridworld")
def gridworld(map: str = "nine_rooms", view_size: int = 0) -> Domain:
    """A gridworld map (`nine_rooms`, the paper's, by default) with its default spec."""
    if map not in GRID_SPECS:
        raise ValueError(f"unknown gridworld map {map!r}; known maps: {', '.join(GRID_SPECS)}")
    env, params = make_grid(map, view_size=view_size)
    teleport = _nine_rooms_teleport(env, params) if map == "nine_rooms" and not view_size else None
    return Domain("gridworld", env, params, tuple(env.predicate_names), GRID_SPECS[map],
                  env.num_actions, features_for(params, view_size), teleport=teleport,
                  notes={"map": map, "view_size": view_size})
