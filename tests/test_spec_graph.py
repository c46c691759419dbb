"""Golden abstract graphs, graph utilities, the reward machine and the jitted sub-task table."""

import json

import jax
import jax.numpy as jnp
import pytest

from lsts_jax.spec import (achieve, any_order, compile_graph, compile_reward_machine,
                           compile_spec, either, ensuring, expand_any_order, parse, seq, spec_text,
                           to_json)
from lsts_jax.tasks import SubTaskTable, bool_values


def _pairs(g):
    return sorted((e.src, e.dst) for e in g.edges)


def test_gridworld_graph_is_the_authors_dag(grid_spec):
    g = compile_graph(parse(grid_spec))
    assert g.num_nodes == 5 and g.final == (4,)
    assert _pairs(g) == [(0, 1), (0, 2), (1, 3), (2, 3), (3, 4)]
    reach = {(e.src, e.dst): str(e.reach) for e in g.edges}
    assert reach == {(0, 1): "hard_key & !lava", (0, 2): "easy_key & !lava",
                     (1, 3): "door_open & !lava", (2, 3): "door_open & !lava",
                     (3, 4): "goal & !lava"}
    # the self-loop's !lava and the next edge's !lava meet at each seam and are kept once
    assert [[str(c) for c in e.constraints] for e in g.edges] == [["!lava"]] * 5
    assert g.num_paths == 2 and g.paths() == [[0, 2, 4], [1, 3, 4]]


def _rooms16_spec5():
    """DiRL's 16-rooms spec 5 (the paper's phi_5, `spec13` in keyshor/dirl), rooms as atoms."""
    r = lambda i, j: f"r{i}{j}"  # noqa: E731
    spec9 = either(ensuring(achieve(r(2, 0)), "avoid10"), achieve(r(0, 2)))
    spec10 = seq(spec9, achieve(r(2, 2)))
    part1 = seq(either(achieve(r(2, 1)), achieve(r(3, 2))), achieve(r(3, 1)))
    spec11 = seq(spec10, part1)
    part2 = seq(either(achieve(r(1, 1)), achieve(r(3, 3))), ensuring(achieve(r(1, 3)), "avoid23"))
    spec12 = seq(spec11, part2)
    part3 = seq(either(achieve(r(1, 1)), achieve(r(0, 3))), achieve(r(0, 1)))
    return seq(spec12, part3)


def test_dirl_16_rooms_spec5_golden():
    g = compile_graph(_rooms16_spec5())
    assert (g.num_nodes, len(g.edges)) == (13, 16)
    assert g.num_paths == 16 and len(g.paths()) == 16


def test_four_goal_any_order_is_the_subset_lattice():
    g = compile_graph(any_order(*(achieve(p) for p in "abcd")))
    assert (g.num_nodes, len(g.edges), g.num_paths) == (16, 32, 24)
    assert g.final == (15,)
    # every node but the last has one out-edge per unfinished goal
    outs = sorted(len(g.out_edges(q)) for q in range(16))
    assert outs == [0] + [1] * 4 + [2] * 6 + [3] * 4 + [4]


def test_any_order_then_exit_matches_search_and_rescue_shape():
    s = seq(any_order(*(achieve(p) for p in ["door_open", "has_ext", "fire_out", "saved"])),
            achieve("at_exit")).ensuring(~parse("achieve lava").pred)
    g = compile_graph(s)
    assert (g.num_nodes, len(g.edges), g.num_paths) == (17, 33, 24)


def test_utilities(grid_spec):
    g = compile_graph(parse(grid_spec))
    x = g.adjacency
    assert x.shape == (5, 5) and x[0, 1] == 0 and x[3, 4] == 4 and x[1, 2] == -1
    assert g.successors(0) == [1, 2] and g.predecessors(3) == [1, 2]
    assert g.in_edges(3) == [2, 3] and g.out_edges(3) == [4]
    dot = g.to_dot(highlight=[1, 3, 4])
    assert dot.startswith("digraph") and dot.count("->") == 5 and dot.count(", color=red") == 3
    assert 'q2 -> q3 [label="door_open & !lava", color=red' in dot


