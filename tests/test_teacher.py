"""The LSTS Teacher's mechanics on the gridworld graph (host-side numpy: no training)."""

import numpy as np
import pytest

from lsts_jax.spec import any_order, achieve, compile_spec, seq
from lsts_jax.teacher.base import ChunkResult
from lsts_jax.teacher.lsts import LSTSTeacher


@pytest.fixture
def graph(grid_spec, grid_predicates):
    return compile_spec(grid_spec, grid_predicates).graph


def edge_id(graph, src, dst):
    return [i for i, e in enumerate(graph.edges) if (e.src, e.dst) == (src, dst)][0]


def result(k, edge, rate=0.0, ret=0.5, n=100, width=100, steps=1000):
    """A chunk in which `edge` finished n segments at success `rate`, returns `ret` each."""
    seg, succ, rs = np.zeros(k), np.zeros(k), np.zeros(k)
    seg[edge], succ[edge], rs[edge] = n, rate * n, ret * n
    window = np.zeros((k, width), bool)
    window[edge, :int(round(rate * width))] = True
    count = np.zeros(k, int)
    count[edge] = n
    return ChunkResult(seg, succ, rs, window, count, n, 0, steps)


def converge(t, edge, steps=1000):
    t.edge = edge
    t.observe(result(t.e_count, edge, rate=1.0, steps=steps))


def test_starts_with_the_initial_out_edges(graph):
    t = LSTSTeacher(graph, 0)
    assert sorted(t.active) == [edge_id(graph, 0, 1), edge_id(graph, 0, 2)]
    assert t.edge in t.active and (t.q == 0).all()


def test_q_update_is_the_papers_ema(graph):
    t = LSTSTeacher(graph, 0, alpha=0.1)
    e = t.edge
    t.observe(result(5, e, rate=0.5, ret=0.4))
    assert t.q[e] == pytest.approx(0.1 * 0.4)
    t.edge = e
    t.observe(result(5, e, rate=0.5, ret=0.8))
    assert t.q[e] == pytest.approx(0.1 * 0.8 + 0.9 * 0.04)


def test_progress_signal_is_the_change_of_success_rate(graph):
    t = LSTSTeacher(graph, 0, alpha=1.0, signal="progress")
    e = t.edge
    t.observe(result(5, e, rate=0.3))
    t.edge = e
    t.observe(result(5, e, rate=0.5))
    assert t.q[e] == pytest.approx(0.2)


def test_greedy_choice_with_random_tie_break(graph):
    t = LSTSTeacher(graph, 0, epsilon=0.0)
    a, b = t.active
    t.q[a] = 0.5
    assert all(t._choose() == a for _ in range(20))
    t.q[b] = 0.5
    assert {t._choose() for _ in range(50)} == {a, b}


def test_discard_next_and_stop_on_the_gridworld(graph):
    """Easy key converges, then its door edge: the hard-key branch is discarded (PAPER_NOTES)."""
    t = LSTSTeacher(graph, 0)
    easy, hard = edge_id(graph, 0, 2), edge_id(graph, 0, 1)
    easy_door, hard_door, goal = (edge_id(graph, 2, 3), edge_id(graph, 1, 3),
                                  edge_id(graph, 3, 4))
    converge(t, easy)
    assert easy in t.learned and easy_door in t.active and hard in t.active
    assert t.plan().edge_probs[0, easy] == 1.0 or t.edge != easy_door
    converge(t, easy_door)
    assert t.discarded == {hard_door, hard}
    assert t.active == [goal]
    t.edge = goal
    plan = t.plan()                     # chain mode walks the learned prefix to q3
    assert plan.edge_probs[0, easy] == plan.edge_probs[2, easy_door] == 1.0
    assert plan.edge_probs[3, goal] == 1.0 and plan.trainable.tolist() == [
        i == goal for i in range(5)]
    converge(t, goal)
    assert t.done and t.converged and t.path == [easy, easy_door, goal]
    s = t.summary()
    assert s["path"] == [[0, 2], [2, 3], [3, 4]] and s["discarded"] == [[0, 1], [1, 3]]
    ev = t.eval_plan()
    assert not ev.trainable.any() and ev.edge_probs[3, goal] == 1.0


