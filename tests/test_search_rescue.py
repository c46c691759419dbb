"""Search and rescue: the map's mechanics, its random layouts, the domain's spec, and a
breadth-first proof over the real ``step_env`` of which of the spec's 24 sub-goal orders the
building allows and what each costs (docs/SEARCH_RESCUE.md reports these numbers).

An order is feasible when some action sequence makes the four goals hold for the first time in
that order, one step at a time, and then reaches the exit without touching lava. That is exactly
what a q0 -> F path of the spec's graph accepts in the task layer, whose edges are reach-avoid:
an edge fails as soon as a sibling's goal holds, so no goal may come true before its turn.
"""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from grid_bfs import Expander, layers, stack
from xla import optimised

from lsts_jax.domain import make_domain
from lsts_jax.envs.gridworld import GridWorld, MapError, make, parse_map
from lsts_jax.envs.gridworld import objects as O
from lsts_jax.envs.gridworld.maps import SEARCH_RESCUE
from lsts_jax.spec import compile_spec, pred_text

GOALS = ("door_open", "has_extinguisher", "fire_out", "survivor_saved")
LETTERS = "DEFS"  # an order is written as a string: "DEFS" = the goals in GOALS order
LETTER = dict(zip(GOALS, LETTERS))
ACT = {k: parse_map(SEARCH_RESCUE).actions.index(a) for k, a in zip(
    "LRFPTXV", ("left", "right", "forward", "pickup", "toggle", "spray", "save"))}
# The 72-step optimum of the map as drawn (extinguisher at (2, 2), survivor at (8, 2)): key,
# door, extinguisher (the key swapped onto its cell), both fires, survivor, exit.
PLAN = ("LFFLFP" "LFFFFLFFFFRFFFFRT" "RFFFFFFRFFFFLP" "LFFFFLFFFFFFLXFX" "FFFLV"
        "LFFFFFFLFFRFFF")


@pytest.fixture(scope="module")
def world():
    return make("search_rescue")


@pytest.fixture(scope="module")
def step(world):
    return jax.jit(world[0].step_env)


def first_true(world, step, state, actions):
    """The step (1-based) at which each label first holds along ``actions``."""
    env, params = world
    first = {}
    for t, a in enumerate(actions, 1):
        _, state, _, _, info = step(jax.random.key(0), state, ACT[a], params)
        for name, v in zip(env.predicate_names, np.asarray(info["labels"])):
            if v:
                first.setdefault(name, t)
    return first, state


def start(world, layout=(0, 0)):
    """The reset state with the extinguisher and survivor on cells ``layout`` (0: as drawn)."""
    env, params = world
    _, s = env.reset(jax.random.key(0), params)
    return s.replace(grid=place(env, params.grid, jnp.array(layout)))


place = jax.jit(GridWorld.place, static_argnums=0)  # envs compare by value: one compile


def test_the_drawn_optimum_reaches_every_goal_in_order(world, step):
    first, s = first_true(world, step, start(world), PLAN)
    assert len(PLAN) == 72 and "lava" not in first
    assert [first[g] for g in (*GOALS, "at_exit")] == [23, 37, 53, 58, 72]
    env = world[0]
    key = env.names.index("key") + 1
    assert s.grid[2, 2, O.NAME] == key and s.carry[0] == O.EXTINGUISHER  # swapped, kept


def test_save_waits_until_no_fire_is_left(world, step):
    env, params = world
    s = start(world).replace(pos=jnp.array([9, 2], jnp.int32), dir=jnp.int32(2))  # faces (8, 2)
    _, burning, _, _, _ = step(jax.random.key(0), s, ACT["V"], params)
    assert burning.grid[2, 8, O.OBJ] == O.SURVIVOR  # the fires at (9, 4) and (9, 5) still burn
    empty = s.grid[1, 1]
    s = s.replace(grid=s.grid.at[4, 9].set(empty).at[5, 9].set(empty))
    _, saved, _, _, info = step(jax.random.key(0), s, ACT["V"], params)
    assert saved.grid[2, 8, O.OBJ] == O.EMPTY
    assert info["labels"][env.predicate_names.index("survivor_saved")]


