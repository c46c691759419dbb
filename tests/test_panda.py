"""Panda push (envs/panda): the model in MuJoCo and MJX, one jitted MJX step, the IK controller,
predicates, determinism, the domain registration.

MJX on a CPU compiles slowly (one control step: ~55 s here with LLVM's expensive passes off, ~95 s
without), so the default suite compiles that step once (module fixture) and every MJX check
shares it; the IK accuracy test drives plain MuJoCo (C) physics through the same controller
function the MJX env calls (``core.control``), and the MJX step is checked against that C
physics. Episode-length MJX runs are marked slow.
"""

import os
import subprocess
import sys

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
pytest.importorskip("mujoco.mjx")

import jax
import jax.numpy as jnp
from lsts_jax.envs.panda import layout
from lsts_jax.envs.panda.core import (
    ACHIEVED_GOAL,
    DESIRED_GOAL,
    OBS,
    OBS_DIM,
    EEFrame,
    PandaPush,
    goal_distance,
)
from lsts_jax.envs.panda.cphysics import controller as c_controller
from lsts_jax.envs.panda.cphysics import data_at as c_data
from lsts_jax.envs.panda.cphysics import frame as c_frame
from lsts_jax.envs.panda.cphysics import step as c_step
from xla import optimised

# Compile the one MJX step with LLVM's expensive passes off: half the compile time on a CPU,
# the same run time (measured for docs/PANDA.md).
FAST_COMPILE = {"xla_llvm_disable_expensive_passes": True}


@pytest.fixture(scope="module", autouse=True)
def optimised_xla():
    """MJX's solver loop runs for seconds a step when unoptimised, longer than the optimiser
    takes (the suite turns it off: tests/xla.py)."""
    with optimised():
        yield


@pytest.fixture(scope="module")
def env():
    return PandaPush()


@pytest.fixture(scope="module")
def reset(env):
    return jax.jit(env.reset_env)


@pytest.fixture(scope="module")
def step(env, reset):
    """The jitted MJX control step (one compile for the module)."""
    key = jax.random.key(0)
    _, state = reset(key, env.default_params)
    return jax.jit(env.step_env).lower(key, state, jnp.zeros(4), env.default_params).compile(
        compiler_options=FAST_COMPILE)


# -- the model -------------------------------------------------------------------------------

def test_model_compiles_in_mujoco_with_explicit_contacts_only(env):
    m = env.mj_model
    assert (m.nq, m.nv, m.nu) == (23, 21, 9)
    assert not m.geom_contype.any() and not m.geom_conaffinity.any()  # no implicit contacts
    names = {(m.geom(int(a)).name, m.geom(int(b)).name) for a, b in zip(m.pair_geom1, m.pair_geom2)}
    for cube in ("cube1", "cube2"):
        assert ("table", cube) in names
        assert {("finger_left", cube), ("finger_right", cube), ("palm", cube)} <= names
    assert {("cube1", "cube2"), ("table", "finger_left"), ("table", "finger_right")} <= names
    assert all(m.body_gravcomp[m.body(f"link{i}").id] == 1 for i in range(1, 8))


def test_model_puts_into_mjx(env):
    from mujoco import mjx

    assert env.mjx_model.nv == env.mj_model.nv
    assert mjx.make_data(env.mjx_model).qpos.shape == (env.mj_model.nq,)


def test_home_frame_matches_mujoco(env):
    lay = env.layout
    frame = c_frame(env, c_data(env, lay.home_qpos))
    np.testing.assert_allclose(lay.home_pos, frame.pos)
    np.testing.assert_allclose(lay.home_jacp, frame.jacp)
    # Fingers point down (site z axis along -z) at a reachable height over the table.
    np.testing.assert_allclose(lay.home_rot[:, 2], [0, 0, -1], atol=1e-6)
    assert 0.1 < lay.home_pos[2] < 0.5