def test_not_converged_below_eta_or_short_window(graph):
    t = LSTSTeacher(graph, 0, eta=0.93, window=100)
    e = t.edge
    t.observe(result(5, e, rate=0.9))
    assert e not in t.learned
    t.edge = e
    t.observe(result(5, e, rate=1.0, n=50))     # fewer than W episodes so far
    assert e not in t.learned


def test_tau_requires_a_plateau(graph):
    t = LSTSTeacher(graph, 0, tau=0.01)
    e = t.edge
    t.observe(result(5, e, rate=1.0, ret=0.5))  # first round: no previous g
    assert e not in t.learned
    t.edge = e
    t.observe(result(5, e, rate=1.0, ret=0.505))
    assert e in t.learned


def test_budget_stops_the_trial(graph):
    t = LSTSTeacher(graph, 0, budget=2500)
    for _ in range(3):
        t.observe(result(5, t.edge, rate=0.1, steps=1000))
    assert t.done and not t.converged


def test_teleport_plans_start_at_the_source_node(graph):
    t = LSTSTeacher(graph, 0, reset_mode="teleport")
    converge(t, edge_id(graph, 0, 2))
    t.edge = edge_id(graph, 2, 3)
    plan = t.plan()
    assert plan.start_node == 2 and plan.edge_probs[0].sum() == 0


def test_continuing_plans_train_the_next_edges(graph):
    t = LSTSTeacher(graph, 0, continuing=True, epsilon=0.5)
    e = edge_id(graph, 0, 2)
    t.edge = e
    plan = t.plan()
    assert plan.edge_probs[2, edge_id(graph, 2, 3)] == 1.0
    assert plan.edge_probs[3, edge_id(graph, 3, 4)] == 1.0
    assert plan.trainable[[e, edge_id(graph, 2, 3), edge_id(graph, 3, 4)]].all()
    assert not plan.trainable[edge_id(graph, 0, 1)]


def test_state_round_trip(graph):
    t = LSTSTeacher(graph, 3)
    converge(t, edge_id(graph, 0, 2))
    u = LSTSTeacher(graph, 99)
    u.load_state_dict(t.state_dict())
    assert [t._choose() for _ in range(10)] == [u._choose() for _ in range(10)]
    assert u.learned == t.learned and (u.q == t.q).all()


def test_lattice_spec_discards_other_orders():
    g = compile_spec(seq(any_order(achieve("a"), achieve("b")), achieve("c"))).graph
    t = LSTSTeacher(g, 0)
    ab = [i for i, e in enumerate(g.edges) if e.src == 0 and str(e.reach) == "a"][0]
    converge(t, ab)
    a_then_b = g.out_edges(g.edges[ab].dst)[0]
    converge(t, a_then_b)
    ba = [i for i, e in enumerate(g.edges) if e.src == 0 and i != ab][0]
    assert ba in t.discarded          # the b-first branch can only lead to the reached node


def test_chunk_result_window_rates():
    """Each task's rate is the mean of its first min(count, W) ring slots (all W once the ring
    has wrapped), 0 before any outcome; the count is that number of slots."""
    rng = np.random.default_rng(3)
    k, width = 7, 20
    window = rng.random((k, width)) < 0.6
    count = np.array([0, 1, 5, 19, 20, 21, 400])
    r = ChunkResult(np.zeros(k), np.zeros(k), np.zeros(k), window, count, 0, 0, 0)
    for task in range(k):
        n = min(count[task], width)
        assert r.rate_counts[task] == n
        assert r.rates[task] == (window[task, :n].mean() if n else 0.0)