def test_pickup_swaps_the_held_item(world, step):
    """(On maps without ``pickup swap``, full hands take nothing: tests/test_gridworld.py.)"""
    env, params = world
    s = start(world).replace(pos=jnp.array([1, 10], jnp.int32), dir=jnp.int32(1))
    _, s, _, _, _ = step(jax.random.key(0), s, ACT["P"], params)  # the key below
    assert s.carry[0] == O.KEY and s.grid[11, 1, O.OBJ] == O.EMPTY
    s = s.replace(pos=jnp.array([2, 3], jnp.int32), dir=jnp.int32(3))  # under the extinguisher
    _, s, _, _, _ = step(jax.random.key(0), s, ACT["P"], params)
    assert s.carry[0] == O.EXTINGUISHER and s.grid[2, 2, O.OBJ] == O.KEY


def test_reset_draws_all_16_layouts_on_the_marked_cells(world):
    env, params = world
    _, states = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(jax.random.key(0), 800),
                                                       params)
    grid = np.asarray(states.grid[..., O.OBJ])
    seen = []
    for obj, cells in zip((O.EXTINGUISHER, O.SURVIVOR), env.spec.placements):
        ys, xs = np.nonzero(grid == obj)[1:]
        assert len(xs) == len(grid)  # exactly one of each per reset
        where = [cells.index((x, y)) for x, y in zip(xs, ys)]  # raises off the marked cells
        seen.append(where)
    counts = np.bincount(np.array(seen[0]) * len(env.spec.placements[1]) + np.array(seen[1]),
                         minlength=16)
    assert counts.min() >= 30 and counts.max() <= 70  # about 50 each
    # The rest of the map never moves, and every reset faces up from (3, 9).
    rest = np.where(np.isin(grid, [O.EXTINGUISHER, O.SURVIVOR]), O.EMPTY, grid)
    assert (rest == rest[0]).all()
    assert (np.asarray(states.dir) == 3).all() and (np.asarray(states.pos) == [3, 9]).all()


@pytest.mark.parametrize("text, message", [
    ("#####\n#Ae.#\n#####\n", "the mark 'e' at row 1, column 2 needs exactly one 'E' on the map, "
                              "found 0"),
    ("#####\n#AsS#\n#.S.#\n#####\n", "found 2"),
    ("#####\n#A..#\n#####\n\npickup twice\n", "line 5: expected 'pickup swap'"),
])
def test_bad_marks_and_pickup_rule(text, message):
    with pytest.raises(MapError, match=message):
        parse_map(text)


def test_start_maps_must_mark_the_same_cells(world):
    grid, statements = SEARCH_RESCUE.split("\n\n")
    with pytest.raises(MapError, match="random start cells"):
        world[0].make_params(grid.replace("e", ".") + "\n\n" + statements)


def test_domain_spec_is_the_24_path_lattice_then_the_exit():
    d = make_domain("search_rescue")
    assert d.predicates == (*GOALS, "at_exit", "lava") and d.num_actions == 7
    compiled = compile_spec(d.spec, d.predicates)
    g = compiled.graph
    assert compiled.reward_machine.num_states == 70
    assert (g.num_nodes, len(g.edges), g.num_paths) == (17, 33, 24)  # 16-node lattice + exit
    reach = lambda e: pred_text(g.edges[e].reach).removesuffix(" & !lava")  # noqa: E731
    orders = {"".join(LETTER[reach(e)] for e in path[:4]) for path in g.paths()}
    assert orders == {"".join(p) for p in itertools.permutations(LETTERS)}
    assert {reach(path[4]) for path in g.paths()} == {"at_exit"}


