"""Search and rescue (`search_rescue`): the paper's deep-plan domain on the gridworld engine.

The 13x13 building of envs/gridworld/maps.py (SEARCH_RESCUE; docs/SEARCH_RESCUE.md has the
drawing): take the key and open the locked door, take the extinguisher, put out both fire cells,
save the survivor, then walk to the exit, never onto lava. The four goals may come in any order,
so the default spec's graph is the 16-node subset lattice (24 q0 -> F paths) followed by the exit
edge; the map itself allows only 4 of the 24 orders (tests/test_search_rescue.py proves which).
Each reset draws one of 16 layouts of the extinguisher and the survivor. Network input is the
gridworld's (`features_for`); there are no hand-placed starts.
"""

from __future__ import annotations

from ..domain import Domain, register
from ..envs.gridworld import make as make_grid
from .gridworld import features_for

# Steps per sub-task (the run's --allocated overrides): the authors' code's 500, not the paper's
# NineRooms 100. Under 100 an untrained policy never reached a first sub-goal (0 of 256 episodes
# per q0 out-edge), and LSTS saw no success in 6.8e5 interactions; under 500 it succeeds 1-4 %
# of the time, and LSTS converged its first edge within 1.1e6 (docs/SEARCH_RESCUE.md).
ALLOCATED = 500

SEARCH_RESCUE_SPEC = ("(any_order(achieve door_open, achieve has_extinguisher, achieve fire_out, "
                      "achieve survivor_saved) ; achieve at_exit) ensuring !lava")


# `key` option -> map: the key in the south-west room's corner (the default, every figure so far)
# or in the hallway beside the door (`--domain-options key=hall`), where the door edges after
# the extinguisher can be explored (docs/SEARCH_RESCUE.md, "The hall-key variant").
KEY_MAPS = {"corner": "search_rescue", "hall": "search_rescue_hall_key"}


@register("search_rescue")
def search_rescue(view_size: int = 0, key: str = "corner") -> Domain:
    """The search-and-rescue building with its default spec (view_size > 0: egocentric view;
    key: where the key lies, one of KEY_MAPS)."""
    if key not in KEY_MAPS:
        raise ValueError(f"search_rescue: key must be one of {', '.join(KEY_MAPS)}, got {key!r}")
    env, params = make_grid(KEY_MAPS[key], view_size=view_size)
    return Domain("search_rescue", env, params, tuple(env.predicate_names), SEARCH_RESCUE_SPEC,
                  env.num_actions, features_for(params, view_size),
                  notes={"map": KEY_MAPS[key], "view_size": view_size,
                         "allocated": ALLOCATED})
