"""Gridworld engine: the NineRooms map, object mechanics, episode flags, batching, maps as
text, rendering and the command line. Most tests edit a NineRooms state in place and call the
one compiled ``step`` of a shared env, so the whole file compiles only a handful of times."""

import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from PIL import Image

from lsts_jax.envs.gridworld import GridWorld, MapError, from_map, make, parse_map
from lsts_jax.envs.gridworld import objects as O
from lsts_jax.envs.gridworld.objects import DROP, FORWARD, LEFT, PICKUP, RIGHT, TOGGLE
from lsts_jax.envs.gridworld.render import render_rgb, render_text, rollout, save_gif, save_png

RIGHTWARD, DOWN, LEFTWARD, UP = range(4)  # directions (RIGHT and LEFT are the turn actions)
YELLOW = O.COLOUR_CODES["yellow"]
labels = jax.jit(GridWorld.labels, static_argnums=0)  # envs compare by value: one compile


@pytest.fixture(scope="module")
def nine():
    return make("nine_rooms")


@pytest.fixture(scope="module")
def step_env(nine):
    """The compiled transition without auto-reset, shared by the tests that need it."""
    return jax.jit(nine[0].step_env)


def start(nine, x, y, d, carry=None):
    """A NineRooms start state moved to (x, y) facing d, optionally holding (obj, colour, name)."""
    env, params = nine
    _, s = env.reset(jax.random.key(0), params)
    s = s.replace(pos=jnp.array([x, y], jnp.int32), dir=jnp.int32(d))
    return s if carry is None else s.replace(carry=jnp.array(carry, jnp.uint8))


def act(nine, state, *actions):
    """Run actions through the auto-resetting ``step``; return the last step's six outputs."""
    env, params = nine
    for a in actions:
        out = env.step(jax.random.key(1), state, a, params)
        state = out[1]
    return out


def label(nine, state, name):
    env, params = nine
    return bool(labels(env, state, params)[env.predicate_names.index(name)])


def hard_key(nine):
    return (O.KEY, YELLOW, nine[0].names.index("hard_key") + 1)


def test_nine_rooms_is_the_released_map(nine):
    env, params = nine
    obs, s = env.reset(jax.random.key(0), params)
    expected = ["##########", "#K.D...G.#", "#..#.....#", "#.########", "#........#",
                "#.~~~~~~~#", "#........#", "#A.....K.#", "#........#", "##########"]
    legend = {"#": O.WALL, ".": O.EMPTY, "K": O.KEY, "D": O.DOOR, "G": O.GOAL, "~": O.LAVA,
              "A": O.AGENT}
    assert obs["image"].dtype == jnp.uint8 and obs["image"].shape == (10, 10, 3)
    assert np.array_equal(obs["image"][..., 0], [[legend[c] for c in r] for r in expected])
    assert obs["image"][1, 3].tolist() == [O.DOOR, YELLOW, O.LOCKED]
    assert obs["image"][1, 1, 1] == obs["image"][7, 7, 1] == YELLOW
    assert s.pos.tolist() == [1, 7] and params.max_steps_in_episode == 100
    assert env.predicate_names == ("hard_key", "easy_key", "door_open", "goal", "lava")
    assert env.actions == O.BASE_ACTIONS and env.action_space(params).n == 6
    dirs = jax.vmap(lambda k: env.reset(k, params)[1].dir)(jax.random.split(jax.random.key(2), 400))
    assert np.bincount(np.asarray(dirs), minlength=4).min() > 70  # uniform start direction
    assert env.observation_space(params).spaces["image"].shape == (10, 10, 3)
    assert make("nine_rooms")[0] == env  # same map, same compiled step


def test_truncation_after_max_steps_and_auto_reset(nine):
    env, params = nine
    s = start(nine, 1, 7, UP)
    for t in range(1, 101):
        obs, s2, reward, terminated, truncated, info = env.step(jax.random.key(t), s, LEFT, params)
        assert not terminated and bool(truncated) == (t == 100) and reward == 0
        s = s2
    assert int(s.time) == 0 and s.pos.tolist() == [1, 7]  # reset after truncation
    assert int(info["final_observation"]["direction"]) == (UP - 100) % 4


