"""DiRL's dense edge reward (GraphView edge_reward="dense") on constructed NineRooms states, the
gridworld's quantitative labels it reads, and its refusal where a domain has none."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from corridor import corridor_domain
from lsts_jax.config import ConfigError, parse_config
from lsts_jax.domain import make_domain
from lsts_jax.episodes import GraphView, Plan
from lsts_jax.spec import compile_spec
from lsts_jax.trainer import Run

FORWARD, PICKUP, LEFT = 2, 3, 0         # NineRooms' action indices
UP, DOWN = 3, 1


@pytest.fixture(scope="module")
def nine_rooms():
    d = make_domain("gridworld")
    c = compile_spec(d.spec, d.predicates)
    views = {r: GraphView(d, c, edge_reward=r, gamma=0.99) for r in ("sparse", "dense")}
    hard_key = [i for i, e in enumerate(c.graph.edges) if (e.src, e.dst) == (0, 1)][0]
    return d, views, hard_key


def step(d, view, edge, pos, direction, action, pointer=0, t_seg=0):
    """after_step of a slot following `edge` with the agent at `pos` facing `direction`."""
    probs = np.zeros((view.num_nodes, view.num_tasks), np.float32)
    probs[0, edge] = 1.0
    plan = Plan(jnp.asarray(probs), jnp.ones(view.num_tasks, bool), jnp.int32(0))
    slot = view.reset(jax.random.PRNGKey(0), plan, ())
    state = slot.env_state.replace(pos=jnp.array(pos, jnp.int32), dir=jnp.int32(direction))
    slot = slot.replace(env_state=state, pointer=jnp.int32(pointer), t_seg=jnp.int32(t_seg))
    obs, after, term = d.step(jax.random.PRNGKey(1), state, action)
    return view.after_step(jax.random.PRNGKey(2), slot, after, obs, term, plan)


def test_gridworld_values_are_minus_the_distance_to_holding():
    d = make_domain("gridworld", map="key_corridor")     # #>.K.D.G#: key, door, goal in a row
    _, s = d.reset(jax.random.PRNGKey(0))
    np.testing.assert_array_equal(d.label_values(s), [-2, -4, -6])
    s = s.replace(pos=jnp.array([2, 1], jnp.int32))
    np.testing.assert_array_equal(d.label_values(s), [-1, -3, -5])
    _, s, _ = d.step(jax.random.PRNGKey(0), s, PICKUP)   # the key lies in front
    np.testing.assert_array_equal(d.label_values(s), [1, -3, -5])
    assert d.quantitative and not corridor_domain().quantitative


def test_gridworld_values_hold_exactly_where_the_labels_do():
    """The quantitative convention (> 0 exactly when the predicate holds) along random walks
    of NineRooms, lava included."""
    d = make_domain("gridworld")

    def walk(key):
        _, s = d.reset(key)

        def body(s, k):
            _, s, _ = d.step(k, s, jax.random.randint(k, (), 0, 6))
            return s, (d.labels(s), d.label_values(s))
        return jax.lax.scan(body, s, jax.random.split(key, 60))[1]

    labels, values = jax.jit(jax.vmap(walk))(jax.random.split(jax.random.PRNGKey(0), 32))
    np.testing.assert_array_equal(np.asarray(values) > 0, np.asarray(labels))
    assert np.asarray(labels)[..., d.predicates.index("lava")].any()


def test_dense_potential_grows_toward_the_reach_predicate(nine_rooms):
    d, views, e = nine_rooms
    dense = views["dense"]
    _, s = d.reset(jax.random.PRNGKey(0))
    near, far = (s.replace(pos=jnp.array(p, jnp.int32)) for p in ([1, 2], [1, 7]))
    phi = [float(dense.potential(d.label_values(x), e)) for x in (near, far)]
    assert phi == [-1.0, -6.0]                            # minus the distance to the hard key
    # one step north toward the key (distance 2 -> 1), a turn in place, the pickup
    _, toward = step(d, dense, e, [1, 3], UP, FORWARD)
    _, turn = step(d, dense, e, [1, 3], UP, LEFT)
    _, reach = step(d, dense, e, [1, 2], UP, PICKUP)
    assert float(toward.reward) == pytest.approx(0.99 * -1 + 2)
    assert float(turn.reward) == pytest.approx(0.99 * -2 + 2)
    assert bool(reach.seg_success)
    assert float(reach.reward) == pytest.approx((1 - 0.9 / 100) + 1)   # LSTS reward + shaping
    for info in (step(d, views["sparse"], e, [1, 3], UP, FORWARD)[1],
                 step(d, views["sparse"], e, [1, 3], UP, LEFT)[1]):
        assert float(info.reward) == 0.0


def test_dense_safety_penalty_sticks(nine_rooms):
    d, views, e = nine_rooms
    dense, sparse = views["dense"], views["sparse"]
    broken = int(dense.table.num_constraints[e])          # the pointer ran out: !lava broken
    # onto the lava from (2, 4): the constraint breaks (penalty) and the hazard ends the segment
    slot, info = step(d, dense, e, [2, 4], DOWN, FORWARD)
    assert int(slot.pointer) == broken and bool(info.seg_done) and not bool(info.seg_success)
    assert float(info.reward) == pytest.approx(0.99 * -5 + 4 - 1)
    # broken earlier, now on safe ground: the penalty stays and the segment goes on
    slot, info = step(d, dense, e, [1, 3], UP, FORWARD, pointer=broken, t_seg=5)
    assert float(info.reward) == pytest.approx(0.99 * -1 + 2 - 1)
    assert not bool(info.seg_done) and int(slot.pointer) == broken and int(slot.t_seg) == 6
    # ...and reaching the key no longer succeeds
    _, info = step(d, dense, e, [1, 2], UP, PICKUP, pointer=broken, t_seg=6)
    assert not bool(info.seg_success) and not bool(info.seg_done)
    assert float(info.reward) == pytest.approx(0.99 * 0 + 1 - 1)
    # the sparse reward fails the segment at once, reward 0
    _, info = step(d, sparse, e, [1, 3], UP, FORWARD, pointer=broken, t_seg=5)
    assert bool(info.seg_done) and not bool(info.seg_success) and float(info.reward) == 0.0


def test_dense_needs_quantitative_values(tmp_path):
    d = corridor_domain()
    with pytest.raises(ValueError, match="domain 'corridor' has no quantitative predicate"):
        GraphView(d, compile_spec(d.spec, d.predicates), edge_reward="dense")
    cfg, _ = parse_config(["--domain", "turtlebot", "--method", "dirl", "--edge-reward",
                           "dense", "--trials", "1", "--out", str(tmp_path)])
    with pytest.raises(ValueError, match="domain 'turtlebot' has no quantitative predicate"):
        Run(cfg)
    with pytest.raises(ConfigError, match="--edge-reward: choose one of sparse, dense"):
        parse_config(["--edge-reward", "shaped"])
    with pytest.raises(ConfigError, match="--edge-reward: the HER student learns from its own"):
        parse_config(["--domain", "panda", "--method", "dirl", "--edge-reward", "dense"])
    with pytest.raises(ConfigError, match="--tscl-policy: choose one of shared, per_edge"):
        parse_config(["--method", "tscl", "--tscl-policy", "both"])
