"""Panda push: a gymnax ``Environment`` on MuJoCo MJX in which an arm pushes two cubes to targets.

API (as the gridworld's, envs/gridworld/core.py). ``step_env(key, state, action, params)``
returns ``(obs, state, reward, terminated, info)`` and never resets; gymnax's inherited ``step``
adds truncation at ``params.max_steps_in_episode`` and the auto-reset. ``labels(state, params)``
gives bool[4] in ``predicate_names`` order; ``label_values`` their quantitative values (> 0
exactly when the predicate holds, the convention of lsts_jax.tasks) for DiRL's dense reward.
The engine's reward is always 0 and ``terminated`` is true only when the physics diverged (a
non-finite state), so the auto-reset recovers: rewards belong to the task layer.

Action: float[4] in [-1, 1]. (dx, dy, dz) times 5 cm, shrunk to a norm of at most 5 cm, is the
commanded end-effector displacement for this control step; the target is clipped to the
workspace box (its floor keeps the end effector, between the fingertips, 1.5 cm above the
table: the arm's links do not collide with the table, only the fingertips do). a[3] > 0 closes
the gripper, otherwise it opens; with ``gripper="closed"`` the fingers stay closed and a[3] is
ignored (FetchPush's and panda-gym's blocked gripper: open fingers straddle a 4 cm cube, so a
push with them rarely moves it, docs/PANDA.md). Each control step solves damped
least-squares IK (:mod:`.ik`) on the MJX Jacobian of the measured pose, sets the arm's position
servos to the result, then runs ``substeps`` physics steps (8 x 5 ms = 40 ms by default).

State: ``qpos``, ``qvel`` of the MJX model (arm, fingers, two free cubes), the two ``goals``
float[2, 3], ``time``, and ``ee``: the end effector's pose and arm Jacobians at ``qpos``
(:class:`EEFrame`). Only arrays, so states stack, index and store like the gridworld's. ``ee``
is derived from ``qpos`` by forward kinematics once per control step, after the physics, and
kept: the next step's IK, the observation and the labels all read it, so the compiled step
holds one forward-kinematics pass instead of two, and a reset (the home pose, whose frame is
computed once on the host) none. Build a state from positions with :meth:`PandaPush.make_state`,
never by filling ``ee`` by hand.

Observation: float32[25], the slices in :data:`OBS`: end-effector position and velocity, the
finger opening, both cubes' positions and linear velocities, both goals. For hindsight
relabelling, :data:`ACHIEVED_GOAL` (the cube positions) and :data:`DESIRED_GOAL` (the goals)
are slices of the same vector, and :func:`goal_distance` is the distance that ``p1``, ``p2``
threshold.

Predicates: ``p1``, ``p2``: cube i within 5 cm of its goal; ``near1``, ``near2``: the end
effector within 5 cm of the pushing spot behind cube i, the point 5 cm behind the cube's centre
on the line from its goal through it (at the cube's centre height), where the fingers touch the
cube's far side from the goal.

Reset: the arm at the ``start`` keyframe (gripper open, or closed with ``gripper="closed"``;
``home``, the end effector 0.33 m above the table, ``low``, 0.10 m, or ``push``, 0.02 m:
:data:`.layout.STARTS`), the two cubes (random
yaw) and the two goals drawn uniformly in the table region :data:`REGION_LOW` ..
:data:`REGION_HIGH`, all four points pairwise at least 8 cm apart (the first valid one of 64
candidate draws). The region contains the end effector's x, y, so at a start below
:data:`CLEAR_BELOW` (``push``) the cubes are also drawn at least :data:`CLEARANCE` from it
there: a cube drawn under the open fingers would start inside them. Higher starts draw exactly
as without this rule.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct
from gymnax.environments import environment
from mujoco import mjx

from .ik import IKGains, joint_targets
from .layout import (CLEAR_BELOW, CLEARANCE, CUBE_HALF, GRIPPERS, PREDICATES, WORKSPACE_HIGH,
                     WORKSPACE_LOW, STARTS, PushEnvironment, displacement, draw_layout,
                     push_label_values)
from .model import Layout, load_model

OBS = {"ee_pos": slice(0, 3), "ee_vel": slice(3, 6), "gripper": slice(6, 7),
       "object_pos": slice(7, 13), "object_vel": slice(13, 19), "goal": slice(19, 25)}
OBS_DIM = 25
ACHIEVED_GOAL = OBS["object_pos"]   # float[6]: cube 1 then cube 2 position
DESIRED_GOAL = OBS["goal"]          # float[6]: goal 1 then goal 2


def goal_distance(achieved: jax.Array, desired: jax.Array) -> jax.Array:
    """float[..., 2]: each cube's distance to its goal, from ACHIEVED_GOAL / DESIRED_GOAL
    slices (float[..., 6]); ``p_i`` holds exactly when entry i is below GOAL_RADIUS."""
    diff = (achieved - desired).reshape(achieved.shape[:-1] + (2, 3))
    return jnp.linalg.norm(diff, axis=-1)


@struct.dataclass
class EEFrame:
    """The end effector at some qpos: position [3], orientation [3, 3] (columns = axes), and
    the positional / rotational Jacobians [3, 7] over the arm joints."""

    pos: jax.Array
    rot: jax.Array
    jacp: jax.Array
    jacr: jax.Array


@struct.dataclass
class PandaState(environment.EnvState):
    """time: int32 control steps taken; qpos / qvel: the MJX model's; goals: float[2, 3];
    ee: the end-effector frame at qpos."""

    qpos: jax.Array
    qvel: jax.Array
    goals: jax.Array
    ee: EEFrame


@struct.dataclass
class PandaParams:
    """The time limit in control steps. The MJX model is not here but on the env: as a
    constant of the compiled program XLA folds its index arrays, and MJX's forward kinematics
    ran 20-40x slower on a CPU with the model passed in as a traced argument."""

    max_steps_in_episode: int = 100


class PandaPush(PushEnvironment):
    """The push-two-cubes task; ``substeps`` physics steps per control step; ``start`` the
    keyframe every reset puts the arm in; ``gripper`` one of :data:`.layout.GRIPPERS`;
    ``spots`` the pushing spots appended to the observation (`PushEnvironment`)."""

    num_actions, obs_dim, params_class, space_dims = 4, OBS_DIM, PandaParams, 3

    def __init__(self, substeps: int = 8, max_steps: int = 100, gains: IKGains | None = None,
                 start: str = "home", gripper: str = "action", spots: bool = False):
        super().__init__()
        if start not in STARTS:
            raise ValueError(f"panda: start must be one of {', '.join(STARTS)}, got {start!r}")
        if gripper not in GRIPPERS:
            raise ValueError(f"panda: gripper must be one of {', '.join(GRIPPERS)}, "
                             f"got {gripper!r}")
        self.gripper = gripper
        self.substeps, self.max_steps, self.gains = substeps, max_steps, gains or IKGains()
        self.start = start
        self._set_spots(spots, "panda")
        self.mj_model = load_model()
        self.layout = Layout.from_model(self.mj_model, start)
        self.clearance = CLEARANCE if STARTS[start] < CLEAR_BELOW else 0.0
        self.mjx_model = mjx.put_model(self.mj_model, impl="jax")
        self.predicate_names = PREDICATES

    def _key(self):
        return self.substeps, self.max_steps, self.gains, self.start, self.gripper, self.spots

    @property
    def name(self) -> str:
        return "PandaPush"

    @property
    def control_dt(self) -> float:
        """Seconds of simulated time per control step."""
        return self.substeps * float(self.mj_model.opt.timestep)

    # -- states --------------------------------------------------------------------------------

    def reset_env(self, key: jax.Array, params: PandaParams):
        k_layout, k_yaw = jax.random.split(key)
        cubes, goals = draw_layout(k_layout, self.layout.home_pos[:2], self.clearance)
        yaw = jax.random.uniform(k_yaw, (2,), minval=-jnp.pi, maxval=jnp.pi)
        z = jnp.full((2, 1), CUBE_HALF)
        quat = jnp.stack([jnp.cos(yaw / 2), 0 * yaw, 0 * yaw, jnp.sin(yaw / 2)], -1)
        lay = self.layout
        qpos = jnp.asarray(lay.home_qpos, jnp.float32).at[lay.cube_qpos].set(
            jnp.concatenate([cubes, z, quat], -1))
        if self.gripper == "closed":
            qpos = qpos.at[lay.finger_qpos].set(0.0)
        home = EEFrame(*(jnp.asarray(a, jnp.float32) for a in
                         (lay.home_pos, lay.home_rot, lay.home_jacp, lay.home_jacr)))
        state = PandaState(time=jnp.int32(0), qpos=qpos,
                           qvel=jnp.zeros(self.mj_model.nv, jnp.float32),
                           goals=jnp.concatenate([goals, z], -1), ee=home)
        return self.get_obs(state), state

    def make_state(self, qpos, qvel, goals, time=0) -> PandaState:
        """The state at these positions (float[nq]), velocities (float[nv]) and goals
        (float[2, 3]), with its end-effector frame computed by forward kinematics."""
        qpos = jnp.asarray(qpos, jnp.float32)
        return PandaState(time=jnp.int32(time), qpos=qpos, qvel=jnp.asarray(qvel, jnp.float32),
                          goals=jnp.asarray(goals, jnp.float32), ee=self._frame(qpos))

    def _frame(self, qpos) -> EEFrame:
        """Forward kinematics and the Jacobian at ``qpos``: the one MJX kinematics pass."""
        m, lay = self.mjx_model, self.layout
        data = mjx.com_pos(m, mjx.kinematics(m, mjx.make_data(m).replace(qpos=qpos)))
        pos = data.site_xpos[lay.ee_site]
        jacp, jacr = mjx.jac(m, data, pos, lay.ee_body)
        return EEFrame(pos=pos, rot=data.site_xmat[lay.ee_site], jacp=jacp[lay.arm_dof].T,
                       jacr=jacr[lay.arm_dof].T)

    # -- step ----------------------------------------------------------------------------------

    def step_env(self, key: jax.Array, state: PandaState, action, params: PandaParams):
        """One control step without auto-reset: ``(obs, state, reward, terminated, info)``."""
        m = self.mjx_model
        ctrl = control(self.layout, self.gains, state.qpos, state.ee,
                       jnp.asarray(action, jnp.float32), self.gripper)
        data = mjx.make_data(m).replace(qpos=state.qpos, qvel=state.qvel, ctrl=ctrl)
        data = jax.lax.fori_loop(0, self.substeps, lambda _, d: mjx.step(m, d), data)
        state = state.replace(time=state.time + 1, qpos=data.qpos, qvel=data.qvel,
                              ee=self._frame(data.qpos))
        diverged = ~(jnp.isfinite(state.qpos).all() & jnp.isfinite(state.qvel).all())
        info = {"labels": self.labels(state, params)}
        return self.get_obs(state), state, jnp.float32(0.0), diverged, info

    # -- observation and predicates ------------------------------------------------------------

    def cube_positions(self, state: PandaState) -> jax.Array:
        """float[2, 3]: the cubes' centres."""
        return state.qpos[self.layout.cube_qpos[:, :3]]

    def get_obs(self, state: PandaState, params: PandaParams | None = None, key=None):
        """float32[25]: the vector laid out in :data:`OBS` (then the pushing spots, float[6],
        with ``spots``)."""
        lay = self.layout
        ee_vel = state.ee.jacp @ state.qvel[lay.arm_dof]
        cubes = self.cube_positions(state)
        obs = jnp.concatenate([
            state.ee.pos, ee_vel, state.qpos[lay.finger_qpos].sum(keepdims=True),
            cubes.ravel(), state.qvel[lay.cube_dof].ravel(),
            state.goals.ravel()]).astype(jnp.float32)
        return self.with_spots(obs, cubes, state.goals)

    def label_values(self, state: PandaState, params: PandaParams | None = None) -> jax.Array:
        """float32[4]: radius minus distance for ``p1, p2, near1, near2`` (metres; > 0 when
        the predicate holds), the quantitative labels of DiRL's dense reward."""
        return push_label_values(self.cube_positions(state), state.goals, state.ee.pos)

    def labels(self, state: PandaState, params: PandaParams | None = None) -> jax.Array:
        """bool[4] in ``predicate_names`` order."""
        return self.label_values(state, params) > 0


