"""Planar push (envs/planar_push, domain `planar_push`): Panda push's task with a point pusher.

The layout and predicate rules are Panda's own (envs/panda/layout.py, tested with the MJX env in
test_panda.py); here: the reset, the contact rule (a pushed cube moves along and touches, a
missed one stays, cubes never overlap), the displacement limit, labels and their values, and
the domain as the HER Student sees it.
"""

import json
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lsts_jax.domain import make_domain
from lsts_jax.domains.panda import PANDA_SPEC
from lsts_jax.envs.panda import layout
from lsts_jax.envs.planar_push import core as P

ENV, PARAMS = P.make()
STEP = jax.jit(lambda s, a: ENV.step_env(jax.random.PRNGKey(0), s, a, PARAMS))


def state(ee, cubes, goals):
    return P.PlanarState(time=jnp.int32(0), ee=jnp.asarray(ee, jnp.float32),
                         ee_vel=jnp.zeros(2), cubes=jnp.asarray(cubes, jnp.float32),
                         cube_vel=jnp.zeros((2, 2)), goals=jnp.asarray(goals, jnp.float32))


def resets(seed, env=ENV, params=PARAMS, n=256):
    """(obs, states) of n resets from PRNGKey(seed)'s split."""
    keys = jax.random.split(jax.random.PRNGKey(seed), n)
    return jax.vmap(lambda k: env.reset_env(k, params))(keys)


def run(s, action, steps):
    for _ in range(steps):
        _, s, _, _, _ = STEP(s, jnp.asarray(action, jnp.float32))
    return s


def test_reset_draws_panda_push_layouts():
    obs, s = resets(3)
    points = np.concatenate([np.asarray(s.cubes), np.asarray(s.goals)], 1)
    assert ((points >= layout.REGION_LOW - 1e-6) & (points <= layout.REGION_HIGH + 1e-6)).all()
    gaps = np.linalg.norm(points[:, :, None] - points[:, None], axis=-1) + np.eye(4)
    assert (gaps >= layout.MIN_GAP - 1e-6).all()
    clearance = np.linalg.norm(np.asarray(s.cubes) - P.START_XY, axis=-1)
    assert (clearance >= layout.CLEARANCE - 1e-6).all()
    np.testing.assert_allclose(np.asarray(s.ee), np.broadcast_to(P.START_XY, (256, 2)), atol=1e-6)
    # no cube at its goal (near_i may hold: the cube can start behind itself, as in Panda's push
    # start)
    assert not np.asarray(jax.vmap(lambda x: ENV.labels(x, PARAMS))(s))[:, :2].any()
    assert obs.shape == (256, P.OBS_DIM)
    np.testing.assert_array_equal(obs[:, P.ACHIEVED_GOAL], np.asarray(s.cubes).reshape(256, 4))
    np.testing.assert_array_equal(obs[:, P.DESIRED_GOAL], np.asarray(s.goals).reshape(256, 4))
    again, _ = resets(3)
    np.testing.assert_array_equal(obs, again)


def test_a_push_along_the_line_carries_the_cube_to_its_goal():
    """Pusher behind cube 1 on the line to its goal, full moves along it: the cube goes along,
    touching the pusher, and p1 holds within the 20 cm at 5 cm a step; cube 2 stays put."""
    s = state([0.45, 0.0], [[0.50, 0.0], [0.6, 0.15]], [[0.70, 0.0], [0.45, 0.15]])
    for step in range(1, 6):
        s = run(s, [1.0, 0.0], 1)
        ee, cubes = np.asarray(s.ee), np.asarray(s.cubes)
        np.testing.assert_allclose(np.linalg.norm(cubes[0] - ee),
                                   P.PUSHER_RADIUS + layout.CUBE_HALF, atol=1e-5)
        np.testing.assert_allclose(cubes[0, 1], 0.0, atol=1e-6)
        np.testing.assert_allclose(cubes[1], [0.6, 0.15], atol=1e-7)
    np.testing.assert_allclose(np.asarray(s.ee), [0.70, 0.0], atol=1e-6)
    labels = np.asarray(ENV.labels(s, PARAMS))
    assert labels[0] and not labels[1]
    np.testing.assert_allclose(np.asarray(s.cube_vel)[0], [1.25, 0.0], atol=1e-4)  # 5 cm / 40 ms