@pytest.mark.parametrize("start", ["low", "push"])
def test_a_start_is_home_lowered_to_its_height(env, start):
    """The `low` and `push` keyframes hold home's end-effector x, y and orientation at their
    STARTS heights, and their frames are C MuJoCo's there; a start that is not a keyframe is
    one sentence."""
    from lsts_jax.envs.panda.layout import STARTS

    lowered = PandaPush(start=start)
    lay, home = lowered.layout, env.layout
    frame = c_frame(lowered, c_data(lowered, lay.home_qpos))
    np.testing.assert_allclose(lay.home_pos, frame.pos)
    np.testing.assert_allclose(lay.home_jacp, frame.jacp)
    np.testing.assert_allclose(lay.home_pos[:2], home.home_pos[:2], atol=2e-3)
    np.testing.assert_allclose(lay.home_rot, home.home_rot, atol=2e-3)
    assert abs(lay.home_pos[2] - STARTS[start]) < 5e-3
    assert abs(home.home_pos[2] - STARTS["home"]) < 5e-3
    np.testing.assert_array_equal(lay.home_qpos[lay.cube_qpos], home.home_qpos[home.cube_qpos])
    assert lowered != env and lowered == PandaPush(start=start)  # part of the compile key
    with pytest.raises(ValueError, match="start must be one of home, low, push, got 'mid'"):
        PandaPush(start="mid")


# -- reset -----------------------------------------------------------------------------------

def test_reset_layouts(env, reset):
    keys = jax.random.split(jax.random.key(1), 64)
    obs, state = jax.vmap(reset, (0, None))(keys, env.default_params)
    assert obs.shape == (64, OBS_DIM) and obs.dtype == jnp.float32
    cubes, goals = np.asarray(obs[:, ACHIEVED_GOAL]), np.asarray(obs[:, DESIRED_GOAL])
    points = np.concatenate([cubes, goals], 1).reshape(64, 4, 3)
    gaps = np.linalg.norm(points[:, :, None] - points[:, None], axis=-1) + np.eye(4)
    assert (gaps >= layout.MIN_GAP - 1e-6).all()
    xy = points[..., :2]
    assert ((xy >= layout.REGION_LOW - 1e-6) & (xy <= layout.REGION_HIGH + 1e-6)).all()
    np.testing.assert_allclose(points[..., 2], layout.CUBE_HALF)
    assert not np.asarray(jax.vmap(env.labels)(state)).any()  # nothing holds at a reset
    obs2, _ = jax.vmap(reset, (0, None))(keys, env.default_params)
    np.testing.assert_array_equal(obs, obs2)


def test_a_reset_at_pushing_height_keeps_the_cubes_clear_of_the_fingers(env):
    """At the `push` start the cubes are drawn at least CLEARANCE (x, y) from the end effector
    and still pairwise apart; above it (home, low) the rule rejects nothing, and a layout is
    the first valid one of the key's own first LAYOUT_TRIES candidates whenever there is one."""
    keys = jax.random.split(jax.random.key(3), 512)

    def draw(e):
        return [np.asarray(a) for a in jax.vmap(
            lambda k: layout.draw_layout(k, e.layout.home_pos[:2], e.clearance))(keys)]

    push, low = PandaPush(start="push"), PandaPush(start="low")
    assert push.clearance == layout.CLEARANCE and env.clearance == low.clearance == 0.0
    cubes, goals = draw(push)
    ee_xy = push.layout.home_pos[:2]
    assert (np.linalg.norm(cubes - ee_xy, axis=-1) >= layout.CLEARANCE).all()
    points = np.concatenate([cubes, goals], 1)
    gaps = np.linalg.norm(points[:, :, None] - points[:, None], axis=-1) + np.eye(4)
    assert (gaps >= layout.MIN_GAP - 1e-6).all()
    home_cubes, home_goals = draw(env)
    assert (np.linalg.norm(home_cubes - ee_xy, axis=-1) < layout.CLEARANCE).any()  # the rule's use
    first = np.asarray(jax.vmap(lambda k: jax.random.uniform(
        k, (layout.LAYOUT_TRIES, 4, 2), minval=layout.REGION_LOW, maxval=layout.REGION_HIGH))(keys))
    gaps = np.linalg.norm(first[:, :, :, None] - first[:, :, None], axis=-1) + np.eye(4)
    valid = (gaps >= layout.MIN_GAP).all((2, 3))
    assert valid.any(1).all()
    chosen = first[np.arange(len(keys)), valid.argmax(1)]
    np.testing.assert_array_equal(np.concatenate([home_cubes, home_goals], 1), chosen)