def order_costs(world):
    """{layout: {order: fewest actions}} over every layout; an order missing is infeasible.

    One search covers all 16 layouts: a node is (state, tag) with tag = (layout id, the goals
    in the order they first held, as 1-based indices, then 1 once the exit is reached)."""
    env, params = world
    goal = [env.predicate_names.index(g) for g in GOALS]
    exit_ = env.predicate_names.index("at_exit")
    layouts = list(itertools.product(*(range(len(c)) for c in env.spec.placements)))
    starts = stack([start(world, layout) for layout in layouts])
    tags = np.zeros((len(layouts), 6), np.uint8)
    tags[:, 0] = np.arange(len(layouts))

    def advance(tags, labels, terminated):
        order = tags[:, 1:5]
        done = (order > 0).sum(1)
        held = (order[:, :, None] == np.arange(1, 5)).any(1)
        newly = labels[:, goal] & ~held
        count = newly.sum(1)  # two at once: the sibling's goal fails the edge
        tags = tags.copy()
        rows = np.nonzero(count == 1)[0]
        tags[rows, 1 + done[rows]] = newly[rows].argmax(1) + 1
        exited = (done == 4) & labels[:, exit_]
        tags[:, 5] = exited
        return tags, ~terminated & (count <= 1) & ~exited

    costs = {layout: {} for layout in layouts}
    for depth, tags, _, _ in layers(Expander(env, chunk=1024), params, starts, tags, advance):
        for t in tags[tags[:, 5] == 1]:
            order = "".join(LETTERS[i - 1] for i in t[1:5])
            costs[layouts[t[0]]].setdefault(order, depth)
    return costs


@pytest.fixture(scope="module")
def costs(world):
    with optimised():  # a search over 16 layouts: it runs the step for longer than it compiles
        return order_costs(world)


def test_four_of_the_24_orders_are_feasible(costs):
    # The extinguisher before the fire, the fire before the survivor; the door anywhere.
    assert len(costs) == 16
    for by_order in costs.values():
        assert set(by_order) == {"DEFS", "EDFS", "EFDS", "EFSD"}


def test_optimal_steps_per_order(costs):
    assert costs[0, 0] == {"DEFS": 72, "EFSD": 86, "EDFS": 90, "EFDS": 92}
    span = {o: (min(c[o] for c in costs.values()), max(c[o] for c in costs.values()))
            for o in costs[0, 0]}
    assert span == {"DEFS": (70, 80), "EFSD": (84, 94), "EDFS": (86, 104), "EFDS": (90, 100)}
    mean = {o: np.mean([c[o] for c in costs.values()]) for o in costs[0, 0]}
    assert mean == {"DEFS": 73.5, "EFSD": 87.5, "EDFS": 92.5, "EFDS": 93.5}


def test_key_and_door_first_is_best_by_14_steps_in_every_layout(costs):
    for by_order in costs.values():
        ranked = sorted(by_order, key=by_order.get)
        assert ranked[0] == "DEFS" and by_order[ranked[1]] - by_order["DEFS"] == 14


@pytest.mark.parametrize("key", ["corner", "hall"])
def test_the_edge_probe_routes_meet_their_goals_in_order(key):
    """benchmarks/search_rescue_edges.py starts each edge where its route ends; a route that met
    its goals in another order would measure another edge."""
    from benchmarks.search_rescue_edges import KEY_MAPS, replay, routes

    env, params = make(KEY_MAPS[key])
    for node, route in routes(key).items():
        assert replay(env, params, route)[1] == node


def test_the_hall_key_variant_allows_the_same_orders_at_other_costs():
    """`--domain-options key=hall`: the key beside the door. The building still imposes E before
    F before S, and the door may come anywhere; the key no longer sends the agent to the far
    corner, so every order is shorter and the best one now takes the extinguisher first."""
    world = make("search_rescue_hall_key")
    with optimised():
        costs = order_costs(world)
    assert len(costs) == 16
    for by_order in costs.values():
        assert set(by_order) == {"DEFS", "EDFS", "EFDS", "EFSD"}
        ranked = sorted(by_order, key=by_order.get)
        assert ranked[:2] == ["EFSD", "EDFS"] and by_order["EDFS"] - by_order["EFSD"] == 1
    assert costs[0, 0] == {"EFSD": 56, "EDFS": 57, "EFDS": 62, "DEFS": 64}


def test_the_key_option_picks_the_map_and_refuses_others():
    assert make_domain("search_rescue", key="hall").notes["map"] == "search_rescue_hall_key"
    assert make_domain("search_rescue").notes["map"] == "search_rescue"
    with pytest.raises(ValueError, match="key must be one of corner, hall"):
        make_domain("search_rescue", key="door")
