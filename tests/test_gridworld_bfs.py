"""Breadth-first search over the real, jitted ``step_env`` reproduces the paper's optimal
action counts for NineRooms (PAPER_NOTES: key 6-8, hard key -> door 2-4, easy key -> door
18-31, door -> goal 3-5, whole task 15-17).

How the ranges read. Each is the span, over the four start directions, of the BFS distance
from the start the authors' code gives that sub-task (``minigrid/envs/ninerooms2.py`` places
the agent per task, with the key of the edge already in hand) to the first state where the
sub-task's predicate holds:

* a key: from the map's start (1, 7), to carrying the hard key: 7 8 7 6 (right, down, left,
  up), and to carrying the easy key: 6 7 8 7. Each key spans 6-8 (the nearer one, 6-7).
* hard key -> door: from (1, 1) holding the hard key, to ``door_open``: 2 3 4 3.
* easy key -> door: from (7, 7) holding the easy key, the hard key still at (1, 1), to
  ``door_open``: 20 19 18 19. The authors also draw the hard key at (2, 1), in front of the
  door; the agent must then clear it and open the door holding the easy key (their success
  test): 26 25 24 25. Together 18-26: the lower end is the paper's 18; no reading we tried
  (any key cell, the authors' toggle-time success test, states reached from the start)
  reaches 31, whose source we could not find.
* door -> goal: from (4, 1), the door open, to ``goal``: 3 4 5 4.
* whole task: from (1, 7), to ``goal`` (door opened on the way): 16 17 16 15.
"""

import jax
import jax.numpy as jnp
import pytest
from grid_bfs import Expander, distance

from lsts_jax.envs.gridworld import make
from lsts_jax.envs.gridworld.maps import NINE_ROOMS


@pytest.fixture(scope="module")
def searcher():
    env, _ = make("nine_rooms")
    expand = Expander(env)  # one compile serves every start map below

    def distances(text, *goal):
        """Per start direction (right, down, left, up), the fewest actions from the start map
        ``text`` to a state where every predicate in ``goal`` holds."""
        params = env.make_params(text)
        _, s = env.reset(jax.random.key(0), params)
        goal = [env.predicate_names.index(n) for n in goal]
        return [distance(expand, params, s.replace(dir=jnp.int32(d)), goal) for d in range(4)]

    return distances


def variant(**cells):
    """NINE_ROOMS with cells replaced: ``x1y7=". "`` writes character and attributes at (1, 7);
    the map's statements about replaced cells are dropped (the authors' per-task starts)."""
    grid, statements = NINE_ROOMS.split("\n\n")
    rows = [list(r) for r in grid.splitlines()]
    lines = statements.splitlines()
    for xy, spec in cells.items():
        x, y = (int(v) for v in xy[1:].split("y"))
        ch, _, attrs = spec.partition(" ")
        rows[y][x] = ch
        lines = [ln for ln in lines if not ln.startswith(f"@{x},{y}", 1)]
        if attrs:
            lines.append(f"{ch}@{x},{y} {attrs}")
    return "\n".join("".join(r) for r in rows) + "\n\n" + "\n".join(lines)


HOLD_HARD = "A carry=key carry_name=hard_key"
HOLD_EASY = "A carry=key carry_name=easy_key"


def test_a_key_6_to_8(searcher):
    assert searcher(NINE_ROOMS, "hard_key") == [7, 8, 7, 6]
    assert searcher(NINE_ROOMS, "easy_key") == [6, 7, 8, 7]


def test_hard_key_to_door_2_to_4(searcher):
    assert searcher(variant(x1y7=".", x1y1=HOLD_HARD), "door_open") == [2, 3, 4, 3]


def test_easy_key_to_door_from_18(searcher):
    assert searcher(variant(x1y7=".", x7y7=HOLD_EASY), "door_open") == [20, 19, 18, 19]
    blocked = variant(x1y7=".", x7y7=HOLD_EASY, x1y1=".", x2y1="K name=hard_key")
    assert searcher(blocked, "door_open", "easy_key") == [26, 25, 24, 25]


def test_door_to_goal_3_to_5(searcher):
    door_open = variant(x1y7=".", x1y1=".", x4y1=HOLD_HARD, x3y1="D state=open name=door")
    assert searcher(door_open, "goal") == [3, 4, 5, 4]


def test_whole_task_15_to_17(searcher):
    assert searcher(NINE_ROOMS, "goal") == [16, 17, 16, 15]
