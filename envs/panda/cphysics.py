"""The env's controller driving plain (C) MuJoCo physics instead of MJX.

On a CPU, MJX compiles a control step in about a minute and then steps slowly; C MuJoCo runs
the same model through the same :func:`.core.control` function thousands of control steps a
second. So the tests check MJX against this (and the IK on it), and quick CPU questions about
the physics (benchmarks/panda_gripper.py: can a push move a cube with open fingers?) are
answered here rather than on the GPU.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from .core import EEFrame, PandaPush, control
from .layout import GOAL_RADIUS
from .scripted import scripted_action


def frame(env: PandaPush, data: mujoco.MjData) -> EEFrame:
    """The end-effector frame of C MuJoCo data (after mj_forward)."""
    lay = env.layout
    jacp, jacr = np.zeros((3, env.mj_model.nv)), np.zeros((3, env.mj_model.nv))
    mujoco.mj_jacSite(env.mj_model, data, jacp, jacr, lay.ee_site)
    return EEFrame(pos=data.site_xpos[lay.ee_site].copy(),
                   rot=data.site_xmat[lay.ee_site].reshape(3, 3).copy(),
                   jacp=jacp[:, lay.arm_dof], jacr=jacr[:, lay.arm_dof])


@functools.lru_cache
def controller(env: PandaPush):
    """The env's control function, jitted, with its layout, gains and gripper rule bound."""
    return jax.jit(functools.partial(control, env.layout, env.gains, gripper=env.gripper))


def step(env: PandaPush, data: mujoco.MjData, action) -> None:
    """One control step of C physics in place: the env's controller, then its substeps."""
    data.ctrl[:] = np.asarray(controller(env)(data.qpos.copy(), frame(env, data),
                                              jnp.asarray(action, jnp.float32)))
    for _ in range(env.substeps):
        mujoco.mj_step(env.mj_model, data)
    mujoco.mj_forward(env.mj_model, data)


def data_at(env: PandaPush, qpos) -> mujoco.MjData:
    """C MuJoCo data at positions `qpos`, at rest, kinematics computed."""
    data = mujoco.MjData(env.mj_model)
    data.qpos[:] = qpos
    mujoco.mj_forward(env.mj_model, data)
    return data


def observation(env: PandaPush, data: mujoco.MjData, goals) -> np.ndarray:
    """float32[25]: what :meth:`.core.PandaPush.get_obs` gives for this data and `goals`
    (float[2, 3]), laid out as :data:`.core.OBS`."""
    lay = env.layout
    ee = frame(env, data)
    return np.concatenate([
        ee.pos, ee.jacp @ data.qvel[lay.arm_dof], data.qpos[lay.finger_qpos].sum(keepdims=True),
        data.qpos[lay.cube_qpos[:, :3]].ravel(), data.qvel[lay.cube_dof].ravel(),
        np.asarray(goals).ravel()]).astype(np.float32)


def cube_positions(env: PandaPush, data: mujoco.MjData) -> np.ndarray:
    """float[2, 3]: the cubes' centres."""
    return data.qpos[env.layout.cube_qpos[:, :3]].copy()


def scripted_steps(env: PandaPush, key, steps: int, perturb=None, cube=None):
    """The scripted pusher (:mod:`.scripted`) in C physics from ``env.reset_env(key)``'s layout:
    yields (data, goals) after each of `steps` control steps. `perturb(t, action) -> action`
    (optional) changes the pusher's action at step t (0-based) before it is applied: another
    gripper command, or exploration noise, to ask what a good policy achieves under either.
    `cube(data, goals) -> 0 or 1` (optional) picks the cube each step pushes; without it, the
    pusher's own rule."""
    _, state = _reset(env)(key)
    data, goals = data_at(env, np.asarray(state.qpos, np.float64)), np.asarray(state.goals)
    for t in range(steps):
        target = -1 if cube is None else cube(data, goals)
        action = np.array(_pusher()(observation(env, data, goals), target))
        if perturb is not None:
            action = np.asarray(perturb(t, action))
        step(env, data, action)
        yield data, goals


def scripted_push(env: PandaPush, key, steps: int = 100, perturb=None):
    """The control step (1-based) at which the scripted pusher first brings cube 1 within the
    goal radius of its goal (:func:`scripted_steps`), or None within `steps`."""
    for t, (data, goals) in enumerate(scripted_steps(env, key, steps, perturb)):
        if np.linalg.norm(cube_positions(env, data)[0] - goals[0]) < GOAL_RADIUS:
            return t + 1
    return None


@functools.lru_cache
def _reset(env: PandaPush):
    return jax.jit(lambda key: env.reset_env(key, env.default_params))


@functools.lru_cache
def _pusher():
    return jax.jit(scripted_action)
