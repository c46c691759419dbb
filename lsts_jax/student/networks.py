"""Actor-critic networks, stacked along a leading policy axis.

Every method keeps its policies (one per sub-task edge, per reward-machine state, or a single
one) as one pytree whose leaves carry a leading axis of size K. A forward pass evaluates only the
policies that can act (or train), at most a static number M of them, on the whole batch and
selects each sample's own policy with a membership matrix: at the sizes used here (K <= ~33,
small networks) that is cheaper than gathering per-sample weights, keeps one compiled program
for any choice of learner, and makes the per-policy masked update a plain `where` on the K axis.

Two torsos:
* ``mlp``: flatten -> Dense(h) -> tanh -> Dense(h) -> tanh (the fast one on CPUs; 64x64 default);
* ``cnn``: the paper's 2 conv + 2 dense (Conv 16 3x3 -> ReLU -> Conv 32 3x3 -> ReLU -> flatten ->
  Dense(h) -> ReLU -> Dense(h) -> ReLU). XLA's CPU convolutions are slow; pick per device by
  measurement (benchmarks/bench_student.py) and every figure names the network it used.
Actor and critic have separate torsos, as the authors' code does, or one shared torso
(`--shared-torso true`: about 40 % less update compute, measured in benchmarks/bench_student.py).

Recurrent policies (`--recurrent N`, for partially observable domains): a GRU cell of N units
sits between each torso and its head, so separate torsos get a GRU each and a shared torso one.
Keeping the actor's and the critic's memories apart keeps the separate-torso variant what it is
(no value gradient shapes the policy's features) and needs no choice of which torso feeds a
shared cell; the price is a second cell's compute. The network's recurrent state is the cells'
states joined on the last axis (`ActorCritic.state_size` floats; 0 for a feed-forward network,
whose state is an empty array passed through, so one code path serves both).

Initialisation: variance scaling with the scales of PureJaxRL's orthogonal init (sqrt 2 for
hidden layers, 0.01 for the policy head, 1 for the value head), drawn as truncated normals.
Orthogonal init itself needs a QR factorisation, and jaxlib's batched CPU QR deadlocked on this
2-core machine when two ran at once (both XLA pool threads waiting for each other's sub-tasks).
"""

from __future__ import annotations

from typing import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np


def scaled(gain: float):
    """Weights with the per-entry variance of an orthogonal matrix of this gain, QR-free."""
    return nn.initializers.variance_scaling(gain ** 2, "fan_in", "truncated_normal")


class _MLPTorso(nn.Module):
    hidden: Sequence[int]

    @nn.compact
    def __call__(self, x):
        for h in self.hidden:
            x = nn.tanh(nn.Dense(h, kernel_init=scaled(np.sqrt(2)))(x))
        return x


class _CNNTorso(nn.Module):
    hidden: Sequence[int]

    @nn.compact
    def __call__(self, x):
        x = nn.relu(nn.Conv(16, (3, 3), padding="SAME")(x))
        x = nn.relu(nn.Conv(32, (3, 3), padding="SAME")(x))
        x = x.reshape(x.shape[:-3] + (-1,))
        for h in self.hidden:
            x = nn.relu(nn.Dense(h)(x))
        return x


class ActorCritic(nn.Module):
    """(grid, extra, state) -> (actor output[num_actions], value, next state); the actor output
    is what the action distribution reads (student/distributions.py: logits, or mean and
    log-std). `grid` is float[H, W, C]; `extra` a float vector (agent direction, carried item,
    machine state one-hot, ...) joined after the torso (the MLP's: before it). `shared`: one
    torso under both heads, which halves the update's FLOPs (most of a CPU's time per
    interaction); the default keeps separate actor and critic torsos, as PureJaxRL and the
    authors' code do. `recurrent`: GRU units after each torso (0: none); `state` is
    float[state_size], None for a fresh memory (zeros)."""
    num_actions: int
    torso: str = "mlp"
    hidden: Sequence[int] = (64, 64)
    shared: bool = False
    recurrent: int = 0

    @property
    def state_size(self) -> int:
        return self.recurrent * (1 if self.shared else 2)

    @nn.compact
    def __call__(self, grid, extra, state=None):
        torso = {"mlp": _MLPTorso, "cnn": _CNNTorso}[self.torso]
        if state is None:
            state = jnp.zeros(grid.shape[:-3] + (self.state_size,), jnp.float32)

        def features(name, h):
            if self.torso == "mlp":
                flat = grid.reshape(grid.shape[:-3] + (-1,))
                z = torso(self.hidden, name=f"{name}_torso")(jnp.concatenate([flat, extra], -1))
            else:
                z = jnp.concatenate([torso(self.hidden, name=f"{name}_torso")(grid), extra], -1)
            if not self.recurrent:
                return z, h
            # flax's default recurrent init is orthogonal (QR): QR-free, as everywhere here
            h = nn.GRUCell(self.recurrent, recurrent_kernel_init=scaled(1.0),
                           name=f"{name}_gru")(h, z)[0]
            return h, h         # a GRU's output is its new state

        if self.shared:
            z_actor, state = features("shared", state)
            z_critic = z_actor
        else:
            h_actor, h_critic = jnp.split(state, 2, -1)
            (z_actor, h_actor), (z_critic, h_critic) = (features("actor", h_actor),
                                                        features("critic", h_critic))
            state = jnp.concatenate([h_actor, h_critic], -1)
        logits = nn.Dense(self.num_actions, kernel_init=scaled(0.01), name="actor_head")(z_actor)
        value = nn.Dense(1, kernel_init=scaled(1.0), name="critic_head")(z_critic)[..., 0]
        return logits, value, state


def init_stacked(net: ActorCritic, keys, grid_shape, extra_dim: int):
    """Parameters of len(keys) independent networks, stacked on a leading axis."""
    grid = jnp.zeros(tuple(grid_shape), jnp.float32)
    extra = jnp.zeros((extra_dim,), jnp.float32)
    return jax.vmap(lambda k: net.init(k, grid, extra))(keys)


def membership(ids, valid, policy):
    """float[M, B]: 1 where sample b acts with network m, i.e. policy[b] == ids[m] and slot m
    is in use (`valid[m]`). Selecting by this matrix instead of gathering or scattering along
    the sample axis keeps forward and backward passes dense: XLA's CPU scatters are slow."""
    return ((policy[None, :] == ids[:, None]) & valid[:, None]).astype(jnp.float32)


def apply_members(net: ActorCritic, params, grid, extra, member, state=None):
    """logits[B, A], value[B] and next recurrent state[B, S] of each sample under its own
    network, for the M stacked networks `params` (leaves [M, ...]) and `member` float[M, B] (a
    sample of no network gets zeros); `state` float[B, S] (None: fresh memories)."""
    logits, value, state = jax.vmap(net.apply, in_axes=(0, None, None, None))(
        params, grid, extra, state)
    return (jnp.einsum("mb,mba->ba", member, logits), jnp.einsum("mb,mb->b", member, value),
            jnp.einsum("mb,mbs->bs", member, state))
