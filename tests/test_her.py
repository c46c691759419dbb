"""The HER Student (DDPG + HER, SAC + HER) on the point mass (tests/pointmass.py).

Compiles are the cost on a CPU (20-30 s each on the shared 2-core machine), so the tests that
only need a few chunks share one compiled program of one Student (the `branching` fixture),
whose trace counter also proves that plans never recompile it.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pointmass import GOAL1, GOAL2, pointmass_domain
from xla import optimised
from lsts_jax import checkpoints
from lsts_jax.config import ConfigError, parse_config
from lsts_jax.episodes import GraphView, Plan
from lsts_jax.spec import compile_spec
from lsts_jax.student.her import HERConfig, HERStudent

# 8 envs x 25 steps per cycle, 4 cycles: 800 interactions per chunk; 40 batches of 256 per cycle
LEARN = HERConfig(num_envs=8, rollout_len=25, cycles_per_chunk=4, batches_per_cycle=40,
                  batch_size=256, buffer_size=2 ** 14, hidden=(64, 64))
# few updates, and a ring of 100 steps per env that 2 chunks (200 steps) wrap
SMALL = HERConfig(num_envs=8, rollout_len=25, cycles_per_chunk=4, batches_per_cycle=5,
                  batch_size=256, buffer_size=800, hidden=(32, 32))
BRANCHING = "(achieve reached ; achieve reached2) or achieve east"
REACHED, EAST, REACHED2 = 0, 1, 2     # edge ids of BRANCHING's graph (checked in the fixture)


def route_plan(view, route, trainable, start=0):
    """A plan that draws edges from `route` (node -> {edge: probability}), training
    `trainable`."""
    probs = np.zeros((view.num_nodes, view.num_policies), np.float32)
    for node, edges in route.items():
        for edge, p in edges.items():
            probs[node, edge] = p
    return Plan(jnp.asarray(probs), jnp.asarray(trainable), jnp.int32(start))


def stack(tree, n=1):
    return jax.tree.map(lambda x: jnp.stack([x] * n), tree)


def make(spec, cfg, allocated=50):
    d = pointmass_domain(spec)
    view = GraphView(d, compile_spec(spec, d.predicates), allocated=allocated)
    return d, view, HERStudent(d, view, cfg)


def one(tree):
    """Trial 0 of a carry (a leading trial axis) as host arrays."""
    return jax.tree.map(lambda x: np.asarray(x[0]), jax.device_get(tree))


class Counted:
    """The student's compiled chunks (training: `fn`, evaluation: `eval`), counting how often
    the training chunk is traced."""

    def __init__(self, student):
        self.student, self.traces = student, 0
        train_chunk = student.train_chunk

        def counting(carry, plan, train=True):
            self.traces += train
            return train_chunk(carry, plan, train)
        student.train_chunk = counting        # compiled_chunk looks it up when tracing
        self.fn, self.eval = student.compiled_chunk(), student.compiled_chunk(train=False)

    def run(self, plan, chunks=1, seed=0):
        plans = stack(plan)
        carry = self.student.init_trials(jax.random.split(jax.random.PRNGKey(seed), 1), plans)
        history = []
        for _ in range(chunks):
            carry, stats = self.fn(carry, plans)
            history.append(jax.device_get(stats))
        return carry, history


@pytest.fixture(scope="module")
def branching():
    d, view, st = make(BRANCHING, SMALL)
    assert [str(e.reach) for e in view.graph.edges] == ["reached", "east", "reached2"]
    return d, view, st, Counted(st)


def everyone(view):
    return route_plan(view, {0: {REACHED: 0.5, EAST: 0.5}, 1: {REACHED2: 1.0}}, [True] * 3)


def test_goal_specs_agree_with_the_labels():
    """The domain's hook is the predicate: achieved vs desired within the threshold."""
    d = pointmass_domain()
    obs, states = jax.vmap(d.reset)(jax.random.split(jax.random.PRNGKey(0), 4000))
    # move each position next to goal 1 or 2, at distances around the radius
    near = jax.random.uniform(jax.random.PRNGKey(1), (4000, 2), minval=-0.15, maxval=0.15)
    pos = states.goals[jnp.arange(4000), jnp.arange(4000) % 2] + near
    states = states.replace(pos=pos)
    obs = jax.vmap(d.observe)(states)
    labels = np.asarray(jax.vmap(d.labels)(states))
    for i, name in enumerate(("reached", "reached2")):
        spec = d.goals[name]
        held = np.linalg.norm(spec.achieved(obs) - obs[:, spec.desired], axis=-1) < spec.threshold
        np.testing.assert_array_equal(held, labels[:, i])
        assert 200 < held.sum() < 3800


