"""Pure-JAX gridworld: the paper's NineRooms domain and maps written as text.

``make("nine_rooms") -> (env, params)`` gives the authors' released 10x10 map; ``from_map(text)``
builds any map in the text format of :mod:`.maps`. The engine (:mod:`.core`) follows gymnax's
``Environment`` API; :mod:`.render` draws states as text, RGB arrays, PNG and GIF; ``python -m
lsts_jax.envs.gridworld`` draws or plays a map. docs/GRIDWORLD.md has the whole picture.
"""

from .core import GridParams, GridState, GridWorld, from_map, make
from .maps import MAPS, MapError, MapSpec, parse_map

__all__ = ["GridParams", "GridState", "GridWorld", "MAPS", "MapError", "MapSpec", "from_map",
           "make", "parse_map"]
