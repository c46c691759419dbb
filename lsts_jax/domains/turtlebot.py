"""TurtleBot (`turtlebot`): the paper's partially observable robot domain (envs/turtlebot).

Network input. The camera image as float in [0, 1] ([H, W, 3]); with `observation="depth"` the
scan as a one-row image [1, W, 5]: depth / the arena's diagonal, then the one-hot class of what
each ray meets (wall, lava, key, goal). Extra: the held key one-hot (nothing, key 1, key 2),
which a real robot knows without looking; no pose or heading, so the task stays partially
observable. No hand-placed starts: `reset_mode` teleport is not available here. Domain option
`frames=k` stacks the last k observations on the channel axis (a feed-forward policy's memory).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ..domain import Domain, register
from ..envs.turtlebot import core as T
from .frames import stack_frames

TURTLEBOT_SPEC = "((achieve key1 or achieve key2) ; achieve goal) ensuring !lava"


def turtlebot_features(obs):
    """TurtleBot observation -> (image or scan as float[H, W, C], inventory or an empty vector)."""
    if "image" in obs:
        grid = obs["image"].astype(jnp.float32) / 255.0
    else:
        depth = (obs["depth"] / T.MAX_RANGE)[..., None]
        hit = jax.nn.one_hot(obs["hit"], len(T.CLASSES))
        grid = jnp.concatenate([depth, hit], -1)[..., None, :, :]
    extra = obs.get("inventory", jnp.zeros(grid.shape[:-3] + (0,), jnp.float32))
    return grid, extra


@register("turtlebot")
def turtlebot(observation: str = "image", height: int = 16, width: int = 32,
              inventory: bool = True, max_steps: int | None = None, frames: int = 1) -> Domain:
    """The arena with its default layout and spec; a 16 x 32 camera unless told otherwise;
    `frames` > 1: the network sees the last `frames` observations (domains/frames.py)."""
    env, params = T.make(observation, height, width, inventory=inventory, max_steps=max_steps)
    domain = Domain("turtlebot", env, params, tuple(env.predicate_names), TURTLEBOT_SPEC,
                    env.num_actions, turtlebot_features,
                    notes={"observation": observation, "height": height, "width": width,
                           "inventory": inventory})
    return stack_frames(domain, frames)