def test_only_goal_edges_are_relabelled(branching):
    _, _, st, _ = branching
    np.testing.assert_array_equal(st.relabelled_policies(), [True, False, True])


def test_relabelled_transitions_are_transitions_of_their_own_segment(branching):
    """After the ring wrapped: every relabelled goal is the achieved goal of a later step of
    the same segment (within the segment's last stored step), its reward is the goal test at
    that goal (0 hit, -1 miss, -1/(1-gamma) where the step failed the edge anyway), and
    transitions not relabelled keep their own reward."""
    d, view, st, counted = branching
    carry, _ = counted.run(everyone(view), chunks=2, seed=1)
    replay = one(carry.replay)
    s = st.cfg.buffer_rows
    assert replay.head > s                                  # wrapped
    data, head = replay.data, int(replay.head)
    time = head - 1 - (head - 1 - np.arange(s)) % s         # absolute time of each row
    sample = jax.jit(st.sample)
    never = np.float32(-1.0 / (1.0 - st.cfg.gamma))     # as the learner computes it
    for policy, goal in ((REACHED, GOAL1), (REACHED2, GOAL2), (EAST, None)):
        cdf = st._cdf(jax.tree.map(jnp.asarray, replay), jnp.array([policy]))[0]
        batch, where = jax.device_get(sample(replay, cdf, policy, jax.random.PRNGKey(policy)))
        row, col, future, relabelled = (where[k] for k in ("row", "col", "future",
                                                           "relabelled"))
        assert (data["policy"][row, col] == policy).all()
        if goal is None:
            assert not relabelled.any()
        else:
            assert 0.7 < relabelled.mean() < 0.9               # future_p = 0.8
        start = data["start"][row, col]
        segment_end = np.array([time[(data["start"][:, c] == st0)].max()
                                for st0, c in zip(start, col)])
        assert (future >= time[row]).all() and (future <= segment_end).all()
        assert (data["start"][future % s, col] == start).all()
        spoiled, success = data["spoiled"][row, col], data["success"][row, col]
        expected = np.where(success, 0.0, np.where(spoiled, never, -1.0))
        if goal is not None:
            g = data["next_obs"][future % s, col][:, 0:2]
            np.testing.assert_array_equal(batch["x"][relabelled][:, goal], g[relabelled])
            np.testing.assert_array_equal(batch["x2"][relabelled][:, goal], g[relabelled])
            hit = np.linalg.norm(batch["x2"][:, 0:2] - g, axis=-1) < d.goals["reached"].threshold
            expected = np.where(relabelled, np.where(spoiled, never, np.where(hit, 0.0, -1.0)),
                                expected)
            assert (batch["reward"][relabelled] == 0).any()
        np.testing.assert_array_equal(batch["reward"], expected)
        np.testing.assert_array_equal(batch["done"], expected != -1.0)
    assert (data["spoiled"] & (data["policy"] == REACHED)).any()   # east ended some: covered


def test_frozen_policies_bit_identical_and_prefix_counted(branching):
    """Training `east` while the frozen `reached` (and `reached2` behind it) act in half the
    episodes: only policy 1 moves, the frozen policies' steps count as prefix steps. (The chain
    walk proper is in test_ddpg_her_learns_a_chain_of_goals.)"""
    _, view, st, counted = branching
    plans = stack(everyone(view).replace(trainable=jnp.array([False, True, False])))
    carry = st.init_trials(jax.random.split(jax.random.PRNGKey(2), 1), plans)
    before = jax.device_get((carry.params, carry.target, carry.opt_state, carry.norm))
    carry, stats = counted.fn(carry, plans)
    after = jax.device_get((carry.params, carry.target, carry.opt_state, carry.norm))
    for old, new in zip(jax.tree.leaves(before), jax.tree.leaves(after)):
        np.testing.assert_array_equal(old[:, [REACHED, REACHED2]], new[:, [REACHED, REACHED2]])
    moved = [not np.array_equal(o[:, EAST], n[:, EAST]) for o, n in
             zip(jax.tree.leaves(before[0]), jax.tree.leaves(after[0]))]
    assert all(moved)
    total = st.cfg.chunk_interactions
    assert stats.prefix_steps[0] > 0 and stats.learner_steps[0] > 0
    assert stats.prefix_steps[0] + stats.learner_steps[0] == total
    assert int(carry.interactions[0]) == total