def test_a_blocked_gripper_stays_closed_whatever_the_command(env):
    """gripper="closed": the reset closes the fingers and an open command (a[3] <= 0) leaves
    them closed, in C physics through the env's controller; with the default rule the same
    command opens them. Another rule is one sentence, and the rule is part of the compile key."""
    blocked = PandaPush(start="push", gripper="closed")
    _, state = blocked.reset_env(jax.random.key(0), blocked.default_params)
    fingers = blocked.layout.finger_qpos
    np.testing.assert_array_equal(np.asarray(state.qpos)[fingers], 0.0)
    for rule, closed in ((blocked, True), (PandaPush(start="push"), False)):
        data = c_data(rule, np.asarray(state.qpos, np.float64))
        for _ in range(10):
            c_step(rule, data, np.array([0.0, 0.0, 0.0, -1.0]))
        opening = data.qpos[fingers].sum()
        assert (opening < 2e-3) if closed else (opening > 0.5 * 2 * rule.layout.finger_open)
    assert blocked != PandaPush(start="push") and blocked == PandaPush(start="push",
                                                                       gripper="closed")
    with pytest.raises(ValueError, match="gripper must be one of action, closed, got 'ajar'"):
        PandaPush(gripper="ajar")


def test_open_fingers_rarely_push_a_cube():
    """The scripted pusher in C physics from the push start (benchmarks/panda_gripper.py's
    check, 8 layouts): with its own closing command cube 1 reaches its goal in at least 7, with
    the fingers held open in at most 1 (measured: 7 and 0); gripper="closed" ignores the open
    command and pushes exactly as the closing command does."""
    from lsts_jax.envs.panda.cphysics import scripted_push

    free, blocked = PandaPush(start="push"), PandaPush(start="push", gripper="closed")
    keys = [jax.random.key(seed) for seed in range(8)]
    def opened(t, action):
        return np.concatenate([action[:3], [-1.0]])

    closing = [scripted_push(free, k) for k in keys]
    assert sum(t is not None for t in closing) >= 7, closing
    assert sum(scripted_push(free, k, perturb=opened) is not None for k in keys) <= 1
    assert [scripted_push(blocked, k, perturb=opened) for k in keys] == closing


def test_exploration_noise_spoils_most_scripted_pushes():
    """benchmarks/panda_noise_ceiling.py's claim on its `--layouts 8` layouts: the scripted pusher
    with the gripper blocked reaches cube 1's goal within a sub-task's 50 control steps in
    at least 7 without noise, and in at most 5 through HER's own exploration (random_eps 0.3,
    noise_eps 0.2; measured 8 and 3): why the exploring window stays below eta on the arm."""
    import functools

    from benchmarks.panda_noise_ceiling import _explored
    from benchmarks.scripted_pusher import push_row

    env = PandaPush(start="push", gripper="closed")
    layouts = jax.random.split(jax.random.key(0), 8)
    noise = jax.random.split(jax.random.key(1), 8)
    clean = push_row(env, layouts, 50, [None] * 8)
    explored = push_row(env, layouts, 50, [functools.partial(_explored, 0.3, 0.2, k)
                                           for k in noise])
    assert clean["reached"] >= 7 and explored["reached"] <= 5, (clean, explored)



def test_the_scripted_pusher_walks_the_helper_spec_when_told_which_cube(tmp_path):
    """benchmarks/panda_chain_segments.py on its `--layouts 8` layouts: told to push cube 2
    once `p1` holds (as the sub-tasks' policies would), the scripted pusher reaches every
    segment of `near1 ; p1 ; near2 ; p2` in all 8 within 50 control steps each (measured: medians
    6, 16, 6, 10 steps), so the arm's second push is no harder than its first for a good
    policy; its own rule (cube 1 until well inside the goal radius) reaches `near2` in only 4,
    pushing cube 1 on past its goal."""
    import json

    from benchmarks.panda_chain_segments import episode, main
    from lsts_jax.envs.panda.cphysics import cube_positions, scripted_steps

    rows, summary = main(["--layouts", "8", "--out", str(tmp_path / "segments.json")])
    assert [(r["segment"], r["reached"], r["within_allocation"]) for r in rows] == [
        (s, 8, 8) for s in ("near1", "p1", "near2", "p2")]
    saved = json.loads((tmp_path / "segments.json").read_text())
    assert saved["summary"] == summary and len(saved["episodes"]) == 8
    env = PandaPush(start="push", gripper="closed")
    key = jax.random.split(jax.random.key(0), 8)[5]
    assert episode(env, key, 300)["lengths"]["p2"] is not None
    own = [np.linalg.norm(cube_positions(env, d)[0] - g[0]) for d, g in
           scripted_steps(env, key, 60)]
    assert min(own) < 0.05 < own[-1]     # its own rule: cube 1 reached, then pushed past


# -- the jitted MJX step ---------------------------------------------------------------------