def test_a_miss_or_a_retreat_leaves_the_cubes_where_they_are():
    start = state([0.45, 0.0], [[0.50, 0.031], [0.5, -0.2]], [[0.7, 0.0], [0.7, -0.2]])
    missed = run(start, [1.0, 0.0], 3)       # passes 3.1 cm from the centre: over 1 + 2 cm
    np.testing.assert_array_equal(np.asarray(missed.cubes), np.asarray(start.cubes))
    grazed = run(start.replace(cubes=start.cubes.at[0, 1].set(0.02)), [1.0, 0.0], 3)
    assert 0.0 < np.abs(np.asarray(grazed.cubes)[0, 1] - 0.02).max()    # moved sideways
    away = run(start, [-1.0, 0.0], 3)
    np.testing.assert_array_equal(np.asarray(away.cubes), np.asarray(start.cubes))


def test_a_pushed_cube_pushes_the_other_and_they_never_overlap():
    s = state([0.40, 0.0], [[0.45, 0.0], [0.52, 0.0]], [[0.7, 0.3], [0.7, -0.3]])
    for _ in range(6):
        s = run(s, [1.0, 0.0], 1)
        cubes = np.asarray(s.cubes)
        assert np.linalg.norm(cubes[0] - cubes[1]) >= 2 * layout.CUBE_HALF - 1e-5
    assert np.asarray(s.cubes)[1, 0] > 0.6                # cube 2 went along


def test_moves_are_at_most_five_centimetres_and_stay_in_the_workspace():
    s = state([0.5, 0.0], [[0.7, 0.3], [0.7, -0.3]], [[0.45, 0.3], [0.45, -0.3]])
    moved = run(s, [1.0, 1.0], 1)
    np.testing.assert_allclose(np.linalg.norm(np.asarray(moved.ee) - [0.5, 0.0]),
                               layout.MAX_DISPLACEMENT, atol=1e-6)
    far = run(s, [-1.0, 0.0], 20)
    np.testing.assert_allclose(np.asarray(far.ee), [layout.WORKSPACE_LOW[0], 0.0], atol=1e-6)


def test_label_values_are_panda_s_definitions():
    """p_i: radius minus the cube's distance to its goal; near_i: the pusher within NEAR_RADIUS
    of the spot BEHIND the cube on the line from its goal."""
    s = state([0.45, 0.0], [[0.50, 0.0], [0.6, 0.1]], [[0.52, 0.0], [0.6, 0.3]])
    values = np.asarray(ENV.label_values(s, PARAMS))
    np.testing.assert_allclose(values[:2], [layout.GOAL_RADIUS - 0.02, layout.GOAL_RADIUS - 0.2],
                               atol=1e-6)
    np.testing.assert_allclose(values[2], layout.NEAR_RADIUS - 0.0, atol=1e-6)  # spot (0.45, 0)
    spot2 = np.array([0.6, 0.1 - layout.BEHIND])
    np.testing.assert_allclose(values[3], layout.NEAR_RADIUS - np.linalg.norm(spot2 - [0.45, 0.0]),
                               atol=1e-6)
    np.testing.assert_array_equal(np.asarray(ENV.labels(s, PARAMS)), values > 0)


def test_the_domain_relabels_cube_positions_like_panda():
    d = make_domain("planar_push")
    assert d.spec == PANDA_SPEC
    assert d.continuous and d.num_actions == 2 and d.notes["allocated"] == 50
    obs, _ = d.reset(jax.random.PRNGKey(0))
    for i, name in enumerate(("p1", "p2")):
        g = d.goals[name]
        np.testing.assert_array_equal(g.achieved(obs), obs[4 + 2 * i: 6 + 2 * i])
        np.testing.assert_array_equal(obs[g.desired], obs[12 + 2 * i: 14 + 2 * i])
        assert g.threshold == layout.GOAL_RADIUS
    with pytest.raises(TypeError):
        make_domain("planar_push", start="home")   # no arm, so no start keyframes