def test_lava_ends_the_episode(nine, step_env):
    env, params = nine
    s = start(nine, 2, 6, UP)
    _, after, _, terminated, _ = step_env(jax.random.key(0), s, FORWARD, params)
    assert bool(terminated) and after.pos.tolist() == [2, 5] and label(nine, after, "lava")
    obs, reset, _, terminated, truncated, info = act(nine, s, FORWARD)
    assert bool(terminated) and not truncated and info["labels"][4]
    assert int(reset.time) == 0 and reset.pos.tolist() == [1, 7]


def test_walls_and_locked_doors_block(nine):
    assert act(nine, start(nine, 1, 7, LEFTWARD), FORWARD)[1].pos.tolist() == [1, 7]
    assert act(nine, start(nine, 2, 4, UP), FORWARD)[1].pos.tolist() == [2, 4]
    assert act(nine, start(nine, 2, 1, RIGHTWARD), FORWARD)[1].pos.tolist() == [2, 1]


def test_toggle_needs_a_key_of_the_door_colour(nine):
    door = lambda s: s.grid[1, 3, O.STATE]
    s = act(nine, start(nine, 2, 1, RIGHTWARD), TOGGLE)[1]
    assert door(s) == O.LOCKED and not label(nine, s, "door_open")
    red_key = (O.KEY, O.COLOUR_CODES["red"], 0)
    assert door(act(nine, start(nine, 2, 1, RIGHTWARD, red_key), TOGGLE)[1]) == O.LOCKED
    s = act(nine, start(nine, 2, 1, RIGHTWARD, hard_key(nine)), TOGGLE)[1]
    assert door(s) == O.OPEN and label(nine, s, "door_open")
    s = act(nine, s, FORWARD, FORWARD, FORWARD, FORWARD, FORWARD)[1]
    assert s.pos.tolist() == [7, 1] and label(nine, s, "goal")
    # an unlocked door swaps closed / open without a key
    s = act(nine, start(nine, 2, 1, RIGHTWARD, hard_key(nine)), TOGGLE, DROP, TOGGLE)[1]
    assert door(s) == O.CLOSED and s.carry[0] == O.KEY  # drop onto a door: refused
    assert door(act(nine, s, TOGGLE)[1]) == O.OPEN


def test_pickup_and_drop_only_onto_an_empty_cell(nine):
    s = act(nine, start(nine, 1, 2, UP), PICKUP)[1]
    assert s.carry.tolist() == list(hard_key(nine)) and s.grid[1, 1, O.OBJ] == O.EMPTY
    assert label(nine, s, "hard_key") and not label(nine, s, "easy_key")
    s = act(nine, s, LEFT, DROP)[1]  # facing the outer wall
    assert s.carry[0] == O.KEY
    s = act(nine, s, RIGHT, RIGHT, DROP)[1]  # facing the empty (2, 2)
    assert s.carry[0] == O.EMPTY and s.grid[2, 2].tolist() == [O.KEY, YELLOW, 0, hard_key(nine)[2]]
    s = act(nine, s, PICKUP)[1]
    assert s.carry.tolist() == list(hard_key(nine))
    # hands full: the easy key stays where it is
    full = act(nine, start(nine, 6, 7, RIGHTWARD, hard_key(nine)), PICKUP)[1]
    assert full.grid[7, 7, O.OBJ] == O.KEY and full.carry.tolist() == list(hard_key(nine))
    # the goal is not empty
    assert act(nine, start(nine, 6, 1, RIGHTWARD, hard_key(nine)), DROP)[1].carry[0] == O.KEY


@pytest.mark.parametrize("action", [6, 7, -1, 99])
def test_actions_outside_the_domain_are_no_ops(nine, action):
    s = start(nine, 1, 2, UP)
    after = act(nine, s, action)[1]
    assert int(after.time) == 1
    assert jax.tree.all(jax.tree.map(np.array_equal, after.replace(time=s.time), s))


def test_same_key_same_rollout(nine):
    env, params = nine
    actions = np.random.default_rng(0).integers(0, 6, 120)
    a = rollout(env, params, jax.random.key(5), actions)
    b = rollout(env, params, jax.random.key(5), actions)
    c = rollout(env, params, jax.random.key(6), actions)
    assert jax.tree.all(jax.tree.map(np.array_equal, a, b))
    assert not np.array_equal(a.dir, c.dir)


