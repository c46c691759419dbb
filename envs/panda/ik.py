"""Damped least-squares inverse kinematics: an end-effector displacement -> arm joint targets.

Pure ``jax.numpy`` on arrays, with no MuJoCo call inside, so the same function serves the jitted
MJX environment (Jacobians from ``mjx.jac``) and any host-side check (Jacobians from
``mujoco.mj_jacSite``).

One control step solves a 6-D task, the commanded position and the held orientation (fingers
down), with the damped pseudo-inverse ``J^T (J J^T + lambda^2 I)^-1``: the damping bounds the
joint step near singular poses where the plain pseudo-inverse explodes. The arm has 7 joints for
6 task dimensions; the one-dimensional null space pulls towards the home posture, so the elbow
does not drift over a long episode. The step is linearised around the current pose, and the
environment re-solves from the measured pose every control step, so the linearisation error of
one step is corrected by the next.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax.numpy as jnp


@dataclass(frozen=True)
class IKGains:
    """damping: lambda in metres (or radians) of task error; null_gain: the fraction of the
    distance to the home posture removed per step in the null space; max_joint_step: radians a
    joint target may lead the current angle by (bounds the servo effort of one step)."""

    damping: float = 0.05
    null_gain: float = 0.2
    max_joint_step: float = 0.3


def orientation_error(rot: jnp.ndarray, target: jnp.ndarray) -> jnp.ndarray:
    """float[3]: the rotation vector (small-angle) that turns frame ``rot`` into ``target``;
    both are 3x3 matrices whose columns are the frame axes in world coordinates."""
    return 0.5 * jnp.cross(rot.T, target.T).sum(0)


def joint_step(jac: jnp.ndarray, error: jnp.ndarray, posture: jnp.ndarray,
               gains: IKGains) -> jnp.ndarray:
    """float[n] joint change for task Jacobian ``jac`` [6, n] and task error [6]; ``posture``
    [n] is the joint change the null space should follow (towards home)."""
    gram = jac @ jac.T + gains.damping ** 2 * jnp.eye(jac.shape[0])
    pinv = jnp.linalg.solve(gram, jac).T  # J^T (J J^T + lambda^2 I)^-1, gram is symmetric
    null = jnp.eye(jac.shape[1]) - pinv @ jac
    step = pinv @ error + null @ (gains.null_gain * posture)
    return jnp.clip(step, -gains.max_joint_step, gains.max_joint_step)


def joint_targets(q, q_home, low, high, ee_pos, ee_rot, jacp, jacr, target_pos, target_rot,
                  gains: IKGains | None = None):
    """Arm joint targets (float[n], within [low, high]) that move the end effector from
    (``ee_pos``, ``ee_rot``) towards (``target_pos``, ``target_rot``); ``jacp``, ``jacr`` are
    the [3, n] positional and rotational Jacobians of the end effector over the arm's joints."""
    jac = jnp.concatenate([jacp, jacr])
    error = jnp.concatenate([target_pos - ee_pos, orientation_error(ee_rot, target_rot)])
    return jnp.clip(q + joint_step(jac, error, q_home - q, gains or IKGains()), low, high)
