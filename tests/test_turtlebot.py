"""TurtleBot arena: ray casting against analytic distances, motion stopped by walls and blocks,
pick-up and drop, the goal and lava predicates, episode flags, determinism, batching, the
domain record, rendering and the command line. Most tests build a state by hand and call one
compiled ``step_env`` shared by the module, so the file compiles only a handful of programs."""

import io

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lsts_jax.domain import make_domain
from lsts_jax.envs.turtlebot import TurtleBot, TurtleState, make
from lsts_jax.envs.turtlebot import core as C
from lsts_jax.envs.turtlebot import geometry as G
from lsts_jax.envs.turtlebot import render as R
from lsts_jax.envs.turtlebot.__main__ import main, play
from lsts_jax.spec import compile_spec

FORWARD, BACKWARD, LEFT, RIGHT, PICKUP, DROP = range(6)
AWAY = ((0.5, 2.5), (2.5, 2.5))  # keys out of the way of the tests in the lower half
UP, DOWN = np.pi / 2, -np.pi / 2
EPS = 1e-5  # float32 slack on positions


@pytest.fixture(scope="module")
def tb():
    return make()


@pytest.fixture(scope="module")
def step_env(tb):
    return jax.jit(tb[0].step_env)


@pytest.fixture(scope="module")
def resets(tb):
    """(keys, (obs, states)) of 256 resets, one compile for the tests that need a batch."""
    keys = jax.random.split(jax.random.key(3), 256)
    return keys, jax.vmap(tb[0].reset, (0, None))(keys, tb[1])


def put(pos, heading, keys=AWAY, goal=(1.5, 2.6), carry=0):
    """A hand-placed state: robot at ``pos`` facing ``heading``, keys and goal where told."""
    return TurtleState(time=jnp.int32(0), pos=jnp.array(pos, jnp.float32),
                       heading=jnp.float32(heading % (2 * np.pi)),
                       keys=jnp.array(keys, jnp.float32), goal=jnp.array(goal, jnp.float32),
                       carry=jnp.int32(carry))


def run(tb, step_env, state, *actions):
    """Apply actions with ``step_env`` (no reset); the last step's five outputs."""
    for a in actions:
        out = step_env(jax.random.key(0), state, a, tb[1])
        state = out[1]
    return out


labels = jax.jit(TurtleBot.labels, static_argnums=0)  # envs compare by value: one compile


def label(tb, state, name):
    return bool(labels(tb[0], state, tb[1])[C.PREDICATES.index(name)])


def wall_distance(x, y, angle):
    """Analytic horizontal distance from (x, y) to the arena's boundary along ``angle``."""
    c, s = np.cos(angle), np.sin(angle)
    ts = [(C.ARENA - x) / c if c > 1e-12 else np.inf, -x / c if c < -1e-12 else np.inf,
          (C.ARENA - y) / s if s > 1e-12 else np.inf, -y / s if s < -1e-12 else np.inf]
    return min(ts)


# ---------------------------------------------------------------- reset, ray casting

def test_reset_places_everything_in_its_region_and_is_deterministic(tb, resets):
    env, p = tb
    keys, (obs, s) = resets
    s, p_np = jax.tree.map(np.asarray, s), jax.tree.map(np.asarray, p)
    inside = lambda pts, r: ((pts >= r[..., :2]) & (pts <= r[..., 2:])).all(-1)
    assert inside(s.pos, p_np.start_region).all() and inside(s.keys, p_np.key_regions).all()
    assert inside(s.goal, p_np.goal_region).all()
    assert ((s.heading >= 0) & (s.heading < 2 * np.pi)).all() and s.heading.std() > 1.5
    assert (s.carry == 0).all() and (s.time == 0).all()
    assert obs["image"].shape == (256, 16, 32, 3) and obs["image"].dtype == jnp.uint8
    assert (np.asarray(obs["inventory"]) == [1.0, 0.0, 0.0]).all()
    # the robot starts clear of both keys, the goal and the lava
    def gap(centres, half):  # robot centre to the nearest point of each square, [B, ...]
        d = np.abs(s.pos[:, None] - centres.reshape(len(s.pos), -1, 2)) - half
        return np.hypot(*np.maximum(d, 0).transpose(2, 0, 1)).min(-1)
    lava_centres = (p_np.lava[:, :2] + p_np.lava[:, 2:]) / 2
    lava_d = np.abs(s.pos[:, None] - lava_centres) - (p_np.lava[:, 2:] - p_np.lava[:, :2]) / 2
    assert gap(s.keys, C.KEY_HALF).min() > C.RADIUS and gap(s.goal, C.GOAL_HALF).min() > C.RADIUS
    assert np.hypot(*np.maximum(lava_d, 0).transpose(2, 0, 1)).min() > C.RADIUS
    again = jax.vmap(env.reset, (0, None))(keys, p)[1]
    assert jax.tree.all(jax.tree.map(lambda a, b: bool((a == np.asarray(b)).all()), s, again))
    assert len({tuple(k) for k in s.keys[:, 0]}) == 256
    assert make()[0] == env and make("depth")[0] != env  # equal options share compiles