def test_jit_and_vmap_agree_with_the_unbatched_step(nine):
    env, params = nine
    cases = [((1, 2, UP), PICKUP), ((2, 1, RIGHTWARD), TOGGLE), ((2, 6, UP), FORWARD),
             ((1, 7, DOWN), FORWARD), ((6, 7, RIGHTWARD), PICKUP), ((4, 4, LEFTWARD), RIGHT)]
    states = [start(nine, *where, hard_key(nine) if a == TOGGLE else None) for where, a in cases]
    keys = jax.random.split(jax.random.key(3), len(cases))
    stack = jax.tree.map(lambda *xs: np.stack(xs), *states)
    actions = np.array([a for _, a in cases])
    step = jax.jit(jax.vmap(env.step, (0, 0, 0, None)))
    batched = jax.device_get(step(keys, stack, actions, params))
    for i, s in enumerate(states):
        one = jax.device_get(env.step(keys[i], s, int(actions[i]), params))
        assert jax.tree.all(jax.tree.map(lambda b, o: np.array_equal(b[i], o), batched, one))


def test_states_stack_into_arrays_and_restore(nine, step_env):
    env, params = nine
    states = [act(nine, start(nine, 1, 2, UP), *path)[1] for path in ([PICKUP], [LEFT], [FORWARD])]
    stored = jax.tree.map(lambda *xs: np.stack([np.asarray(x) for x in xs]), *states)
    assert stored.grid.shape == (3, 10, 10, 4) and stored.grid.dtype == np.uint8
    for i, s in enumerate(states):
        restored = jax.tree.map(lambda x: jnp.asarray(x[i]), stored)
        a = step_env(jax.random.key(0), restored, FORWARD, params)
        b = step_env(jax.random.key(0), s, FORWARD, params)
        assert jax.tree.all(jax.tree.map(np.array_equal, a, b))
    stacked = jax.tree.map(lambda *xs: jnp.stack(xs), params, params)  # params stack too
    _, batch = jax.vmap(env.reset)(jax.random.split(jax.random.key(0), 2), stacked)
    assert batch.grid.shape == (2, 10, 10, 4)


def test_egocentric_view(nine):
    env, params = make("nine_rooms", view_size=5)
    assert env != nine[0]
    obs = jax.jit(env.get_obs)
    view = obs(start(nine, 1, 7, UP), params)["image"]
    assert view.shape == (5, 5, 3)
    assert env.observation_space(params).spaces["image"].shape == (5, 5, 3)
    assert view[4, 2, 0] == O.EMPTY  # the agent's own cell: bottom centre
    assert view[3, 2, 0] == O.EMPTY and view[:, 1, 0].tolist() == [O.WALL] * 5  # wall x=0
    assert view[:, 0, 0].tolist() == [O.WALL] * 5  # outside the map reads as wall
    assert view[0, 3, 0] == O.WALL and view[2, 3, 0] == O.LAVA  # (2, 3) wall, (2, 5) lava
    view = obs(start(nine, 3, 7, RIGHTWARD), params)["image"]
    assert view[0, 2, 0] == O.KEY  # the easy key, four cells ahead at (7, 7)
    assert view[4, 4, 0] == O.WALL and view[4, 0, 0] == O.LAVA  # (3, 9) right, (3, 5) left


SEARCH_AND_RESCUE = """\
#######
#>F.S.#
#E....#
#######

F@2,1 name=fire
S@4,1 name=survivor
E@1,2 name=extinguisher
actions left right forward pickup drop toggle spray save
predicate extinguisher carrying extinguisher
predicate fire_out gone fire
predicate rescued gone survivor
terminal rescued
"""


def test_search_and_rescue_objects_and_actions():
    env, params = from_map(SEARCH_AND_RESCUE)
    spray, save = env.actions.index("spray"), env.actions.index("save")
    assert env.action_space(params).n == 8 and (spray, save) == (6, 7)
    step = jax.jit(env.step_env)
    _, s = env.reset(jax.random.key(0), params)

    def run(s, *actions):
        for a in actions:
            _, s, _, terminated, info = step(jax.random.key(0), s, a, params)
        return s, bool(terminated), dict(zip(env.predicate_names, np.asarray(info["labels"])))

    s, _, lab = run(s, spray, FORWARD)  # no extinguisher: the fire stays and blocks
    assert s.grid[1, 2, O.OBJ] == O.FIRE and s.pos.tolist() == [1, 1] and not lab["fire_out"]
    s, _, lab = run(s, RIGHT, PICKUP, LEFT)
    assert lab["extinguisher"] and s.carry[0] == O.EXTINGUISHER
    s, _, lab = run(s, save, spray)  # save needs a survivor in front
    assert lab["fire_out"] and s.grid[1, 2, O.OBJ] == O.EMPTY and s.carry[0] == O.EXTINGUISHER
    s, terminated, lab = run(s, FORWARD, FORWARD)
    assert s.pos.tolist() == [3, 1] and not terminated and not lab["rescued"]
    s, terminated, lab = run(s, save)
    assert lab["rescued"] and terminated and s.grid[1, 4, O.OBJ] == O.EMPTY


