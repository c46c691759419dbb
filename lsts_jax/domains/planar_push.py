"""Planar push (`planar_push`): Panda push's task with a point pusher in the plane, pure JAX
(envs/planar_push). The same spec, predicates, goals, allocation and reset layout as `panda`,
so a method or Student setting can be tried on the task's structure on a CPU in minutes before
it goes to MJX on a GPU (docs/PANDA.md, "Planar push")."""

from __future__ import annotations

from ..domain import Domain, register
from ..envs.planar_push import core as P
from .panda import PANDA_SPEC, STEPS_PER_SUBTASK, push_goals, vector_features


@register("planar_push", continuous=True)
def planar_push(allocated: int = STEPS_PER_SUBTASK, layout: str = "region",
                spots: bool = False) -> Domain:
    """The push-two-cubes task in the plane; ``allocated`` control steps per sub-task;
    ``layout`` ``region`` (Panda's resets) or ``touch`` (cube 1 in front of the pusher: the
    pushing without the search for the cube, envs/planar_push/core.py); ``spots`` as Panda's
    (the pushing spots in the observation, so that HER relabels the ``near`` edges too)."""
    env = P.PlanarPush(max_steps=2 * allocated, layout=layout, spots=spots)
    return Domain("planar_push", env, env.default_params, tuple(env.predicate_names),
                  PANDA_SPEC, env.num_actions, vector_features, continuous=True,
                  goals=push_goals(env, P.OBS),
                  notes={"allocated": allocated, "action": "continuous Box(2) in [-1, 1]",
                         "control_dt_s": P.CONTROL_DT, "layout": layout, "spots": env.spots})
