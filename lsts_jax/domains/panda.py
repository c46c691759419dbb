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
# Printed when a run keeps the domain's spec (trainer.py): the paper's spec is the default, but
# the arm has learnt it only through the helper spec and the preset's learner settings.
DEFAULT_SPEC_NOTE = ("note: panda's default spec is the paper's `achieve p1 ; achieve p2`, under "
                     "which the arm learnt no edge in 1e6 interactions at HER's defaults; "
                     "--preset panda runs the settings that learnt the task (LSTS: 5 of 5 "
                     "trials by 2.4e6 interactions on an H100; docs/PANDA.md)")


def vector_features(obs):
    """Vector observation [..., D] -> (grid [..., 1, 1, D], extra [..., 0]): the whole vector as a
    one-pixel image whose channels are the features. The mlp torso flattens the grid to the
    vector itself; a cnn torso sees D channels at one pixel (its convolutions act as dense
    layers); and `extra` stays free for what the task layer appends (a machine state)."""
    return obs[..., None, None, :], jnp.zeros(obs.shape[:-1] + (0,), obs.dtype)


def push_goals(env, layout: dict) -> dict[str, GoalSpec]:
    """The goal predicates of a push environment `env` (envs/panda/layout.PushEnvironment) whose
    observation is laid out as `layout` (its ``OBS``), for hindsight relabelling: ``p_i``, cube
    i's centre against goal i within GOAL_RADIUS; and where the observation holds the pushing
    spots (``env.spots``), ``near_i``, the end effector against spot i within NEAR_RADIUS. Then
    a relabelled goal i also moves spot i to where the new goal puts it (`GoalSpec.derive`),
    or ``p_i``'s relabelled observations would show a spot on the line from a goal no longer
    there. Without the spots the near predicates have no goal in the observation, and their
    edges learn from real transitions only (student/her.py)."""
    from ..envs.panda.layout import GOAL_RADIUS, NEAR_RADIUS, pushing_spots

    d = env.space_dims
    cubes, goals, ee = layout["object_pos"].start, layout["goal"].start, layout["ee_pos"]
    spots = env.obs_dim

    def part(start: int, i: int) -> slice:
        return slice(start + d * i, start + d * (i + 1))

    def refresh(i: int):
        def derive(obs):
            spot = pushing_spots(obs[..., part(cubes, i)], obs[..., part(goals, i)])
            return obs.at[..., part(spots, i)].set(spot)
        return derive if env.spots else None

    out = {}
    for i in range(2):
        cube = part(cubes, i)
        out[f"p{i + 1}"] = GoalSpec(lambda obs, c=cube: obs[..., c], part(goals, i), GOAL_RADIUS,
                                    refresh(i))
        if env.spots:
            out[f"near{i + 1}"] = GoalSpec(lambda obs: obs[..., ee], part(spots, i),
                                           NEAR_RADIUS)
    return out


@register("panda", continuous=True)
def panda(substeps: int = 8, allocated: int = STEPS_PER_SUBTASK, start: str = "push",
          gripper: str = "closed", spots: bool = True) -> Domain:
    """The push-two-cubes task; ``substeps`` physics steps of 5 ms per control step; ``start``
    the arm's reset keyframe (``home``: the end effector 0.33 m above the table; ``low``:
    0.10 m, where untrained exploration moves a cube in a few allocations, from home in none;
    ``push``: 0.02 m, pushing height, the cubes drawn clear of the fingers: docs/PANDA.md);
    ``gripper`` ``action`` (the paper's binary gripper action) or ``closed`` (blocked closed, as
    FetchPush and panda-gym's push: a scripted push with open fingers rarely moves a cube);
    ``spots`` appends both pushing spots to the observation, so that HER relabels the
    ``near`` edges too (`push_goals`).

    The defaults are the settings under which every edge the arm has learnt so far did (since
    session 41; docs/PANDA.md, "Panda's defaults"): from ``home`` with the binary gripper no
    edge was learnt in 1e6 interactions, and the spots cut ``near2`` from 1.2e6 interactions
    or more to 1.4e5. ``start=home,gripper=action,spots=false`` is the earlier default, the
    paper's arm."""
    from ..envs.panda import OBS, PandaPush  # needs mujoco + mujoco-mjx (the `mjx` extra)

    env = PandaPush(substeps=substeps, max_steps=2 * allocated, start=start, gripper=gripper,
                    spots=spots)
    return Domain("panda", env, env.default_params, tuple(env.predicate_names), PANDA_SPEC,
                  env.num_actions, vector_features, continuous=True, goals=push_goals(env, OBS),
                  notes={"allocated": allocated, "action": "continuous Box(4) in [-1, 1]",
                         "cpu_warning": CPU_WARNING, "default_spec_note": DEFAULT_SPEC_NOTE,
                         "substeps": substeps, "control_dt_s": env.control_dt,
                         "start": start, "gripper": gripper, "spots": env.spots})