def test_spots_make_the_near_predicates_relabelable_goals():
    """With ``spots`` the observation ends with both pushing spots, ``near_i`` is a goal (the
    pusher against spot i) that agrees with the env's label on real states, and a relabelled
    goal i moves spot i to the new goal's line while the other spot stays."""
    d = make_domain("planar_push", spots=True)
    assert d.env.observation_dim == P.OBS_DIM + 4 == d.env.observation_space().shape[0]
    keys = jax.random.split(jax.random.PRNGKey(3), 512)
    obs, states = jax.vmap(d.reset)(keys)
    cubes, goals = np.asarray(states.cubes), np.asarray(states.goals)
    np.testing.assert_array_equal(obs[:, :P.OBS_DIM], jax.vmap(P.make()[0].get_obs)(states))
    np.testing.assert_allclose(obs[:, P.OBS_DIM:].reshape(-1, 2, 2),
                               layout.pushing_spots(cubes, goals), atol=1e-7)
    for i, name in enumerate(("near1", "near2")):
        # pushers scattered around spot i, so that both truth values occur
        g, spot = d.goals[name], obs[:, P.OBS_DIM + 2 * i:P.OBS_DIM + 2 * i + 2]
        ee = spot + jax.random.uniform(jax.random.PRNGKey(i), (512, 2), minval=-0.08,
                                       maxval=0.08)
        moved = states.replace(ee=ee)
        obs = jax.vmap(d.env.get_obs)(moved)
        labels = np.asarray(jax.vmap(d.env.labels)(moved))
        np.testing.assert_array_equal(g.achieved(obs), ee)
        held = np.linalg.norm(g.achieved(obs) - obs[:, g.desired], axis=-1) < g.threshold
        np.testing.assert_array_equal(held, labels[:, 2 + i])
        assert 0.1 < held.mean() < 0.9
        relabelled = g.substitute(obs, ee)
        np.testing.assert_array_equal(relabelled[:, g.desired], ee)
        np.testing.assert_array_equal(np.delete(relabelled, np.r_[g.desired], 1),
                                      np.delete(obs, np.r_[g.desired], 1))
    new_goal = jnp.broadcast_to(jnp.asarray([0.65, -0.15], jnp.float32), (512, 2))
    p1 = d.goals["p1"].substitute(obs, new_goal)
    np.testing.assert_array_equal(p1[:, d.goals["p1"].desired], new_goal)
    np.testing.assert_allclose(p1[:, P.OBS_DIM:P.OBS_DIM + 2],
                               layout.pushing_spots(cubes[:, 0], new_goal), atol=1e-7)
    np.testing.assert_array_equal(p1[:, P.OBS_DIM + 2:], obs[:, P.OBS_DIM + 2:])
    assert "near1" not in make_domain("planar_push").goals   # without spots: not a goal
    with pytest.raises(ValueError, match="spots must be true or false"):
        make_domain("planar_push", spots="maybe")


def test_a_run_with_spots_relabels_every_edge_of_the_helper_spec(tmp_path):
    """End to end from the command line: LSTS with the HER Student on the helper spec, with
    the spots in the observation HER relabels all four edges (near too), and the summary says
    so (a tiny run: it only has to run and report)."""
    args = ["--domain", "planar_push", "--domain-options", "spots=true", "--method", "lsts",
            "--spec", "achieve near1 ; achieve p1 ; achieve near2 ; achieve p2",
            "--trials", "1", "--budget", "2e3", "--num-envs", "2", "--her-hidden", "16",
            "--her-batches", "2", "--eval-episodes", "2", "--progress", "false",
            "--checkpoint-every", "0", "--out", str(tmp_path)]
    r = subprocess.run([sys.executable, "-m", "lsts_jax.run", *args], capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    settings = json.loads((tmp_path / "summary.json").read_text())["settings"]
    assert settings["domain_options"] == {"spots": True} and settings["student"] == "her"
    # every option with the value it ran with, the factory's defaults included
    assert settings["domain_settings"] == {"allocated": 50, "layout": "region", "spots": True}
    assert settings["relabelled"] == ["0->1", "1->2", "2->3", "3->4"]


def test_the_touch_layout_puts_cube_1_in_front_of_the_pusher():
    env, params = P.make(layout="touch")
    _, s = resets(4, env, params)
    cubes, goals = np.asarray(s.cubes), np.asarray(s.goals)
    front = cubes[:, 0] - P.START_XY
    np.testing.assert_allclose(np.linalg.norm(front, axis=-1), P.TOUCH_GAP, atol=1e-6)
    assert (front[:, 0] >= -1e-6).all()                           # into the region
    beyond = goals[:, 0] - cubes[:, 0]
    far = np.linalg.norm(beyond, axis=-1)
    assert ((far >= P.TOUCH_GOAL[0] - 1e-6) & (far <= P.TOUCH_GOAL[1] + 1e-6)).all()
    turn = np.arccos(np.clip(np.sum(beyond * front, -1) / (far * P.TOUCH_GAP), -1, 1))
    assert (turn <= P.TOUCH_TURN + 1e-4).all()
    _, region = resets(4)
    np.testing.assert_array_equal(cubes[:, 1], np.asarray(region.cubes)[:, 1])  # cube 2 as drawn
    moved = run(jax.tree.map(lambda x: x[0], s), np.asarray(front[0]) / P.TOUCH_GAP, 1)
    assert np.linalg.norm(np.asarray(moved.cubes)[0] - cubes[0, 0]) > 0.04  # one move pushes it
    with pytest.raises(ValueError, match="layout must be one of"):
        P.make(layout="corner")