def test_same_seed_same_numbers(branching):
    """Two runs from the same carry agree to the bit; another RNG key gives other numbers."""
    _, view, st, counted = branching
    plans = stack(everyone(view))
    start = st.init_trials(jax.random.split(jax.random.PRNGKey(3), 1), plans)

    def run(key):
        carry = jax.tree.map(jnp.copy, start).replace(key=key)
        carry, stats = counted.fn(carry, plans)
        return jax.device_get((stats, carry.params, carry.replay))
    a, b, c = (run(jax.random.split(jax.random.PRNGKey(k), 1)) for k in (5, 5, 6))
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[0].return_sum, c[0].return_sum)


def trained(st, counted, plans, seed, chunks):
    """(the initial carry, the carry after `chunks` chunks of `plans`) of one trial, on the
    host."""
    initial = st.init_trials(jax.random.split(jax.random.PRNGKey(seed), 1), plans)
    carry = jax.tree.map(jnp.copy, initial)
    for _ in range(chunks):
        carry, _ = counted.fn(carry, plans)
    return jax.device_get(initial), jax.device_get(carry)


def test_a_checkpoint_restores_the_replay_exactly_and_small(branching):
    """Three chunks wrap SMALL's ring of 100 rows; the carry comes back bit for bit from a
    checkpoint that stores next_obs against the next row's obs
    (`HERStudent.checkpoint_reference`), and that checkpoint is smaller than one without."""
    _, view, st, counted = branching
    initial_host, carry = trained(st, counted, stack(everyone(view)), seed=4, chunks=3)
    assert int(carry.replay.head[0]) > st.cfg.buffer_rows
    data = checkpoints.encode({"carry": carry}, initial_host, st.checkpoint_reference)
    back = checkpoints.decode(data, initial_host, st.checkpoint_reference)["carry"]
    for x, y in zip(jax.tree.leaves(carry), jax.tree.leaves(back)):
        assert x.dtype == y.dtype and x.shape == y.shape
        assert np.array_equal(np.asarray(x).view(np.uint8), np.asarray(y).view(np.uint8))
    plain = checkpoints.encode({"carry": carry}, initial_host)
    assert len(data) < len(plain) - 0.8 * carry.replay.data["next_obs"].nbytes


def test_a_frozen_policy_s_training_state_is_never_read(branching):
    """What lets a checkpoint store a learnt edge's Adam moments and target networks as they
    began (HERStudent.training_state, trainer.py): train `reached`, then only `reached2` from
    where `reached` walks, once from the carry and once with `reached`'s training state put
    back to its start; every other leaf, the networks included, comes out bit for bit equal."""
    _, view, st, counted = branching
    first = stack(route_plan(view, {0: {REACHED: 1.0}}, [True, False, False]))
    second = stack(route_plan(view, {0: {REACHED: 1.0}, 1: {REACHED2: 1.0}},
                              [False, False, True]))
    start, after = trained(st, counted, first, seed=5, chunks=2)
    reset = after.replace(**{name: jax.tree.map(
        lambda now, begun: np.concatenate([begun[:, :1], now[:, 1:]], axis=1),
        getattr(after, name), getattr(start, name)) for name in st.training_state})
    assert not all(np.array_equal(a, b) for a, b in
                   zip(jax.tree.leaves(after.opt_state), jax.tree.leaves(reset.opt_state)))
    ends = []
    for c in (after, reset):
        c = jax.tree.map(jnp.asarray, c)
        for _ in range(2):
            c, _ = counted.fn(c, second)
        ends.append(jax.device_get(c))
    for name in ("params", "norm", "replay", "slots", "key", "outcomes", "interactions"):
        for x, y in zip(*(jax.tree.leaves(getattr(e, name)) for e in ends)):
            assert np.array_equal(np.asarray(x), np.asarray(y)), name
    for name in st.training_state:
        for x, y in zip(*(jax.tree.leaves(getattr(e, name)) for e in ends)):
            assert np.array_equal(np.asarray(x)[:, 1:], np.asarray(y)[:, 1:]), name