def test_one_jitted_step(env, reset, step):
    key = jax.random.key(2)
    _, state = reset(key, env.default_params)
    obs, new, reward, terminated, info = step(key, state, jnp.array([0.0, 0.0, -1.0, 1.0]),
                                              env.default_params)
    assert obs.shape == (OBS_DIM,) and bool(jnp.isfinite(obs).all())
    assert int(new.time) == 1 and float(reward) == 0.0 and not bool(terminated)
    np.testing.assert_array_equal(info["labels"], env.labels(new))
    assert float(obs[OBS["ee_pos"]][2]) < float(env.layout.home_pos[2])  # moved down
    np.testing.assert_allclose(obs[OBS["gripper"]], 0.0, atol=5e-3)  # closed in 40 ms


def test_step_is_deterministic(env, reset, step):
    key = jax.random.key(3)
    _, state = reset(key, env.default_params)
    action = jnp.array([0.5, -0.3, -0.2, -1.0])
    first = step(key, state, action, env.default_params)
    again = step(jax.random.key(4), state, action, env.default_params)  # the key is unused
    for a, b in zip(jax.tree.leaves(first[:2]), jax.tree.leaves(again[:2])):
        np.testing.assert_array_equal(a, b)


def test_step_matches_mujoco_and_keeps_its_frame(env, reset, step):
    """The MJX step against C physics under the same controller; the state's end-effector
    frame against C forward kinematics at the state's qpos."""
    key = jax.random.key(5)
    _, state = reset(key, env.default_params)
    action = jnp.array([0.6, 0.4, -0.5, 1.0])
    _, new, _, _, _ = step(key, state, action, env.default_params)
    data = c_data(env, np.asarray(state.qpos, np.float64))
    c_step(env, data, action)
    arm = env.layout.arm_qpos
    np.testing.assert_allclose(new.qpos[arm], data.qpos[arm], atol=2e-3)
    frame = c_frame(env, c_data(env, np.asarray(new.qpos, np.float64)))
    for got, want in zip(jax.tree.leaves(new.ee), jax.tree.leaves(frame)):
        np.testing.assert_allclose(got, want, atol=1e-4)


# -- the IK controller -----------------------------------------------------------------------

def test_ik_reaches_random_targets_within_1cm(env):
    """Drive the end effector to 10 random targets across the workspace (each from where the
    last one ended) with actions pointing at the target; each must be reached within 40
    control steps and held, 5 more steps, within 1 cm."""
    rng = np.random.default_rng(0)
    data = c_data(env, env.layout.home_qpos)
    site = env.layout.ee_site
    for target in rng.uniform([0.3, -0.3, 0.03], [0.7, 0.3, 0.3], (10, 3)):
        for _ in range(40):
            if np.linalg.norm(target - data.site_xpos[site]) < 0.01:
                break
            c_step(env, data, np.r_[(target - data.site_xpos[site]) / 0.05, 1.0])
        miss = np.linalg.norm(target - data.site_xpos[site])
        assert miss < 0.01, f"did not reach {target}: {miss:.4f} m away"
        for _ in range(5):
            c_step(env, data, np.r_[(target - data.site_xpos[site]) / 0.05, 1.0])
        assert np.linalg.norm(target - data.site_xpos[site]) < 0.01
    # The held orientation survives the tour: fingers still point down.
    assert data.site_xmat[site].reshape(3, 3)[2, 2] < -0.99


def test_displacement_is_clipped_to_5cm_and_workspace(env):
    lay = env.layout
    frame = EEFrame(*(jnp.asarray(a) for a in (lay.home_pos, lay.home_rot, lay.home_jacp,
                                               lay.home_jacr)))
    qpos = jnp.asarray(lay.home_qpos)
    ctl = c_controller(env)
    small = ctl(qpos, frame, jnp.array([0.0, 0.0, -0.5, 1.0]))
    large = ctl(qpos, frame, jnp.array([0.0, 0.0, -9.0, 1.0]))
    unit = ctl(qpos, frame, jnp.array([0.0, 0.0, -1.0, 1.0]))
    np.testing.assert_allclose(large, unit, atol=1e-6)  # norm shrunk to 5 cm
    assert not np.allclose(small, unit)
    low = frame.replace(pos=frame.pos.at[2].set(layout.WORKSPACE_LOW[2]))
    at_floor = ctl(qpos, low, jnp.array([0.0, 0.0, -1.0, 1.0]))
    np.testing.assert_allclose(at_floor[:7], qpos[lay.arm_qpos], atol=1e-6)  # already clipped
    opened = ctl(qpos, frame, jnp.zeros(4))
    assert float(small[7]) == 0.0 and float(opened[7]) == pytest.approx(lay.finger_open)


