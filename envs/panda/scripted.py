"""A hand-written pushing policy: observation -> action, pure ``jax.numpy`` (jit / vmap it).

For demonstrations (the CLI's GIFs) and as evidence that the task is solvable with this
controller, not as a baseline. It works on the first cube that is not yet at its goal: rise to
a safe height, travel above the pushing spot behind the cube, descend, then push along the line
from the cube to its goal, steering the end effector back onto that line. Everything is read from
the observation (:data:`.core.OBS`), so it holds no memory between steps.
"""

from __future__ import annotations

import jax.numpy as jnp

from .core import OBS
from .layout import BEHIND, CUBE_HALF, GOAL_RADIUS, MAX_DISPLACEMENT

TRAVEL_Z = 0.08       # height for moving over the cubes (their tops are at 0.04)
ALIGNED = 0.02        # horizontal distance to the pushing spot that counts as in place
PUSH_Z = CUBE_HALF    # end-effector height while pushing (fingertips 1 cm above the table)
LOW = 0.035           # below this height the end effector is at pushing height
PUSH_STEP = 0.01      # metres per control step while pushing: faster pushes strike the light
                      # cube hard enough to send it sliding past its goal (tried: 2 and 5 cm)


def scripted_action(obs: jnp.ndarray, target=-1) -> jnp.ndarray:
    """float[4] in [-1, 1]: displacement towards this step's waypoint, gripper closed. The
    waypoint: on the push line behind the cube and low, 1 cm further along the line; above the
    pushing spot, the spot; anywhere else, up to travel height, then over to above the spot.
    `target` (0 or 1) names the cube to push, as a sub-task's policy would; -1, its own rule:
    cube 1 until it is well inside its goal radius, then cube 2."""
    ee = obs[OBS["ee_pos"]]
    cubes = obs[OBS["object_pos"]].reshape(2, 3)
    goals = obs[OBS["goal"]].reshape(2, 3)
    first_done = jnp.where(target < 0, jnp.linalg.norm(cubes[0] - goals[0]) < 0.6 * GOAL_RADIUS,
                           target == 1)
    cube = jnp.where(first_done, cubes[1], cubes[0])
    goal = jnp.where(first_done, goals[1], goals[0])
    line = (goal - cube).at[2].set(0.0)
    direction = line / jnp.maximum(jnp.linalg.norm(line), 1e-6)
    spot = (cube - BEHIND * direction).at[2].set(PUSH_Z)
    along = jnp.dot(ee - cube, direction)
    across = (ee - cube - along * direction).at[2].set(0.0)  # offset from the push line
    behind = (jnp.linalg.norm(across) < ALIGNED) & (along < -CUBE_HALF) & (ee[2] < LOW)
    remaining = jnp.linalg.norm(line)
    push = (ee + jnp.minimum(PUSH_STEP, remaining) * direction - across).at[2].set(PUSH_Z)
    above_spot = jnp.linalg.norm((ee - spot)[:2]) < ALIGNED
    travel = jnp.where(ee[2] < TRAVEL_Z - 0.02, ee.at[2].set(TRAVEL_Z), spot.at[2].set(TRAVEL_Z))
    waypoint = jnp.where(behind, push, jnp.where(above_spot, spot, travel))
    move = jnp.clip((waypoint - ee) / MAX_DISPLACEMENT, -1.0, 1.0)
    return jnp.concatenate([move, jnp.ones(1)])