def test_changing_the_learner_never_recompiles(branching):
    _, view, st, counted = branching
    plans = [everyone(view),
             route_plan(view, {0: {REACHED: 1.0}}, [True, False, False]),
             route_plan(view, {0: {REACHED: 1.0}, 1: {REACHED2: 1.0}}, [False, False, True]),
             route_plan(view, {0: {EAST: 1.0}}, [False, True, False])]
    carry = st.init_trials(jax.random.split(jax.random.PRNGKey(0), 1), stack(plans[0]))
    for plan in plans:
        carry, _ = counted.fn(carry, stack(plan))
    assert counted.traces == 1


def evaluate(counted, carry, plan, chunks=3):
    """(segment success rate per policy, whole-task episode success) of noise-free acting."""
    ev = counted.eval
    plans = stack(plan)
    seg, win, eps, wins = 0.0, 0.0, 0.0, 0.0
    for _ in range(chunks):
        carry, s = ev(carry, plans)
        s = jax.device_get(s)
        seg, win = seg + s.segments[0], win + s.successes[0]
        eps, wins = eps + s.episodes[0], wins + s.episode_successes[0]
    return win / np.maximum(seg, 1), wins / max(eps, 1)


@optimised()  # 80 chunks of training: optimising pays here
def test_ddpg_her_learns_a_chain_of_goals():
    """LSTS's use of the Student in miniature: learn `reached`, then `reached2` from where the
    frozen `reached` policy walks (chain mode), with one compiled program."""
    _, view, st = make("achieve reached ; achieve reached2", LEARN)
    counted = Counted(st)
    first = route_plan(view, {0: {0: 1.0}}, [True, False])
    second = route_plan(view, {0: {0: 1.0}, 1: {1: 1.0}}, [False, True])
    carry, _ = counted.run(first, chunks=40, seed=0)
    rate, _ = evaluate(counted, jax.tree.map(jnp.copy, carry), first)
    assert rate[0] >= 0.9
    frozen = jax.device_get(jax.tree.map(lambda x: x[:, 0], carry.params))
    for _ in range(40):
        carry, stats = counted.fn(carry, stack(second))
    assert stats.prefix_steps[0] > 0
    for old, new in zip(jax.tree.leaves(frozen), jax.tree.leaves(carry.params)):
        np.testing.assert_array_equal(old, np.asarray(new[:, 0]))
    rate, whole = evaluate(counted, carry, second)
    assert rate[1] >= 0.9 and whole >= 0.8
    assert counted.traces == 1


@pytest.mark.slow
def test_sac_her_learns_the_point_mass():
    _, view, st = make("achieve reached", dataclasses.replace(LEARN, algo="sac"))
    plan = route_plan(view, {0: {0: 1.0}}, [True])
    counted = Counted(st)
    carry, _ = counted.run(plan, chunks=20, seed=0)
    assert evaluate(counted, carry, plan)[0][0] >= 0.9


def test_run_options_reach_the_her_config():
    """--num-envs, --her-batches, --her-batch-size, --her-target-every, --her-hidden and
    --her-greedy-envs set the HER Student's envs per trial, gradient steps per cycle, samples
    per step (what trades interactions per second against learning per interaction), target
    updates, widths and noise-free envs."""
    cfg, _ = parse_config(["--student", "her", "--num-envs", "64", "--her-batches", "80",
                           "--her-batch-size", "1024", "--her-hidden", "128,128",
                           "--her-target-every", "20", "--her-greedy-envs", "8"])
    her = cfg.her()
    assert (her.num_envs, her.batches_per_cycle, her.batch_size, her.hidden,
            her.target_every, her.greedy_envs) == (64, 80, 1024, (128, 128), 20, 8)
    assert cfg.from_dict(cfg.to_dict()) == cfg       # what --resume rebuilds
    default = parse_config([])[0].her()
    assert (default.batches_per_cycle, default.batch_size, default.hidden) == (
        HERConfig().batches_per_cycle, HERConfig().batch_size, HERConfig().hidden)


