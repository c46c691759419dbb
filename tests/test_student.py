"""The Student and the task layer on a tiny corridor (tests/corridor.py)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.stats import norm

from corridor import corridor_domain
from pointmass import pointmass_domain
from lsts_jax.config import RunConfig
from lsts_jax.episodes import REACHED_BUFFER, GraphView, MachineView, Plan, draw, ring_push
from lsts_jax.methods import METHODS
from lsts_jax.spec import compile_spec
from lsts_jax.student.distributions import SquashedGaussian
from lsts_jax.student.ppo import PPOConfig, Student

CFG = PPOConfig(num_envs=16, rollout_len=32, updates_per_chunk=4, lr=1e-3)


def route_plan(view, route, trainable, start=0):
    """A plan that follows `route` (node -> edge) and trains `trainable` edges."""
    probs = np.zeros((view.num_nodes, view.num_policies), np.float32)
    for node, edge in route.items():
        probs[node, edge] = 1.0
    return Plan(jnp.asarray(probs), jnp.asarray(trainable), jnp.int32(start))


def stack(tree, n):
    return jax.tree.map(lambda x: jnp.stack([x] * n), tree)


def make(spec="achieve right", length=9, reset_mode="chain", allocated=30, cfg=CFG, **dom):
    d = corridor_domain(length=length, **dom)
    view = GraphView(d, compile_spec(spec, d.predicates), allocated=allocated,
                     reset_mode=reset_mode)
    return d, view, Student(d, view, cfg)


def train(student, plan, trials=1, chunks=10, seed=0):
    plans = stack(plan, trials)
    carry = student.init_trials(jax.random.split(jax.random.PRNGKey(seed), trials), plans)
    chunk = student.compiled_chunk()
    history = []
    for _ in range(chunks):
        carry, stats = chunk(carry, plans)
        history.append(jax.device_get(stats))
    return carry, history


@pytest.mark.parametrize("shared", [False, True], ids=["separate", "shared-torso"])
def test_ppo_learns_the_corridor(shared):
    _, view, st = make(length=11, cfg=dataclasses.replace(CFG, shared_torso=shared))
    params = st.init_params(jax.random.split(jax.random.PRNGKey(0), 1))["params"]
    assert set(params) == ({"shared_torso", "actor_head", "critic_head"} if shared else
                           {"actor_torso", "critic_torso", "actor_head", "critic_head"})
    plan = route_plan(view, {0: 0}, [True])
    carry, hist = train(st, plan, trials=2, chunks=12)
    window = np.asarray(carry.outcomes)[:, 0]          # last 100 outcomes per trial
    assert window.mean(axis=1).min() >= 0.95
    last = hist[-1]
    assert (last.successes[:, 0] / last.segments[:, 0]).min() >= 0.95
    # near-optimal: 5 steps from the middle to the end, so well over 100 segments per 2048 steps
    assert last.segments[:, 0].min() > 2048 / 8


def test_frozen_edges_bit_identical_and_prefix_counted():
    _, view, st = make("achieve mid_right ; achieve right")
    plan = route_plan(view, {0: 0, 1: 1}, [False, True])
    plans = stack(plan, 1)
    carry0 = st.init_trials(jax.random.split(jax.random.PRNGKey(1), 1), plans)
    before = jax.device_get((carry0.params, carry0.opt_state))
    carry, stats = st.compiled_chunk()(carry0, plans)
    params, opt = jax.device_get((carry.params, carry.opt_state))
    for old, new in zip(jax.tree.leaves(before), jax.tree.leaves((params, opt))):
        np.testing.assert_array_equal(old[:, 0], new[:, 0])   # edge 0 frozen: identical
    moved = [not np.array_equal(o[:, 1], n[:, 1]) for o, n in
             zip(jax.tree.leaves(before[0]), jax.tree.leaves(params))]
    assert all(moved)                                            # edge 1 trained
    total = st.cfg.chunk_interactions
    assert stats.prefix_steps[0] > 0 and stats.learner_steps[0] > 0
    assert stats.prefix_steps[0] + stats.learner_steps[0] == total
    assert int(carry.interactions[0]) == total


def test_changing_the_learner_never_recompiles():
    _, view, st = make("achieve mid_right ; achieve right")
    traces = []
    fn = jax.jit(jax.vmap(lambda c, p: (traces.append(1), st.train_chunk(c, p))[1]))
    p1 = stack(route_plan(view, {0: 0}, [True, False]), 1)
    p2 = stack(route_plan(view, {0: 0, 1: 1}, [False, True]), 1)
    carry = st.init_trials(jax.random.split(jax.random.PRNGKey(0), 1), p1)
    carry, _ = fn(carry, p1)
    carry, _ = fn(carry, p2)
    carry, _ = fn(carry, p1)
    assert len(traces) == 1


def test_same_seed_same_numbers():
    _, view, st = make("achieve mid_right ; achieve right")
    plan = route_plan(view, {0: 0, 1: 1}, [True, True])
    a_carry, a = train(st, plan, chunks=2, seed=3)
    b_carry, b = train(st, plan, chunks=2, seed=3)
    for x, y in zip(jax.tree.leaves((a, a_carry.params)), jax.tree.leaves((b, b_carry.params))):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    _, c = train(st, plan, chunks=2, seed=4)
    assert not np.array_equal(a[-1].return_sum, c[-1].return_sum)


def test_unrolled_scans_give_the_same_numbers():
    """--unroll changes only how the loops are laid out for the device: a Student whose scans
    run 2 bodies per iteration (the rollout, the advantages, the epochs and minibatches; 2
    divides none of their lengths) trains to the same numbers as the rolled one."""
    cfg = dataclasses.replace(CFG, num_envs=4, rollout_len=9, updates_per_chunk=1, epochs=3,
                              minibatches=3)
    _, view, rolled = make("achieve mid_right ; achieve right", cfg=cfg)
    unrolled = make("achieve mid_right ; achieve right",
                    cfg=dataclasses.replace(cfg, unroll=2))[2]
    plan = route_plan(view, {0: 0, 1: 1}, [True, True])
    (a_carry, a), (b_carry, b) = (train(st, plan, chunks=2, seed=3) for st in (rolled, unrolled))
    for x, y in zip(jax.tree.leaves((a, a_carry.params)), jax.tree.leaves((b, b_carry.params))):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match="unroll"):
        PPOConfig(unroll=0)


def test_draw_follows_the_weights():
    weights = jnp.array([[0.0, 1.0, 3.0, 0.0], [2.0, 0.0, 0.0, 2.0]])
    idx = np.asarray(draw(jax.random.PRNGKey(0), jnp.broadcast_to(weights, (20000, 2, 4))))
    for row, w in enumerate(np.asarray(weights)):
        freq = np.bincount(idx[:, row], minlength=4) / len(idx)
        np.testing.assert_allclose(freq, w / w.sum(), atol=0.015)
        assert freq[w == 0].sum() == 0


def test_only_acting_policies_run_and_give_the_same_numbers():
    """A Student that evaluates only the plan's acting networks (max_acting=2 of 3 edges) trains
    exactly like one that evaluates all of them, and refuses a plan needing more."""
    spec = "(achieve mid_right ; achieve right) or achieve left"
    d, view, full = make(spec)
    lean = Student(d, view, CFG, max_acting=2)
    right = [i for i, e in enumerate(view.graph.edges) if str(e.reach) == "right"][0]
    mid = [i for i, e in enumerate(view.graph.edges) if str(e.reach) == "mid_right"][0]
    plan = route_plan(view, {0: mid, 1: right}, np.arange(3) == right)
    (a_carry, a), (b_carry, b) = (train(st, plan, chunks=2, seed=5) for st in (full, lean))
    for x, y in zip(jax.tree.leaves((a, a_carry.params)), jax.tree.leaves((b, b_carry.params))):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-5, atol=1e-6)
    both = plan.replace(edge_probs=plan.edge_probs.at[0].set(0.5))   # mid or left, then right
    lean.check_plans(stack(plan, 1))
    with pytest.raises(RuntimeError, match="max_acting=2"):
        lean.check_plans(stack(both, 1))


def test_squashed_gaussian_density_and_continuous_ppo():
    """log pi of tanh(u) is the Gaussian density less the tanh Jacobian; PPO with it learns a
    continuous reach task (the point mass of tests/pointmass.py: get east of x = 0.8)."""
    dist = SquashedGaussian(2)
    out = jnp.array([0.3, -0.2, np.log(0.5), np.log(2.0)])
    u, logp = dist.sample(jax.random.PRNGKey(0), jnp.broadcast_to(out, (5, 4)))
    mean, std = np.array([0.3, -0.2]), np.array([0.5, 2.0])
    want = (norm.logpdf(np.asarray(u), mean, std) - np.log(1 - np.tanh(np.asarray(u)) ** 2 + 1e-6))
    np.testing.assert_allclose(np.asarray(logp), want.sum(-1), rtol=1e-4)
    d = dataclasses.replace(pointmass_domain("achieve east"), continuous=True)
    view = GraphView(d, compile_spec(d.spec, d.predicates), allocated=30)
    st = Student(d, view, CFG)
    assert isinstance(st.dist, SquashedGaussian)
    carry, hist = train(st, route_plan(view, {0: 0}, [True]), chunks=8)
    assert np.asarray(carry.outcomes)[0, 0].mean() >= 0.9


def test_trials_are_independent_of_batching():
    _, view, st = make()
    plan = route_plan(view, {0: 0}, [True])
    keys = jax.random.split(jax.random.PRNGKey(7), 3)
    together = st.compiled_chunk()(st.init_trials(keys, stack(plan, 3)), stack(plan, 3))[1]
    alone = st.compiled_chunk()(st.init_trials(keys[1:2], stack(plan, 1)), stack(plan, 1))[1]
    np.testing.assert_allclose(np.asarray(together.return_sum[1]),
                               np.asarray(alone.return_sum[0]), rtol=1e-5)


def test_reached_buffer_stores_the_teleport_states_of_chain_walks():
    d, view, st = make("achieve mid_right ; achieve right", reset_mode="reached")
    plan = route_plan(view, {0: 0, 1: 1}, [True, True], start=0)
    carry, _ = train(st, plan, chunks=2)
    buf, count = carry.memory
    assert int(count[0, 1]) > 0
    n = min(int(count[0, 1]), view.buffer_size)
    stored = np.asarray(buf.pos[0, 1, :n])
    teleported = d.teleport(jax.random.PRNGKey(0), jnp.int32(1)).pos
    assert (stored == int(teleported)).all()
    # episodes then start at node 1 from those states: only edge 1 acts, no prefix
    plan1 = route_plan(view, {1: 1}, [False, True], start=1)
    carry, stats = st.compiled_chunk()(carry, stack(plan1, 1))
    assert stats.prefix_steps[0] == 0 and stats.segments[0, 0] == 0 and stats.segments[0, 1] > 0


def test_the_reached_buffer_keeps_the_last_arrivals_up_to_its_size():
    """Once a node's in-edges are learnt no episode arrives there any more, so its out-edges
    train from its ring for good: the ring holds the last `buffer_size` arrivals (the run's
    `--reached-buffer`), and restored starts draw from all of them."""
    buf, head = jnp.zeros((2, 4), jnp.int32), jnp.zeros(2, jnp.int32)
    for first in (0, 4, 8):     # ten arrivals at node 1 over three calls (two masked out)
        values = jnp.arange(first, first + 4)
        buf, head = ring_push(buf, head, jnp.ones(4, jnp.int32), values < 10, values, 2)
    assert int(head[1]) == 10 and int(head[0]) == 0
    assert sorted(np.asarray(buf[1]).tolist()) == [6, 7, 8, 9]

    d = corridor_domain(length=9)
    compiled = compile_spec("achieve mid_right ; achieve right", d.predicates)
    for size in (REACHED_BUFFER, 3):
        cfg = RunConfig(reset_mode="reached", reached_buffer=size)
        view = METHODS["lsts"].make_view(d, compiled, cfg)
        stored, count = view.init_memory(jax.random.PRNGKey(0))
        assert view.buffer_size == size and stored.pos.shape == (view.num_nodes, size)
    # starts restored from a full ring of three distinct states use every one of them
    stored = stored.replace(pos=stored.pos.at[1].set(jnp.array([2, 3, 4], jnp.int32)))
    plan = route_plan(view, {1: 1}, [False, True], start=1)
    starts = jax.vmap(lambda k: view.reset(k, plan, (stored, count.at[1].set(3))).env_state.pos)(
        jax.random.split(jax.random.PRNGKey(1), 64))
    assert set(np.asarray(starts).tolist()) == {2, 3, 4}


def test_teleport_mode_starts_at_the_node():
    _, view, st = make("achieve mid_right ; achieve right", reset_mode="teleport")
    plan = route_plan(view, {1: 1}, [False, True], start=1)
    carry, stats = st.compiled_chunk()(st.init_trials(jax.random.split(jax.random.PRNGKey(0), 1),
                                                      stack(plan, 1)), stack(plan, 1))
    assert stats.segments[0, 0] == 0 and stats.segments[0, 1] > 0
    assert int(carry.slots.node.min()) == 1


class _OneStep:
    """Run view.after_step for a slot placed at `pos` following `edge`, taking `action`."""

    def __init__(self, view, domain):
        self.view, self.d = view, domain

    def __call__(self, pos, edge, action, t_seg=0):
        plan = route_plan(self.view, {0: edge}, [True] * self.view.num_policies)
        slot = self.view.reset(jax.random.PRNGKey(0), plan, ())
        state = slot.env_state.replace(pos=jnp.int32(pos))
        slot = slot.replace(env_state=state, t_seg=jnp.int32(t_seg))
        obs, state, term = self.d.step(jax.random.PRNGKey(1), state, action)
        return self.view.after_step(jax.random.PRNGKey(2), slot, state, obs, term, plan)


def test_subtask_reward_and_reach_avoid():
    d = corridor_domain(length=9)
    view = GraphView(d, compile_spec("achieve left or achieve right", d.predicates),
                     allocated=100)
    step = _OneStep(view, d)
    right = [i for i, e in enumerate(view.graph.edges) if str(e.reach) == "right"][0]
    left = 1 - right
    _, info = step(7, right, 1, t_seg=9)
    assert bool(info.seg_success) and float(info.reward) == pytest.approx(1 - 0.9 * 10 / 100)
    _, info = step(7, left, 1)       # reaching the sibling's predicate fails Task(q0, left)
    assert bool(info.seg_done) and not bool(info.seg_success) and float(info.reward) == 0.0
    _, info = step(3, right, 1, t_seg=99)   # allocation spent
    assert bool(info.seg_done) and not bool(info.seg_success)
    _, info = step(3, right, 1, t_seg=5)    # still going
    assert not bool(info.seg_done)


def test_constraint_and_terminal_hazard_fail_the_edge():
    d = corridor_domain(length=9, pit_cell=2)
    view = GraphView(d, compile_spec("achieve right ensuring !pit", d.predicates))
    step = _OneStep(view, d)
    _, info = step(3, 0, 0)          # into the pit: constraint broken and terminal
    assert bool(info.seg_done) and not bool(info.seg_success) and bool(info.episode_done)


def test_machine_view_whole_task_episodes():
    d = corridor_domain(length=9)
    c = compile_spec("achieve left ; achieve right", d.predicates)
    view = MachineView(d, c, horizon=60)
    st = Student(d, view, CFG)
    assert st.extra_dim == c.reward_machine.num_states
    plan = Plan(jnp.zeros((1, 1)), jnp.array([True]), jnp.int32(0))
    carry, hist = train(st, plan, chunks=15)
    last = hist[-1]
    assert last.episode_successes[0] / max(last.episodes[0], 1) >= 0.9
