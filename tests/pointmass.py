"""A 2-D point mass with goals in its observation: the continuous toy domain of the HER tests.

The agent moves in the box [-1, 1]^2; the action is a velocity in [-1, 1]^2, times `speed` per
step (the position is clipped to the box). Two goals are drawn uniformly in the box at every
reset, and the agent starts uniformly in it. Observation: float32[6] = position, goal 1, goal 2.

Predicates: `reached` (within `radius` of goal 1), `reached2` (within `radius` of goal 2), `east`
(x > 0.8: a predicate with no goal in the observation, so its edges train without relabelling).
`goals` tells hindsight relabelling that `reached` and `reached2` compare the position with the
goal slices 2:4 and 4:6, by the same strict test as the labels.
"""

import jax
import jax.numpy as jnp
from flax import struct

from lsts_jax.domain import Domain, GoalSpec
from lsts_jax.domains.panda import vector_features

GOAL1, GOAL2 = slice(2, 4), slice(4, 6)


@struct.dataclass
class PointState:
    pos: jax.Array     # float32[2]
    goals: jax.Array   # float32[2, 2]
    time: jax.Array


@struct.dataclass
class PointParams:
    speed: float = struct.field(pytree_node=False, default=0.2)
    radius: float = struct.field(pytree_node=False, default=0.1)


def position(obs):
    return obs[..., 0:2]


class PointMass:
    predicate_names = ("reached", "reached2", "east")

    def reset(self, key, params):
        points = jax.random.uniform(key, (3, 2), minval=-1.0, maxval=1.0)
        s = PointState(points[0], points[1:], jnp.int32(0))
        return self.get_obs(s, params), s

    def get_obs(self, state, params=None):
        return jnp.concatenate([state.pos, state.goals.ravel()]).astype(jnp.float32)

    def step_env(self, key, state, action, params):
        move = params.speed * jnp.clip(jnp.asarray(action, jnp.float32), -1.0, 1.0)
        s = state.replace(pos=jnp.clip(state.pos + move, -1.0, 1.0), time=state.time + 1)
        return self.get_obs(s, params), s, jnp.float32(0), jnp.bool_(False), {}

    def labels(self, state, params):
        dist = jnp.linalg.norm(state.goals - state.pos[None], axis=-1)
        return jnp.concatenate([dist < params.radius, state.pos[:1] > 0.8])


def pointmass_domain(spec="achieve reached", speed=0.2, radius=0.1):
    params = PointParams(speed, radius)
    goals = {"reached": GoalSpec(position, GOAL1, radius),
             "reached2": GoalSpec(position, GOAL2, radius)}
    return Domain("pointmass", PointMass(), params, PointMass.predicate_names, spec, 2,
                  vector_features, goals=goals, continuous=True)