def test_png_drawing(tmp_path, grid_spec):
    out = tmp_path / "dag.png"
    compile_graph(parse(grid_spec)).draw_png(str(out), highlight=[1, 3, 4])
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["dag.png"]  # no temporary left behind


def test_json_schema(grid_spec, grid_predicates):
    d = to_json(grid_spec, grid_predicates)
    json.dumps(d)
    assert set(d) == {"graph", "reward_machine"}
    assert d["graph"]["initial"] == 0 and d["graph"]["final"] == [4] and d["graph"]["paths"] == 2
    assert d["graph"]["edges"][0] == {"src": 0, "dst": 1, "reach": "hard_key & !lava",
                                      "constraints": ["!lava"]}
    rm = d["reward_machine"]
    assert rm["props"] == list(grid_predicates)
    assert len(rm["delta"]) == 5 and all(len(row) == 32 for row in rm["delta"])


def test_gridworld_reward_machine(grid_spec, grid_predicates):
    rm = compile_spec(grid_spec, grid_predicates).reward_machine
    assert rm.num_states == 5 and len(rm.accepting) == 1 and rm.sink is not None
    v = lambda *true: sum(1 << grid_predicates.index(p) for p in true)  # noqa: E731
    u0 = rm.initial
    key = rm.delta[u0, v("hard_key")]
    assert rm.delta[u0, v("easy_key")] == key != u0
    door = rm.delta[key, v("easy_key", "door_open")]
    goal = rm.delta[door, v("goal")]
    assert goal in rm.accepting
    assert rm.delta[u0, v("lava")] == rm.sink == rm.delta[door, v("goal", "lava")]
    assert rm.delta[u0, v("door_open")] == u0  # the door before a key does not count
    assert list(rm.distance[[u0, key, door, goal]]) == [3, 2, 1, 0]
    assert rm.distance[rm.sink] == rm.num_states
    assert (rm.delta[list(rm.accepting)] == goal).all() and (rm.delta[rm.sink] == rm.sink).all()


def test_subtask_table_under_jit(grid_spec, grid_predicates):
    c = compile_spec(grid_spec, grid_predicates)
    t = SubTaskTable.build(c.graph, grid_predicates)
    assert t.num_edges == 5
    assert t.avoid[0].tolist() == [False, True, False, False, False]
    assert not t.avoid[4].any()

    @jax.jit
    def evaluate(labels):
        reach, cons = t.edge_values(bool_values(labels))
        return reach > 0, cons > 0, t.avoid_hit(reach > 0)

    labels = jnp.array([False, True, True, False, False])  # easy key held, door open
    reach, cons, hit = evaluate(labels)
    assert reach.tolist() == [False, True, True, True, False]
    assert hit.tolist() == [True, False, False, False, False]  # only siblings (same source)
    assert cons.all()
    _, cons, _ = evaluate(labels.at[4].set(True))  # on lava: every constraint fails
    assert not cons.any()
    batch = jax.vmap(evaluate)(jnp.stack([labels, ~labels]))
    assert batch[0].shape == (2, 5)


def _first_edges_that_succeed(spec: str, props: list[str], held: set[str]) -> list[str]:
    """Reach predicates of q0's out-edges that succeed in a state where `held` are true."""
    g = compile_graph(parse(spec))
    t = SubTaskTable.build(g, props)
    reach = t.edge_values(bool_values(jnp.array([p in held for p in props])))[0] > 0
    won = (reach & ~t.avoid_hit(reach)).tolist()
    return [str(e.reach) for e, w in zip(g.edges, won) if e.src == 0 and w]