def control(layout: Layout, gains: IKGains, qpos, ee: EEFrame, action, gripper="action"):
    """ctrl[9] of one control step: the arm's IK joint targets for the commanded displacement,
    then both fingers' targets (closed where ``gripper`` is "closed", whatever a[3]). Takes the
    end-effector frame as arrays, so MJX (the env) and plain MuJoCo (:mod:`.cphysics`) drive
    the arm through the same code."""
    move = displacement(action[:3])
    target = jnp.clip(ee.pos + move, WORKSPACE_LOW, WORKSPACE_HIGH)
    arm = joint_targets(qpos[layout.arm_qpos], jnp.asarray(layout.home_qpos[layout.arm_qpos]),
                        layout.arm_low, layout.arm_high, ee.pos, ee.rot, ee.jacp, ee.jacr,
                        target, jnp.asarray(layout.home_rot), gains)
    fingers = jnp.where((action[3] > 0) | (gripper == "closed"), 0.0, layout.finger_open)
    return jnp.concatenate([arm, jnp.full((2,), fingers)])


def make(substeps: int = 8, max_steps: int = 100, start: str = "home", gripper: str = "action"):
    """(env, params) of the push-two-cubes task, the arm starting at keyframe ``start``."""
    env = PandaPush(substeps=substeps, max_steps=max_steps, start=start, gripper=gripper)
    return env, env.default_params
