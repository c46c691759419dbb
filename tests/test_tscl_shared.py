"""TSCL's shared task-conditioned Student (GraphView edge_policies="shared") against one policy per
edge, on the tiny corridor (tests/corridor.py): three edges, mid_right -> right or left."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from corridor import corridor_domain
from lsts_jax.episodes import GraphView, Plan
from lsts_jax.spec import compile_spec
from lsts_jax.student.ppo import PPOConfig, Student

SPEC = "(achieve mid_right ; achieve right) or achieve left"
CFG = PPOConfig(num_envs=4, rollout_len=16, updates_per_chunk=2, minibatches=2, lr=1e-3)


def make(edge_policies, cfg=CFG):
    d = corridor_domain(length=9)
    view = GraphView(d, compile_spec(SPEC, d.predicates), allocated=30,
                     edge_policies=edge_policies)
    edges = [str(e.reach) for e in view.graph.edges]
    return view, Student(d, view, cfg), edges.index("mid_right"), edges.index("right")


def chain_plan(view, mid, right, trainable):
    """Walk mid_right then right from S0, training the edges in `trainable`; a trial axis of 1."""
    probs = np.zeros((view.num_nodes, view.num_tasks), np.float32)
    probs[0, mid] = probs[view.graph.edges[mid].dst, right] = 1.0
    plan = Plan(jnp.asarray(probs), jnp.asarray(np.isin(np.arange(view.num_tasks), trainable)),
                jnp.int32(0))
    return jax.tree.map(lambda x: x[None], plan)


def chunks(st, plans, n=1, seed=11):
    """(parameters before, the carry after, Stats of each of `n` chunks) of a fresh trial."""
    if not hasattr(st, "_test_chunk"):
        st._test_chunk = st.compiled_chunk()    # one compile per Student
    carry = st.init_trials(jax.random.split(jax.random.PRNGKey(seed), 1), plans)
    before = jax.device_get(carry.params)
    out = []
    for _ in range(n):
        carry, stats = st._test_chunk(carry, plans)
        out.append(jax.device_get(stats))
    return before, carry, out


def moved(before, after):
    return [not np.array_equal(a, b) for a, b in zip(jax.tree.leaves(before),
                                                     jax.tree.leaves(jax.device_get(after)))]


def test_shared_view_has_one_policy_and_a_task_per_edge():
    view, st, mid, right = make("shared")
    assert (view.num_policies, view.num_tasks, view.extra_dim) == (1, 3, 3)
    assert jax.tree.leaves(st.init_params(jax.random.split(jax.random.PRNGKey(0), 1)))[0] \
        .shape[:2] == (1, 1)                                   # one network for the trial
    plans = chain_plan(view, mid, right, [right])
    plan = jax.tree.map(lambda x: x[0], plans)
    assert np.asarray(view.acting(plan)).tolist() == [True]
    assert np.asarray(view.trainable(plan)).tolist() == [True]
    frozen = chain_plan(view, mid, right, [])
    assert np.asarray(view.trainable(jax.tree.map(lambda x: x[0], frozen))).tolist() == [False]
    per_edge = make("per_edge")[0]
    assert (per_edge.num_policies, per_edge.num_tasks, per_edge.extra_dim) == (3, 3, 0)


def test_the_edge_one_hot_reaches_the_network_input():
    """Walking the route (as the final evaluation does: nothing trains) runs the one network
    on the acting edge's one-hot, and that input changes the network's output."""
    view, st, mid, right = make("shared")
    plans = chain_plan(view, mid, right, [])
    carry = st.init_trials(jax.random.split(jax.random.PRNGKey(3), 1), plans)
    one = jax.tree.map(lambda x: x[0], (carry, plans))
    c, plan = one
    traj = st.rollout(c.params, plan, c.memory, c.slots, c.rnn_state, jax.random.PRNGKey(4))[-1]
    hot = np.asarray(traj["extra"])[..., -view.num_tasks:]
    np.testing.assert_array_equal(hot, np.eye(view.num_tasks)[np.asarray(traj["task"])])
    assert set(np.unique(traj["task"])) == {mid, right} and (np.asarray(traj["policy"]) == 0).all()
    grid, extra = (np.asarray(traj[k])[0, 0] for k in ("grid", "extra"))
    params = jax.tree.map(lambda p: p[0], c.params)
    swapped = extra.copy()
    swapped[-view.num_tasks:] = np.eye(view.num_tasks)[3 - mid - right]
    logits = [st.net.apply(params, grid, x)[0] for x in (extra, swapped)]
    assert not np.allclose(*logits)


@pytest.mark.parametrize("advantage", ["gae", "mc"])
def test_shared_statistics_stay_per_edge_and_only_learning_edges_train(advantage):
    """The Teacher's numbers stay per edge through the one network, and steps of frozen edges
    (the walk to the learner's source) never train it: with only the walk acting, the network
    stays bit-identical although the plan trains an edge."""
    view, st, mid, right = make("shared", dataclasses.replace(CFG, advantage=advantage))
    before, carry, (stats,) = chunks(st, chain_plan(view, mid, right, [right]))
    assert stats.segments.shape == (1, 3) and stats.segments[0, mid] > 0
    assert stats.segments[0, right] > 0 and stats.segments[0, 3 - mid - right] == 0
    assert np.asarray(carry.out_head).tolist()[0] == stats.segments[0].astype(int).tolist()
    assert stats.prefix_steps[0] > 0 and stats.learner_steps[0] > 0
    assert stats.prefix_steps[0] + stats.learner_steps[0] == st.cfg.chunk_interactions
    assert all(moved(before, carry.params))
    walk = chain_plan(view, mid, right, [right])
    walk = walk.replace(edge_probs=walk.edge_probs.at[:, :, right].set(0.0))
    before, carry, (stats,) = chunks(st, walk)
    assert stats.segments[0, mid] > 0 and stats.learner_steps[0] == 0
    assert not any(moved(before, carry.params))


def test_per_edge_reproduces_the_old_student():
    """One policy per edge trains exactly as before the shared option existed: these numbers
    are the old Student's (commit 225a216) on this plan, seed and configuration."""
    view, st, mid, right = make("per_edge")
    _, carry, stats = chunks(st, chain_plan(view, mid, right, [right]), n=2)
    old = [([7, 0, 2], [3, 0, 2], 9, 119, 3.68), ([5, 0, 2], [2, 0, 2], 33, 95, 3.37)]
    assert [view.graph.edges[k].reach.name for k in (mid, right)] == ["mid_right", "right"]
    for s, (segments, successes, learner, prefix, returns) in zip(stats, old):
        assert s.segments[0].tolist() == segments and s.successes[0].tolist() == successes
        assert (s.learner_steps[0], s.prefix_steps[0]) == (learner, prefix)
        assert s.return_sum[0].sum() == pytest.approx(returns, abs=1e-5)
    total = sum(np.abs(x).sum() for x in jax.tree.leaves(jax.device_get(carry.params)))
    assert total == pytest.approx(4974.498046875, rel=1e-6)
