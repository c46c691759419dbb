"""Planar push: Panda push's task in the plane, with a point pusher instead of the arm and a
quasi-static contact rule instead of a physics engine. Pure JAX, no MuJoCo: it steps thousands
of environments a second on a CPU, so the HER Student and the methods can be tried on the
manipulation task's structure (sparse goals, relabelling with the cubes' achieved positions,
exploration that must touch a cube) where MJX is too slow (docs/PANDA.md, "Planar push").

``make() -> (env, params)``; the engine (:mod:`.core`) follows gymnax's ``Environment`` API.
"""

from .core import (ACHIEVED_GOAL, DESIRED_GOAL, OBS, OBS_DIM, PREDICATES, PlanarParams,
                   PlanarPush, PlanarState, make)

__all__ = ["ACHIEVED_GOAL", "DESIRED_GOAL", "OBS", "OBS_DIM", "PREDICATES", "PlanarParams",
           "PlanarPush", "PlanarState", "make"]