# -- predicates ------------------------------------------------------------------------------

def _placed(env, reset, cubes, goals):
    """A reset state with the cubes and goals moved (arm at home, frame consistent)."""
    _, state = reset(jax.random.key(0), env.default_params)
    lay = env.layout
    qpos = state.qpos.at[lay.cube_qpos[:, :3]].set(jnp.asarray(cubes, jnp.float32))
    return state.replace(qpos=qpos, goals=jnp.asarray(goals, jnp.float32))


def test_predicates_on_constructed_states(env, reset):
    ee = np.asarray(env.layout.home_pos)
    x = np.array([1.0, 0.0, 0.0])
    # Cube 1 4 cm from its goal, cube 2 6 cm; the end effector exactly at cube 1's pushing
    # spot (5 cm behind it, away from its goal) and far from cube 2's.
    cube1, goal1 = ee + 0.05 * x, ee + 0.09 * x
    cube2, goal2 = ee + [0.0, 0.3, 0.0], ee + [0.06, 0.3, 0.0]
    state = _placed(env, reset, [cube1, cube2], [goal1, goal2])
    assert np.asarray(env.labels(state)).tolist() == [True, False, True, False]
    np.testing.assert_allclose(env.label_values(state),
                               [0.01, -0.01, 0.05, 0.05 - np.hypot(0.05, 0.3)], atol=1e-5)
    # Behind is relative to the push direction: the same spot with the goal on the other side
    # is in front of the cube, 10 cm from the new pushing spot.
    state = _placed(env, reset, [cube1, cube2], [ee, goal2])
    assert not bool(env.labels(state)[2])
    np.testing.assert_allclose(env.label_values(state)[2], 0.05 - 0.10, atol=1e-5)


def test_goal_distance_matches_p_labels(env, reset):
    keys = jax.random.split(jax.random.key(7), 64)  # the batch of test_reset_layouts: no recompile
    obs, state = jax.vmap(reset, (0, None))(keys, env.default_params)
    d = goal_distance(obs[:, ACHIEVED_GOAL], obs[:, DESIRED_GOAL])
    values = jax.vmap(env.label_values)(state)
    np.testing.assert_allclose(values[:, :2], layout.GOAL_RADIUS - d, atol=1e-6)


# -- the domain ------------------------------------------------------------------------------

def test_registry_imports_without_mujoco():
    """The domain registry lists `panda` while mujoco cannot be imported at all."""
    code = ("import sys; sys.modules['mujoco'] = None\n"
            "from lsts_jax.domain import domain_names\n"
            "assert 'panda' in domain_names(), domain_names()\n")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_panda_domain(env):
    """The domain's defaults are the settings the arm learns under (the push start, the
    gripper blocked closed, the pushing spots); the paper's arm is three options away."""
    from lsts_jax.domain import domain_settings, make_domain

    assert domain_settings("panda", {"spots": False}) == {
        "substeps": 8, "allocated": 50, "start": "push", "gripper": "closed", "spots": False}
    default = make_domain("panda")
    assert default.env == PandaPush(start="push", gripper="closed", spots=True)
    assert (default.notes["start"], default.notes["gripper"], default.notes["spots"]) == (
        "push", "closed", True)
    assert set(default.goals) == {"p1", "p2", "near1", "near2"}
    domain = make_domain("panda", start="home", gripper="action", spots=False)
    assert domain.env == env and domain.spec == "achieve p1 ; achieve p2"
    assert domain.predicates == ("p1", "p2", "near1", "near2") and domain.num_actions == 4
    assert domain.notes["allocated"] == 50 and domain.params.max_steps_in_episode == 100
    grid, extra = domain.features(jnp.arange(OBS_DIM, dtype=jnp.float32))
    assert grid.shape == (1, 1, OBS_DIM) and extra.shape == (0,)
    np.testing.assert_array_equal(grid.reshape(-1), jnp.arange(OBS_DIM))
    assert domain.continuous and set(domain.goals) == {"p1", "p2"}
    blocked = make_domain("panda", start="push", gripper="closed", spots=False)
    assert blocked.env.gripper == "closed" and blocked.notes["gripper"] == "closed"
    assert blocked.env.observation_dim == OBS_DIM


