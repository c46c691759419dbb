"""QRM under PPO, the policy-bank variant (BASELINES.md, QRM (B)): counterfactual relabelling.

The view is a `MachineView` with one policy (actor and critic head) per reward-machine state; the
machine state picks the head that acts. Every real step (s, a, labels, s') is relabelled for
every head u as if the machine were in u: reward r(u, labels) (the whole-task reward when
delta(u, labels) accepts), next head delta(u, labels), and an end where the counterfactual
machine accepts or rejects (or the real episode ends). Each head gets GAE along its own
counterfactual successors, A[t, u] = d[t, u] + gamma lambda A[t+1, delta(u, l_t)], and its own
clipped surrogate with the ratio of its new to its old probability of the taken action; the loss
is the sum over heads of each head's mean. With `qrm_is` the surrogate is also weighted by
min(1, pi_u(a|s) / pi_behaviour(a|s)) (truncated importance weight against the head that acted).
Accepting and sink heads never act and are not trained. All heads learn from every step, which is
QRM's point; the price is evaluating every head on every sample.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .ppo import Student


class QRMStudent(Student):
    def __init__(self, domain, view, config, importance_weight: bool = False, **kwargs):
        if config.recurrent:
            raise ValueError("QRM relabels single steps for every head, which a recurrent "
                             "policy's memory does not allow: use a feed-forward network")
        super().__init__(domain, view, config, **kwargs)
        self.importance_weight = importance_weight
        dead = view.accepting | view.sink
        self.live_heads = ~dead                 # bool[U]: heads that can act and learn

    def _step_record(self, moved, terminated) -> dict:
        labels = jax.vmap(self.domain.labels)(moved.env_state)
        return {"valuation": jnp.sum(labels * self.view.weights, -1),
                "terminated": terminated, "t_seg": moved.t_seg}

    def _all_heads(self, params, grid, extra):
        """logits [U, N, A] and values [U, N] of every head on a batch."""
        return jax.vmap(self.net.apply, in_axes=(0, None, None))(params, grid, extra)[:2]

    def _targets(self, params, plan, traj, last_slots, last_rnn_state) -> dict:
        cfg, view = self.cfg, self.view
        t_len, n = traj["action"].shape
        grid = traj["grid"].reshape((t_len * n,) + traj["grid"].shape[2:])
        extra = traj["extra"].reshape(t_len * n, -1)
        logits, value = self._all_heads(params, grid, extra)
        logp = jnp.take_along_axis(jax.nn.log_softmax(logits),
                                   traj["action"].reshape(1, -1, 1), -1)[..., 0]
        value = value.T.reshape(t_len, n, -1)                      # [T, B, U]
        last_grid, last_extra = jax.vmap(self.features)(last_slots)
        last_value = self._all_heads(params, last_grid, last_extra)[1].T   # [B, U]

        nxt = view.delta[:, traj["valuation"]].transpose(1, 2, 0)  # [T, B, U]: delta(u, l_t)
        heads = jnp.arange(self.num_policies)
        accepted = view.accepting[nxt] & ~view.accepting[heads]
        reward = jnp.where(accepted, 1.0 - 0.9 * traj["t_seg"][..., None] / view.horizon, 0.0)
        ends = (traj["terminated"] | traj["episode_done"]
                | (traj["t_seg"] >= view.horizon))[..., None]
        done = view.accepting[nxt] | view.sink[nxt] | ends
        notdone = 1.0 - done.astype(jnp.float32)

        def back(carry, x):
            adv_next, v_next = carry
            r, v, nd, succ = x
            follow = lambda a: jnp.take_along_axis(a, succ, -1)  # noqa: E731 - the u' column
            delta = r + cfg.gamma * nd * follow(v_next) - v
            adv = delta + cfg.gamma * cfg.gae_lambda * nd * follow(adv_next)
            return (adv, v), adv

        _, adv = jax.lax.scan(back, (jnp.zeros_like(last_value), last_value),
                              (reward, value, notdone, nxt), reverse=True, unroll=cfg.unroll)
        return {"adv": adv, "target": adv + value, "head_value": value,
                "head_logp": logp.T.reshape(t_len, n, -1)}

    def _loss(self, params, batch, ids, valid):
        cfg = self.cfg
        chosen = jax.tree.map(lambda p: p[ids], params)
        logits, value = self._all_heads(chosen, batch["grid"], batch["extra"])  # [M, B, .]
        logp_all = jax.nn.log_softmax(logits)
        logp = jnp.take_along_axis(logp_all, batch["action"][None, :, None], -1)[..., 0]
        pick = lambda x: x[:, ids].T  # noqa: E731 - [B, U] -> [M, B] for the learners
        adv, target, old_v, old_logp = (pick(batch[k]) for k in
                                        ("adv", "target", "head_value", "head_logp"))
        mask = (valid & self.live_heads[ids]).astype(jnp.float32)[:, None]
        count = jnp.maximum(mask * adv.shape[1], 1.0)               # [M, 1]
        adv = (adv - adv.mean(1, keepdims=True)) / (adv.std(1, keepdims=True) + 1e-8)
        ratio = jnp.exp(logp - old_logp)
        pg = -jnp.minimum(ratio * adv, jnp.clip(ratio, 1 - cfg.clip, 1 + cfg.clip) * adv)
        if self.importance_weight:
            pg = pg * jnp.minimum(1.0, jnp.exp(old_logp - batch["logp"][None, :]))
        v_clip = old_v + jnp.clip(value - old_v, -cfg.clip, cfg.clip)
        vf = 0.5 * jnp.maximum((value - target) ** 2, (v_clip - target) ** 2)
        ent = -(jnp.exp(logp_all) * logp_all).sum(-1)
        per_sample = pg + cfg.vf_coef * vf - cfg.ent_coef * ent
        return jnp.sum(mask * per_sample / count)

