"""Action distributions of the PPO Student: what the actor head's output means.

``Categorical`` (discrete domains): the head gives logits over the actions.
``SquashedGaussian`` (continuous domains, actions in [-1, 1]^A): the head gives a mean and a
log standard deviation per dimension; u ~ N(mean, std) and the environment gets tanh(u). The
trajectory stores u, not tanh(u), so that log-probabilities are recomputed exactly:
log pi(a) = log N(u) - sum log(1 - tanh(u)^2). The entropy bonus uses the Gaussian's entropy
(the squashed one has no closed form; this is the usual stand-in).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

LOG_STD_RANGE = (-5.0, 2.0)


class Categorical:
    def __init__(self, num_actions: int):
        self.head_size = num_actions
        self.action_shape = ()

    def sample(self, key, out):
        # jax.random.categorical, not episodes.draw: with the inverse-CDF draw PPO learnt the
        # whole-task corridor of tests/test_student.py in 2 of 4 seeds, with this in 4 of 4.
        action = jax.random.categorical(key, out)
        return action, self.log_prob(out, action)

    def log_prob(self, out, action):
        return jnp.take_along_axis(jax.nn.log_softmax(out), action[..., None], -1)[..., 0]

    def entropy(self, out):
        logp = jax.nn.log_softmax(out)
        return -(jnp.exp(logp) * logp).sum(-1)

    def env_action(self, action):
        return action


class SquashedGaussian:
    def __init__(self, action_dim: int):
        self.dim = action_dim
        self.head_size = 2 * action_dim
        self.action_shape = (action_dim,)

    def _split(self, out):
        mean, log_std = jnp.split(out, 2, axis=-1)
        return mean, jnp.clip(log_std, *LOG_STD_RANGE)

    def sample(self, key, out):
        mean, log_std = self._split(out)
        u = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)
        return u, self.log_prob(out, u)

    def log_prob(self, out, u):
        mean, log_std = self._split(out)
        z = (u - mean) / jnp.exp(log_std)
        gauss = -0.5 * (z ** 2 + jnp.log(2 * jnp.pi)) - log_std
        squash = jnp.log(1.0 - jnp.tanh(u) ** 2 + 1e-6)
        return (gauss - squash).sum(-1)

    def entropy(self, out):
        _, log_std = self._split(out)
        return (log_std + 0.5 * (1.0 + jnp.log(2 * jnp.pi))).sum(-1)

    def env_action(self, u):
        return jnp.tanh(u)


def for_domain(domain):
    """The distribution a domain's actions need."""
    if getattr(domain, "continuous", False):
        return SquashedGaussian(domain.num_actions)
    return Categorical(domain.num_actions)