def test_goal_specs_are_the_p_labels(env, reset):
    """Hindsight relabelling's view of p1, p2 (Domain.goals), and with ``spots`` of near1 and
    near2, agrees with the labels."""
    from lsts_jax.domain import make_domain

    goals = make_domain("panda", start="home", gripper="action", spots=False).goals
    keys = jax.random.split(jax.random.key(7), 64)  # the batch of test_reset_layouts
    obs, state = jax.vmap(reset, (0, None))(keys, env.default_params)
    values = np.asarray(jax.vmap(env.label_values)(state))
    for i, name in enumerate(("p1", "p2")):
        g = goals[name]
        d = np.linalg.norm(np.asarray(g.achieved(obs) - obs[:, g.desired]), axis=-1)
        np.testing.assert_allclose(values[:, i], g.threshold - d, atol=1e-6)
    # with the spots in the observation (after the 25 floats, unchanged), near1 and near2
    # are goals too, the end effector against its spot: the same values
    spotted = make_domain("panda", start="home", gripper="action", spots=True)
    assert spotted.env.observation_dim == OBS_DIM + 6 and spotted.notes["spots"]
    obs6 = jax.vmap(spotted.env.get_obs)(state)
    np.testing.assert_array_equal(obs6[:, :OBS_DIM], obs)
    for i, name in enumerate(("p1", "p2", "near1", "near2")):
        g = spotted.goals[name]
        d = np.linalg.norm(np.asarray(g.achieved(obs6) - obs6[:, g.desired]), axis=-1)
        np.testing.assert_allclose(values[:, i], g.threshold - d, atol=1e-6)


# -- rendering -------------------------------------------------------------------------------

def test_render_frames_or_a_clear_message(tmp_path):
    """Frames of two home states, through MuJoCo's renderer in a fresh process (the GL backend
    is fixed at MuJoCo's first import); without a backend, the one-sentence message."""
    code = ("import jax, numpy as np, sys\n"
            "from lsts_jax.envs.panda import EEFrame, PandaState, make\n"
            "from lsts_jax.envs.panda.render import RenderUnavailable, render_frames, save_gif\n"
            "env, params = make()\n"
            "lay = env.layout  # two home states, built on the host (no compile)\n"
            "home = EEFrame(lay.home_pos, lay.home_rot, lay.home_jacp, lay.home_jacr)\n"
            "states = jax.tree.map(lambda x: np.stack([x, x]), PandaState(\n"
            "    time=0, qpos=lay.home_qpos, qvel=np.zeros(21), goals=np.full((2, 3), 0.5),\n"
            "    ee=home))\n"
            "try:\n"
            "    frames = render_frames(env, states, height=48, width=64)\n"
            "except RenderUnavailable as e:\n"
            "    print(e); sys.exit(3)\n"
            f"save_gif({str(tmp_path / 'x.gif')!r}, frames)\n"
            "print(len(frames), *frames[0].shape, frames[0].std())\n")
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "osmesa")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, env=env, check=False)
    if out.returncode == 3:
        # the last line: mujoco.mjx prints its own notes first (no mujoco_warp here)
        message = out.stdout.strip().splitlines()[-1]
        assert "no OpenGL backend" in message and message.endswith(".")
        pytest.skip(message)
    assert out.returncode == 0, out.stderr[-2000:]
    count, height, width, channels, std = out.stdout.split()[-5:]
    assert (int(count), int(height), int(width), int(channels)) == (2, 48, 64, 3)
    assert float(std) > 1.0 and (tmp_path / "x.gif").stat().st_size > 0


# -- slow: whole episodes in MJX -------------------------------------------------------------

@pytest.mark.slow
def test_scripted_pusher_solves_layouts(env, reset, step):
    """The hand-written pusher (evidence that the task is solvable through this controller):
    over 8 layouts, cube 1 reaches its goal in at least 7 and both cubes theirs in at least 5
    within 100 control steps (measured on a CPU: 8 and 6)."""
    from lsts_jax.envs.panda.scripted import scripted_action

    policy = jax.jit(scripted_action)
    first = both = 0
    for seed in range(8):
        obs, state = reset(jax.random.key(seed), env.default_params)
        seen = np.zeros(2, bool)
        for _ in range(100):
            obs, state, _, _, info = step(jax.random.key(0), state, policy(obs),
                                          env.default_params)
            labels = np.asarray(info["labels"])
            seen[0] |= labels[0]
            if labels[:2].all():
                seen[1] = True
                break
        first, both = first + seen[0], both + seen[1]
    assert first >= 7 and both >= 5, (first, both)
