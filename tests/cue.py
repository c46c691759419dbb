"""A memory task for recurrent Student tests: a cue seen once, an answer asked for later.

At reset a cue (0 or 1) is drawn; the first observation shows it, the next `delay` - 1 show
nothing, and the one after them (step `delay`) only says "answer now". The action taken at that
step (0 or 1) is the answer and ends the episode: `correct` holds if it matches the cue, `wrong`
otherwise; actions before it do nothing. Observation: float[3], (cue is 0, cue is 1, answer now)
as a [1, 3, 1] grid. A feed-forward policy sees the same input at every answer step whatever the
cue, so it is right half the time at best; a policy with memory can be always right.
"""

import jax
import jax.numpy as jnp
from flax import struct

from lsts_jax.domain import Domain


@struct.dataclass
class CueState:
    cue: jax.Array      # int32: 0 or 1
    t: jax.Array        # int32: steps taken
    answer: jax.Array   # int32: -1 until the answer step, then the action taken


@struct.dataclass
class CueParams:
    delay: int = struct.field(pytree_node=False, default=3)


class Cue:
    predicate_names = ("correct", "wrong")

    def reset(self, key, params):
        s = CueState(jax.random.bernoulli(key).astype(jnp.int32), jnp.int32(0), jnp.int32(-1))
        return self.get_obs(s, params), s

    def get_obs(self, state, params):
        first = state.t == 0
        return jnp.array([first & (state.cue == 0), first & (state.cue == 1),
                          state.t == params.delay], jnp.float32)

    def step_env(self, key, state, action, params):
        answering = state.t == params.delay
        s = CueState(state.cue, state.t + 1,
                     jnp.where(answering, action, state.answer).astype(jnp.int32))
        return self.get_obs(s, params), s, jnp.float32(0), answering, {}

    def labels(self, state, params):
        given = state.answer >= 0
        return jnp.array([given & (state.answer == state.cue), given & (state.answer != state.cue)])


def cue_domain(delay=3):
    return Domain("cue", Cue(), CueParams(delay), Cue.predicate_names, "achieve correct", 2,
                  lambda obs: (obs.reshape(1, 3, 1), jnp.zeros((0,), jnp.float32)))