def test_depth_scan_matches_analytic_wall_distances():
    env, p = make("depth", width=33)  # odd: the centre ray lies along the heading
    for pos, heading in (((1.5, 0.6), -np.pi / 4), ((1.5, 0.6), DOWN), ((2.2, 1.0), -0.3)):
        depth, hit = jax.jit(env.depth_scan)(put(pos, heading), p)
        expected = [wall_distance(*pos, heading + o) for o in env.camera.offsets]
        np.testing.assert_allclose(depth, expected, rtol=1e-5)
        assert (np.asarray(hit) == C.WALL).all()
    depth, _ = jax.jit(env.depth_scan)(put((1.5, 0.6), DOWN), p)
    assert abs(float(depth[16]) - 0.6) < 1e-6
    # a key straight ahead: its near face, 2.0 - 0.075 - 1.5 m away; the lava 1.45 - 1.0 m away
    depth, hit = jax.jit(env.depth_scan)(put((1.5, 0.6), 0.0, keys=((2.0, 0.6), AWAY[1])), p)
    assert abs(float(depth[16]) - 0.425) < 1e-5 and int(hit[16]) == C.KEY
    depth, hit = jax.jit(env.depth_scan)(put((1.5, 1.0), UP), p)
    assert abs(float(depth[16]) - 0.45) < 1e-5 and int(hit[16]) == C.LAVA


def test_camera_matches_the_analytic_image_of_a_wall(tb):
    """Facing the bottom wall 1.2 m away: each pixel sees the wall, the floor or the sky, at
    the horizontal distance a pinhole camera gives, shaded by that distance."""
    env, p = tb
    image = np.asarray(R.ego_frame(env, put((1.5, 1.2), DOWN), p)).astype(int)
    t_wall = 1.2 / np.cos(env.camera.offsets)[None, :]  # [1, W]
    z = C.EYE_HEIGHT + env.camera.slope * t_wall  # [H, W]: height where a ray meets the wall
    floor_t = -C.EYE_HEIGHT / np.minimum(env.camera.slope, -1e-9)  # used where z < 0
    wall_h = C.CLASS_HEIGHTS[C.WALL]
    t = np.where(z < 0, floor_t, t_wall)
    colour = np.where((z < 0)[..., None], C.FLOOR_COLOUR, C.CLASS_COLOURS[C.WALL])
    expected = np.round(colour / (1 + C.FALLOFF * t)[..., None])
    expected = np.where((z > wall_h)[..., None], C.SKY_COLOUR, expected)
    assert ((z < 0).any() and (z > wall_h).any()
            and ((z >= 0) & (z <= wall_h)).any())  # all three kinds of pixel present
    np.testing.assert_allclose(image, expected, atol=1)


def test_camera_sees_a_key_ahead_in_its_lower_centre(tb):
    env, p = tb
    image = np.asarray(R.ego_frame(env, put((1.5, 0.6), 0.0, keys=((1.9, 0.6), AWAY[1])), p))
    yellow = (image[..., 0] > 150) & (image[..., 1] > 120) & (image[..., 2] < 60)
    rows, cols = np.nonzero(yellow)
    assert len(rows) and rows.min() >= 8 and set(cols) <= set(range(12, 20))
    assert {15, 16} <= set(cols)


# ---------------------------------------------------------------- motion

def test_walls_stop_motion_within_a_sub_step_of_contact(tb, step_env):
    s = run(tb, step_env, put((2.75, 0.5), 0.0), *[FORWARD] * 5)[1]
    far = C.ARENA - C.RADIUS  # the robot's centre touching the right wall
    assert far - C.STEP / C.SUBSTEPS - EPS <= float(s.pos[0]) <= far + EPS
    assert float(s.pos[1]) == pytest.approx(0.5)
    s = run(tb, step_env, put((0.25, 0.5), 0.0), *[BACKWARD] * 5)[1]
    assert C.RADIUS - EPS <= float(s.pos[0]) <= C.RADIUS + C.STEP / C.SUBSTEPS + EPS
    turned = run(tb, step_env, put((1.5, 0.5), 0.0), LEFT, LEFT, RIGHT, LEFT)[1]
    assert float(turned.heading) == pytest.approx(2 * C.TURN)
    assert np.allclose(turned.pos, [1.5, 0.5])  # turning never moves