def test_a_sibling_whose_predicate_follows_from_the_edge_does_not_fail_it():
    """Sequences that begin alike give out-edges of q0 with one predicate. The paper's reach-avoid
    rule, taken literally, fails each of them on the others whenever it succeeds, so none could
    be learned; the expanded any_order of search and rescue is that case (session 21: LSTS on it
    saw no success on any of q0's 24 edges in 3e6 interactions)."""
    props = ["a", "b", "c", "d"]
    spec = "(achieve a ; achieve b) or (achieve a ; achieve c) or (achieve a & d ; achieve c)"
    g = compile_graph(parse(spec))
    t = SubTaskTable.build(g, props)
    first = [i for i, e in enumerate(g.edges) if e.src == 0]
    assert [str(g.edges[i].reach) for i in first] == ["a", "a", "a & d"]
    # a does not imply a & d, so the third edge still fails the first two; a & d implies a
    assert t.avoid[first][:, first].tolist() == [[False, False, True], [False, False, True],
                                                 [False, False, False]]
    assert _first_edges_that_succeed(spec, props, {"a"}) == ["a", "a"]
    assert _first_edges_that_succeed(spec, props, {"a", "d"}) == ["a & d"]
    expanded = spec_text(expand_any_order(parse("any_order(achieve a, achieve b, achieve c)")))
    assert _first_edges_that_succeed(expanded, ["a", "b", "c"], {"a"}) == ["a", "a"]


def test_quantitative_values_min_max_neg():
    c = compile_spec("achieve (a & !b) | c", ["a", "b", "c"])
    t = SubTaskTable.build(c.graph, ["a", "b", "c"])
    reach, _ = jax.jit(t.edge_values)(jnp.array([0.5, -2.0, 0.1]))
    assert float(reach[0]) == pytest.approx(max(min(0.5, 2.0), 0.1))


def test_pointer_rule():
    c = compile_spec("(achieve a ensuring b) ; achieve c ensuring d", ["a", "b", "c", "d"])
    t = SubTaskTable.build(c.graph, ["a", "b", "c", "d"])
    e = 1  # the second edge: constraints [b, d]
    assert [str(x) for x in c.graph.edges[e].constraints] == ["b", "d"]
    ptr = jnp.zeros(t.num_edges, jnp.int32)
    step = jax.jit(lambda p, vals: t.advance(p, t.edge_values(vals)[1] > 0))
    vals = lambda a, b, c_, d: bool_values(jnp.array([a, b, c_, d]))  # noqa: E731
    ptr = step(ptr, vals(0, 1, 0, 0))
    assert int(ptr[e]) == 0          # b holds: stay
    ptr = step(ptr, vals(0, 0, 0, 1))
    assert int(ptr[e]) == 1          # b fails, d holds: advance
    ptr = step(ptr, vals(0, 1, 0, 1))
    assert int(ptr[e]) == 1          # never moves back
    ptr = step(ptr, vals(0, 1, 0, 0))
    assert int(ptr[e]) == 2          # d fails too: list ran out, the edge failed


def test_reward_machine_of_unsatisfiable_spec():
    rm = compile_reward_machine(parse("achieve a & !a"), ["a"])
    assert rm.accepting == () and rm.sink == 0 and rm.num_states == 1


def test_equal_constraints_at_a_seam_are_kept_once():
    """[b, b] accepts what [b] does; the compiled edge keeps one, different ones stay in order."""
    g = compile_graph(parse("(achieve a ensuring b) ; (achieve c ensuring b) ; achieve d"))
    assert [[str(x) for x in e.constraints] for e in g.edges] == [["b"], ["b"], ["b", "true"]]


def test_a_repeated_ensuring_is_kept_once():
    g = compile_graph(parse("((achieve a ensuring !lava) ; achieve b) ensuring !lava"))
    assert [(str(e.reach), [str(x) for x in e.constraints]) for e in g.edges] == [
        ("a & !lava", ["!lava"]), ("b & !lava", ["!lava"])]
