"""Panda push (`panda`): a 7-DoF arm on MuJoCo MJX pushes two cubes to their targets, the paper's
manipulation domain (envs/panda, docs/PANDA.md).

Spec `achieve p1 ; achieve p2`; 50 control steps allocated per sub-task (``notes["allocated"]``,
the run's ``--allocated`` decides). The action is continuous, Box(4) in [-1, 1] (end-effector
displacement and gripper), so ``num_actions`` is the action's dimension and the domain needs a
continuous-control Student. MuJoCo and MJX (the ``mjx`` extra) are imported inside the factory,
so the registry imports, and lists `panda`, without them.
"""

from __future__ import annotations

import jax.numpy as jnp

from ..domain import Domain, GoalSpec, register

PANDA_SPEC = "achieve p1 ; achieve p2"
STEPS_PER_SUBTASK = 50
CPU_WARNING = ("panda on a CPU is very slow: MJX compiles a control step in about a minute and "
               "steps a vmapped batch at a few control steps per second (docs/PANDA.md); use a "
               "GPU, or keep it small: --trials 1 --num-envs 2 --budget 2e3")


def vector_features(obs):
    """Vector observation [..., D] -> (grid [..., 1, 1, D], extra [..., 0]): the whole vector as a
    one-pixel image whose channels are the features. The mlp torso flattens the grid to the
    vector itself; a cnn torso sees D channels at one pixel (its convolutions act as dense
    layers); and `extra` stays free for what the task layer appends (a machine state)."""
    return obs[..., None, None, :], jnp.zeros(obs.shape[:-1] + (0,), obs.dtype)


def cube_goals(achieved: slice, desired: slice, dim: int, radius: float) -> dict[str, GoalSpec]:
    """``p1``, ``p2`` for hindsight relabelling: cube i's position (the i-th `dim` floats of the
    observation's achieved-goal slice) against goal i (the matching floats of its desired-goal
    slice), within `radius`."""
    def goal(i: int) -> GoalSpec:
        mine = slice(achieved.start + dim * i, achieved.start + dim * (i + 1))
        return GoalSpec(lambda obs: obs[..., mine],
                        slice(desired.start + dim * i, desired.start + dim * (i + 1)), radius)
    return {f"p{i + 1}": goal(i) for i in range(2)}


@register("panda", continuous=True)
def panda(substeps: int = 8, allocated: int = STEPS_PER_SUBTASK, start: str = "home",
          gripper: str = "action") -> Domain:
    """The push-two-cubes task; ``substeps`` physics steps of 5 ms per control step; ``start``
    the arm's reset keyframe (``home``: the end effector 0.33 m above the table; ``low``:
    0.10 m, where untrained exploration moves a cube in a few allocations, from home in none;
    ``push``: 0.02 m, pushing height, the cubes drawn clear of the fingers: docs/PANDA.md);
    ``gripper`` ``action`` (the paper's binary gripper action) or ``closed`` (blocked closed, as
    FetchPush and panda-gym's push: a scripted push with open fingers rarely moves a cube)."""
    from ..envs.panda import PandaPush  # needs mujoco + mujoco-mjx (the `mjx` extra)
    from ..envs.panda.core import ACHIEVED_GOAL, DESIRED_GOAL
    from ..envs.panda.layout import GOAL_RADIUS

    env = PandaPush(substeps=substeps, max_steps=2 * allocated, start=start, gripper=gripper)
    return Domain("panda", env, env.default_params, tuple(env.predicate_names), PANDA_SPEC,
                  env.num_actions, vector_features, continuous=True,
                  goals=cube_goals(ACHIEVED_GOAL, DESIRED_GOAL, 3, GOAL_RADIUS),
                  notes={"allocated": allocated, "action": "continuous Box(4) in [-1, 1]",
                         "cpu_warning": CPU_WARNING,
                         "substeps": substeps, "control_dt_s": env.control_dt,
                         "start": start, "gripper": gripper})