def test_blocks_stop_motion_but_a_held_key_does_not(tb, step_env):
    goal = (1.6, 0.5)  # near face at x = 1.45
    s = run(tb, step_env, put((1.0, 0.5), 0.0, goal=goal), *[FORWARD] * 8)[1]
    assert 1.45 - C.RADIUS - C.STEP / C.SUBSTEPS - EPS <= float(s.pos[0]) <= 1.45 - C.RADIUS + EPS
    key_ahead = ((1.4, 0.5), AWAY[1])  # near face at x = 1.325
    s = run(tb, step_env, put((1.0, 0.5), 0.0, keys=key_ahead), *[FORWARD] * 6)[1]
    assert float(s.pos[0]) <= 1.325 - C.RADIUS + EPS
    s = run(tb, step_env, put((1.0, 0.5), 0.0, keys=key_ahead, carry=1), *[FORWARD] * 6)[1]
    assert float(s.pos[0]) == pytest.approx(1.6, abs=1e-5)


def test_random_walks_never_overlap_walls_or_blocks(tb):
    env, p = tb

    def walk(key):
        k_reset, k_act = jax.random.split(key)
        s = env.reset(k_reset, p)[1]
        actions = jax.random.randint(k_act, (300,), 0, 4)  # motion only

        def body(s, a):
            s = env.step_env(key, s, a, p)[1]
            boxes, active = C.solids(s)
            gap = jnp.where(active, G.box_distance(s.pos, boxes), jnp.inf).min()
            return s, (gap, s.pos)

        return jax.lax.scan(body, s, actions)[1]

    gaps, pos = jax.jit(jax.vmap(walk))(jax.random.split(jax.random.key(5), 32))
    assert float(gaps.min()) >= C.RADIUS - 1e-5
    assert float(pos.min()) >= C.RADIUS - 1e-6 and float(pos.max()) <= C.ARENA - C.RADIUS + 1e-6


# ---------------------------------------------------------------- pick-up, drop, predicates

@pytest.mark.parametrize("offset, bearing, picked", [
    (0.3, 0.0, True),                # 0.125 m from the rim: in reach
    (0.34, 0.0, False),              # 0.165 m: out of reach
    (0.3, np.pi, False),             # behind
    (0.3, np.radians(25), True),     # inside the pi / 6 cone
    (0.3, np.radians(40), False),    # outside it
])
def test_pickup_only_within_reach_and_in_front(tb, step_env, offset, bearing, picked):
    key = (1.5 + offset * np.cos(bearing), 0.6 + offset * np.sin(bearing))
    s = run(tb, step_env, put((1.5, 0.6), 0.0, keys=(key, AWAY[1])), PICKUP)[1]
    assert int(s.carry) == (1 if picked else 0)
    assert label(tb, s, "key1") == picked and not label(tb, s, "key2")


def test_pickup_takes_the_nearest_key_and_only_with_free_hands(tb, step_env):
    both = ((1.8, 0.52), (1.72, 0.7))  # rims 0.125 m and 0.047 m away, both in the cone
    s = run(tb, step_env, put((1.5, 0.6), 0.0, keys=both), PICKUP)[1]
    assert int(s.carry) == 2 and label(tb, s, "key2")
    s = run(tb, step_env, put((1.5, 0.6), 0.0, keys=both, carry=2), PICKUP)[1]
    assert int(s.carry) == 2  # hands full: key 1 stays


def test_drop_puts_the_key_in_front_where_it_can_be_picked_again(tb, step_env):
    s = run(tb, step_env, put((1.5, 0.6), UP, carry=1), DROP)[1]
    assert int(s.carry) == 0
    np.testing.assert_allclose(s.keys[0], [1.5, 0.6 + C.DROP_DISTANCE], atol=1e-6)
    assert int(run(tb, step_env, s, PICKUP)[1].carry) == 1
    facing_wall = run(tb, step_env, put((1.5, 0.15), DOWN, carry=1), DROP)[1]
    assert int(facing_wall.carry) == 1
    onto_lava = run(tb, step_env, put((1.5, 1.25), UP, carry=1), DROP)[1]
    assert int(onto_lava.carry) == 1
    onto_goal = run(tb, step_env, put((1.5, 0.6), 0.0, goal=(1.85, 0.6), carry=2), DROP)[1]
    assert int(onto_goal.carry) == 2


def test_goal_holds_in_reach_and_facing_the_goal_block(tb):
    goal = (1.9, 0.6)  # near face at x = 1.75
    assert label(tb, put((1.55, 0.6), 0.0, goal=goal), "goal")
    assert not label(tb, put((1.55, 0.6), UP, goal=goal), "goal")      # turned away
    assert not label(tb, put((1.4, 0.6), 0.0, goal=goal), "goal")      # 0.25 m from the rim


