"""Pure-JAX TurtleBot arena: the paper's partially observable robot domain, continuous pose,
keys, goal and a lava wall, seen through an ego-centric ray-cast camera.

``make() -> (env, params)`` gives the default layout with a 16 x 32 camera; ``make("depth")`` a
planar depth scan instead. The engine (:mod:`.core`) follows gymnax's ``Environment`` API like
the gridworld's; :mod:`.geometry` holds the ray casting; :mod:`.render` draws the arena from
above, the camera frame and rollouts; ``python -m lsts_jax.envs.turtlebot`` draws or plays it.
docs/TURTLEBOT.md has the whole picture.
"""

from .core import (ACTIONS, PREDICATES, TurtleBot, TurtleParams, TurtleState, default_params,
                   make)

__all__ = ["ACTIONS", "PREDICATES", "TurtleBot", "TurtleParams", "TurtleState",
           "default_params", "make"]