def test_greedy_envs_act_with_the_actor_and_alone_fill_the_window():
    """With greedy_envs 3 of 8 the last three envs act with the actor's own action while
    training and the other five explore; with one step per segment (allocated 1) every env ends
    25 segments a cycle, and the convergence window counts exactly the greedy envs' 3 x 25 while
    the Teacher's statistics keep all 8 x 25."""
    cfg = dataclasses.replace(SMALL, cycles_per_chunk=1, greedy_envs=3)
    _, view, st = make(BRANCHING, cfg, allocated=1)
    plans = stack(route_plan(view, {0: {REACHED: 1.0}}, [True, False, False]))
    carry = st.init_trials(jax.random.split(jax.random.PRNGKey(7), 1), plans)
    start = one(carry)
    carry, stats = st.compiled_chunk()(carry, plans)
    after, stats = one(carry), jax.device_get(stats)
    rows = {name: v[:cfg.rollout_len] for name, v in after.replay.data.items()}
    assert (rows["policy"] == REACHED).all()
    x = jax.vmap(jax.vmap(st._input))(rows["obs"], rows["vx"])
    norm = {name: v[REACHED] for name, v in start.norm.items()}
    actor = jax.tree.map(lambda v: v[REACHED], start.params["actor"])
    mu = np.asarray(st.algo.actor.apply(actor, st._normalise(norm, x)))
    np.testing.assert_allclose(rows["action"][:, 5:], mu[:, 5:], rtol=1e-5, atol=1e-6)
    assert (np.abs(rows["action"][:, :5] - mu[:, :5]).max(-1) > 1e-3).all()
    assert int(stats.segments[0, REACHED]) == 8 * cfg.rollout_len
    assert int(after.out_head[REACHED]) == 3 * cfg.rollout_len
    with pytest.raises(ValueError, match="greedy_envs must lie in"):
        HERConfig(num_envs=8, greedy_envs=8)


@pytest.mark.parametrize("target_every, updates", [(0, 1), (2, 2)])
def test_targets_move_once_per_target_every_gradient_steps(target_every, updates):
    """With learning rates 0 the networks stay put, so each polyak update halves (polyak 0.5)
    the targets' distance to them: 4 batches per cycle move the targets once by default
    (baselines' once per cycle) and every `target_every` steps otherwise (what keeps the
    targets' updates per interaction when more envs fill a cycle)."""
    cfg = dataclasses.replace(SMALL, cycles_per_chunk=1, batches_per_cycle=4, polyak=0.5,
                              lr_actor=0.0, lr_critic=0.0, target_every=target_every)
    _, view, st = make(BRANCHING, cfg)
    plans = stack(route_plan(view, {0: {REACHED: 1.0}}, [True, False, False]))
    carry = st.init_trials(jax.random.split(jax.random.PRNGKey(0), 1), plans)
    carry = carry.replace(target=jax.tree.map(lambda t: t + 1.0, carry.target))
    carry, _ = st.compiled_chunk()(carry, plans)
    params, target = jax.device_get((carry.params, carry.target))
    for name in target:
        for p, t in zip(jax.tree.leaves(params[name]), jax.tree.leaves(target[name])):
            np.testing.assert_allclose(t[0, REACHED] - p[0, REACHED], 0.5 ** updates, rtol=1e-5)
            np.testing.assert_allclose(t[0, EAST] - p[0, EAST], 1.0, rtol=1e-5)   # frozen


def test_target_every_must_divide_the_batches():
    with pytest.raises(ConfigError, match="--her-greedy-envs: must be 0 or more and below"):
        parse_config(["--student", "her", "--num-envs", "16", "--her-greedy-envs", "16"])
    with pytest.raises(ConfigError, match="--her-target-every: must be 0"):
        parse_config(["--student", "her", "--her-batches", "40", "--her-target-every", "3"])
    with pytest.raises(ValueError, match="target_every must be 0 or divide"):
        HERConfig(batches_per_cycle=40, target_every=3)
