"""Planar push: a gymnax ``Environment`` in which a point pusher pushes two discs to targets.

Everything the task is made of comes from Panda push (envs/panda/layout.py): the table region
and reset layout (the `push` start: the cubes drawn at least CLEARANCE from the pusher), the
5 cm displacement per control step, the goal radius, the predicates ``p1, p2, near1, near2``
and their quantitative values. What differs is the body that moves: the end effector is a disc
of PUSHER_RADIUS at pushing height that moves exactly as commanded, and each cube is a disc of
CUBE_HALF (its inscribed circle) that moves only when pushed.

Contact is quasi-static, resolved in SUBSTEPS equal parts of each control step: after the
pusher's part of the move, a cube it overlaps is moved out along the line of centres until the
two touch, then the cube nearer to the pusher moves the other one out of its way the same way;
cubes stay on the table (clipped to TABLE_LOW .. TABLE_HIGH). So a cube moves only while pushed,
never slides on and never tumbles: simpler than the arm's physics (docs/PANDA.md, "Known
behaviour": light cubes struck fast slide on), which is what this environment is for: where
the learner fails here, the arm's physics is not the reason.

``layout="touch"`` is a diagnostic start: cube 1 begins 4 cm in front of the pusher, in a
random direction into the region (its contact distance is 3 cm, so most moves that way push
it), and goal 1 TOUCH_GOAL away beyond it, within TOUCH_TURN of the same direction; cube 2 and
goal 2 as drawn. It removes the search for the cube, leaving the pushing to be learnt.

Action: float[2] in [-1, 1], (dx, dy) times 5 cm shrunk to a norm of at most 5 cm; the target
is clipped to the workspace's x, y. Observation float32[16], the slices in :data:`OBS`: pusher
position and velocity, both cubes' positions and velocities, both goals (Panda's vector without
z, the finger opening and orientation). Velocities are the step's displacement over
CONTROL_DT, Panda's control step. The engine's reward is always 0 and ``terminated`` never true:
rewards belong to the task layer.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from gymnax.environments import environment

from ..panda.layout import (CLEARANCE, CUBE_HALF, PREDICATES, WORKSPACE_HIGH, WORKSPACE_LOW,
                            PushEnvironment, displacement, draw_layout, push_label_values)

PUSHER_RADIUS = 0.01        # the fingertips' half width (m)
SUBSTEPS = 5                # contact resolution per control step: 1 cm parts of a full move
CONTROL_DT = 0.04           # seconds per control step (Panda's 8 x 5 ms)
LAYOUTS = ("region", "touch")
TOUCH_GAP = 0.04            # layout "touch": cube 1's centre this far from the pusher's ...
TOUCH_GOAL = (0.10, 0.20)   # ... and goal 1 this far beyond it (m),
TOUCH_TURN = 0.5            # ... within this many radians of the pusher-to-cube direction
START_XY = np.array([0.4466, 0.0])   # Panda's end effector x, y at every start keyframe
TABLE_LOW = np.array([-0.1, -0.55])  # the table top (Panda's plane geom)
TABLE_HIGH = np.array([0.9, 0.55])
OBS = {"ee_pos": slice(0, 2), "ee_vel": slice(2, 4), "object_pos": slice(4, 8),
       "object_vel": slice(8, 12), "goal": slice(12, 16)}
OBS_DIM = 16
ACHIEVED_GOAL = OBS["object_pos"]   # float[4]: cube 1 then cube 2 position
DESIRED_GOAL = OBS["goal"]          # float[4]: goal 1 then goal 2


@struct.dataclass
class PlanarState(environment.EnvState):
    """time: int32 control steps taken; ee, ee_vel: float[2]; cubes, cube_vel, goals:
    float[2, 2]."""

    ee: jax.Array
    ee_vel: jax.Array
    cubes: jax.Array
    cube_vel: jax.Array
    goals: jax.Array


@struct.dataclass
class PlanarParams:
    max_steps_in_episode: int = 100


def _separate(mover, other, gap):
    """`other` moved out along the line of centres until it is at least `gap` from `mover`
    (both float[2]); unchanged when already that far."""
    d = other - mover
    dist = jnp.linalg.norm(d)
    overlap = jnp.maximum(gap - dist, 0.0)
    return other + overlap * d / jnp.maximum(dist, 1e-9)


def resolve(ee, cubes):
    """Cubes [2, 2] after the pusher at `ee` pushes them out of its way, then the cube nearer
    to the pusher pushes the other one out of its own (module docstring)."""
    cubes = jax.vmap(_separate, in_axes=(None, 0, None))(ee, cubes, PUSHER_RADIUS + CUBE_HALF)
    near = jnp.argmin(jnp.linalg.norm(cubes - ee, axis=-1))
    far = 1 - near
    cubes = cubes.at[far].set(_separate(cubes[near], cubes[far], 2 * CUBE_HALF))
    return jnp.clip(cubes, TABLE_LOW, TABLE_HIGH)


class PlanarPush(PushEnvironment):
    """The push-two-cubes task in the plane (module docstring)."""

    num_actions, obs_dim, params_class, space_dims = 2, OBS_DIM, PlanarParams, 2

    def __init__(self, max_steps: int = 100, layout: str = "region", spots: bool = False):
        super().__init__()
        if layout not in LAYOUTS:
            raise ValueError(f"planar_push: layout must be one of {', '.join(LAYOUTS)}, "
                             f"got {layout!r}")
        self.max_steps, self.layout = max_steps, layout
        self._set_spots(spots, "planar_push")
        self.predicate_names = PREDICATES

    def _key(self):
        return self.max_steps, self.layout, self.spots

    @property
    def name(self) -> str:
        return "PlanarPush"

    def reset_env(self, key: jax.Array, params: PlanarParams):
        cubes, goals = draw_layout(key, START_XY, CLEARANCE)
        ee = jnp.asarray(START_XY, jnp.float32)
        if self.layout == "touch":
            k_dir, k_turn, k_far = jax.random.split(jax.random.fold_in(key, 1), 3)
            toward = jax.random.uniform(k_dir, (), minval=-jnp.pi / 2, maxval=jnp.pi / 2)
            turn = toward + jax.random.uniform(k_turn, (), minval=-TOUCH_TURN, maxval=TOUCH_TURN)
            cube = ee + TOUCH_GAP * jnp.stack([jnp.cos(toward), jnp.sin(toward)])
            far = jax.random.uniform(k_far, (), minval=TOUCH_GOAL[0], maxval=TOUCH_GOAL[1])
            cubes = cubes.at[0].set(cube)
            goals = goals.at[0].set(cube + far * jnp.stack([jnp.cos(turn), jnp.sin(turn)]))
        state = PlanarState(time=jnp.int32(0), ee=ee, ee_vel=jnp.zeros(2), cubes=cubes,
                            cube_vel=jnp.zeros((2, 2)), goals=goals)
        return self.get_obs(state), state

    def step_env(self, key: jax.Array, state: PlanarState, action, params: PlanarParams):
        """One control step without auto-reset: ``(obs, state, reward, terminated, info)``."""
        move = displacement(jnp.asarray(action, jnp.float32)[:2])
        target = jnp.clip(state.ee + move, WORKSPACE_LOW[:2], WORKSPACE_HIGH[:2])
        part = (target - state.ee) / SUBSTEPS

        def substep(i, c):
            ee, cubes = c
            ee = ee + part
            return ee, resolve(ee, cubes)
        ee, cubes = jax.lax.fori_loop(0, SUBSTEPS, substep, (state.ee, state.cubes))
        state = state.replace(time=state.time + 1, ee=ee, ee_vel=(ee - state.ee) / CONTROL_DT,
                              cubes=cubes, cube_vel=(cubes - state.cubes) / CONTROL_DT)
        info = {"labels": self.labels(state, params)}
        return self.get_obs(state), state, jnp.float32(0.0), jnp.bool_(False), info

    def get_obs(self, state: PlanarState, params: PlanarParams | None = None, key=None):
        """float32[16]: the vector laid out in :data:`OBS` (then the pushing spots, float[4],
        with ``spots``)."""
        obs = jnp.concatenate([state.ee, state.ee_vel, state.cubes.ravel(),
                               state.cube_vel.ravel(), state.goals.ravel()]).astype(jnp.float32)
        return self.with_spots(obs, state.cubes, state.goals)

    def label_values(self, state: PlanarState, params: PlanarParams | None = None) -> jax.Array:
        """float32[4]: radius minus distance for ``p1, p2, near1, near2`` (> 0 when the
        predicate holds), Panda's definitions in the plane."""
        return push_label_values(state.cubes, state.goals, state.ee)

    def labels(self, state: PlanarState, params: PlanarParams | None = None) -> jax.Array:
        """bool[4] in ``predicate_names`` order."""
        return self.label_values(state, params) > 0


def make(max_steps: int = 100, layout: str = "region"):
    """(env, params) of the planar push task."""
    env = PlanarPush(max_steps=max_steps, layout=layout)
    return env, env.default_params