@pytest.mark.parametrize("text, message", [
    ("#####\n#...#\n#####\n", "no agent"),
    ("#####\n#A.X#\n#####\n", "unknown map character 'X' at row 1, column 3"),
    ("#####\n#A..#\n####\n",
     "ragged map: row 2 has 4 cells but row 0 has 5 (first difference at row 2, column 4)"),
    ("#####\n#AD.#\n#####\n\nD@2,1 state=locked colour=red\n",
     "locked red door at row 1, column 2 cannot be opened: the map has no red key"),
    ("#####\n#AD.#\n#K..#\n#####\n\nD@2,1 state=locked colour=red\n",
     "locked red door at row 1, column 2"),
    ("#####\n#A.>#\n#####\n", "a second agent at row 1, column 3"),
    ("#####\n#A.K#\n#####\n\nK@2,1 name=k\n", "line 5: row 1, column 2 holds '.', not 'K'"),
    ("#####\n#A.K#\n#####\n\nK@3,1 colour=pink\n", "line 5: unknown colour 'pink'"),
    ("#####\n#A.K#\n#####\n\nK@9,9 name=k\n", "line 5: row 9, column 9 is outside the map"),
    ("#####\n#A.K#\n#####\n\npredicate p carrying nobody\n", "line 5: no object is named 'nobody'"),
    ("#####\n#A.K#\n#####\n\nterminal p\n", "terminal 'p' is not a declared predicate"),
])
def test_bad_maps_name_the_place(text, message):
    with pytest.raises(MapError) as err:
        parse_map(text)
    assert message in str(err.value) and isinstance(err.value, ValueError)


def test_map_attributes_and_fitting_params(nine):
    env, _ = nine
    spec = parse_map("#####\n#A.K#\n#.D.#\n#####\n\nK colour=red name=k\n"
                     "D@2,2 colour=red state=locked\nA@1,1 dir=left carry=key carry_colour=blue\n")
    assert spec.grid[1, 3].tolist() == [O.KEY, O.COLOUR_CODES["red"], 0, 1] and spec.names == ("k",)
    assert spec.start_dir == LEFTWARD and spec.start_carry == (O.KEY, O.COLOUR_CODES["blue"], 0)
    with pytest.raises(MapError, match="does not fit this env"):
        env.make_params(spec)
    assert isinstance(GridWorld(spec), GridWorld)


def test_text_render_uses_the_legend(nine):
    env, params = nine
    s = start(nine, 2, 1, RIGHTWARD, hard_key(nine))
    text = render_text(env, act(nine, s, TOGGLE)[1])
    assert text.splitlines()[1] == "#K>/...G.#"
    assert text.splitlines()[-1] == "t=1 facing right, carrying key(yellow, hard_key)"


def test_rgb_png_and_gif(nine, tmp_path):
    env, params = nine
    s = start(nine, 1, 7, UP)
    img = render_rgb(env, s, tile=8)
    assert img.shape == (80, 80, 3) and img.dtype == np.uint8
    assert tuple(img[7 * 8 + 4, 1 * 8 + 4]) == (255, 0, 0)  # the agent, red
    save_png(tmp_path / "a.png", env, s)
    assert Image.open(tmp_path / "a.png").size == (160, 160)
    save_gif(tmp_path / "a.gif", env, rollout(env, params, jax.random.key(0), [LEFT] * 4), tile=8)
    assert Image.open(tmp_path / "a.gif").n_frames == 5


def test_command_line_render_and_play(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "lsts_jax.envs.gridworld", "--map", "nine_rooms",
         "--render", str(tmp_path / "m.png"), "--play", "--seed", "1"],
        input="wwq\n", capture_output=True, text=True, timeout=120, check=True).stdout
    assert Image.open(tmp_path / "m.png").size == (160, 160)
    assert out.count("labels: hard_key=0 easy_key=0 door_open=0 goal=0 lava=0") == 3
    assert out.count("> forward") == 2 and "t=2" in out