def test_lava_ends_the_episode_and_step_resets(tb, step_env):
    env, p = tb
    s = put((1.5, 1.3), UP)
    assert not label(tb, s, "lava")
    _, after, reward, terminated, info = step_env(jax.random.key(0), s, FORWARD, p)
    assert bool(terminated) and float(reward) == 0 and bool(info["labels"][3])
    np.testing.assert_allclose(after.pos, [1.5, 1.4], atol=1e-6)  # lava does not stop motion
    obs, reset, _, terminated, truncated, info = env.step(jax.random.key(1), s, FORWARD, p)
    assert bool(terminated) and not bool(truncated) and bool(info["labels"][3])
    assert int(reset.time) == 0 and not label(tb, reset, "lava")


def test_time_limit_truncates(tb):
    env, p = tb
    p = p.replace(max_steps_in_episode=3)
    s = put((1.5, 0.6), 0.0)
    flags = []
    for t in range(3):
        _, s, _, terminated, truncated, _ = env.step(jax.random.key(t), s, LEFT, p)
        flags.append((bool(terminated), bool(truncated)))
    assert flags == [(False, False), (False, False), (False, True)] and int(s.time) == 0


# ---------------------------------------------------------------- batching

def test_jit_and_vmap_agree_with_the_unbatched_step(tb, step_env, resets):
    env, p = tb
    states = jax.tree.map(lambda x: np.asarray(x[:6]), resets[1][1])
    # move every robot next to its key 1, facing it, so pick-up happens in the batch too
    states = states.replace(pos=states.keys[:, 0] + np.float32([0.28, 0.0]),
                            heading=np.full(6, np.pi, np.float32))
    batched = jax.jit(jax.vmap(env.step_env, (0, 0, 0, None)))
    rng = np.random.default_rng(0)
    row = lambda tree, i: jax.tree.map(lambda x: x[i], tree)
    for t in range(4):
        actions = rng.integers(0, 6, 6).astype(np.int32) if t else np.full(6, PICKUP, np.int32)
        step_keys = np.asarray(jax.random.split(jax.random.PRNGKey(t), 6))
        out = jax.tree.map(np.asarray, batched(step_keys, states, actions, p))
        for i in range(6):
            one = step_env(step_keys[i], row(states, i), actions[i], p)
            assert jax.tree.all(jax.tree.map(
                lambda a, b: np.allclose(a, b, atol=1 if a.dtype == np.uint8 else 1e-5),
                jax.tree.map(np.asarray, one), row(out, i)))
        states = out[1]
        if t == 0:
            assert (states.carry == 1).all()


# ---------------------------------------------------------------- domain, rendering, CLI

def test_domain_features_and_default_spec():
    d = make_domain("turtlebot")
    compiled = compile_spec(d.spec, d.predicates)
    assert d.predicates == ("key1", "key2", "goal", "lava") and d.num_actions == 6
    assert len(compiled.graph.edges) == 4 and compiled.graph.num_nodes == 4
    obs, _ = d.reset(jax.random.key(0))
    grid, extra = d.features(obs)
    assert grid.shape == (16, 32, 3) and grid.dtype == jnp.float32
    assert 0 <= float(grid.min()) and float(grid.max()) <= 1 and extra.tolist() == [1, 0, 0]
    scan = make_domain("turtlebot", observation="depth", inventory=False)
    grid, extra = scan.features(scan.reset(jax.random.key(0))[0])
    assert grid.shape == (1, 32, 5) and extra.shape == (0,)
    assert 0 < float(grid[..., 0].min()) and float(grid[..., 0].max()) <= 1


def test_rendering_and_command_line(tb, tmp_path):
    env, p = tb
    s = put((1.5, 0.6), UP, carry=1)
    top = R.top_down(env, s, p, scale=50)
    assert top.shape == (160, 160, 3) and top.dtype == np.uint8
    text = R.render_text(env, s, p)
    arena = "".join(text.split("\n")[:-1])
    assert "↑" in arena and "~" in arena and "2" in arena and "1" not in arena  # key 1 held
    assert text.endswith("holding key 1")
    paths = [tmp_path / n for n in ("top.png", "ego.png", "walk.gif")]
    main(["--render", str(paths[0]), "--ego", str(paths[1]), "--gif", str(paths[2]),
          "--steps", "3", "--scale", "40"])
    assert all(q.stat().st_size > 0 for q in paths)
    out = io.StringIO()
    play(env, p, jax.random.key(0), io.StringIO("wax\nq\n"), out, colour=True)
    log = out.getvalue()
    assert "> forward" in log and "> left" in log and "unknown key 'x'" in log
    assert "labels: key1=0 key2=0 goal=0 lava=0" in log and "\x1b[38;2;" in log
