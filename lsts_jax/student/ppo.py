"""The Student: PPO over a stack of K policies, trained in compiled chunks of x interactions.

`Student(domain, view, config)` builds two pure functions:

* ``init(key) -> carry`` for one trial (vmap it over trials: `init_trials`);
* ``train_chunk(carry, plan) -> (carry, stats)``: ``config.updates_per_chunk`` rounds of
  (rollout of ``rollout_len`` steps in ``num_envs`` environments, then PPO epochs), i.e.
  x = updates_per_chunk * rollout_len * num_envs interactions per trial; `train_trials` is its
  jitted vmap over the trial axis.

Per-policy masked update: every transition carries the policy that acted and the task it served
(the view's: an edge, or the policy itself), and whether the plan trains that task (``learn``);
the loss weights each sample by ``learn / count[policy]`` (each trainable policy gets the mean
loss of its own learning samples), gradients are clipped per policy, Adam runs per policy
(vmapped optimiser state), and parameters and optimiser state of frozen policies are kept
bit-identical with a `where` on the policy axis. Which policies train is data (the plan), so
changing the learner never recompiles. Statistics (`Stats`, the outcome windows) are per task:
with one policy per edge tasks and policies coincide; a shared task-conditioned policy (TSCL)
still gives the Teacher each edge's numbers.

Recurrent policies (``recurrent`` > 0, a GRU after each torso: networks.py): each env's
recurrent state lives in the carry (``Carry.rnn_state``) and is zeroed wherever the acting
policy's segment ends (a new episode, the next edge of a chain walk) or another policy takes
over, and when a new plan restarts the episodes: one policy's memory never reaches another, and
every segment starts from the same blank memory whether it is a chain's prefix or its learner.
The update is backpropagation through time over the whole rollout: minibatches are whole env
sequences (``num_envs / minibatches`` envs each, all ``rollout_len`` steps), and the loss re-runs
the GRU along them from the state each env had at the rollout's start, with the rollout's resets.
With ``recurrent = 0`` the state is an empty array and every program computes what it did before.

Defaults and their sources: gamma 0.99, GAE lambda 0.95, clip 0.2, value coefficient 0.5,
entropy 0.01, 4 epochs x 4 minibatches, lr 2.5e-4, grad norm 0.5 (PureJaxRL's tuned PPO, the
common baseline); the paper's appendix values (GAE 0.95, lr 1e-3, entropy 1e-3) and the authors'
(Monte-Carlo returns normalised per batch, entropy 0.01) are configurations, see `PPOConfig`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import jax
import jax.numpy as jnp
import optax
from flax import struct

from ..episodes import Plan, ring_push
from .distributions import for_domain
from .networks import ActorCritic, apply_members, init_stacked, membership

ADVANTAGES = ("gae", "mc")


@dataclass(frozen=True)
class PPOConfig:
    num_envs: int = 16            # environments per trial
    rollout_len: int = 128        # steps per environment between updates
    updates_per_chunk: int = 1    # x = updates_per_chunk * rollout_len * num_envs
    epochs: int = 4
    minibatches: int = 4
    lr: float = 2.5e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip: float = 0.2
    vf_coef: float = 0.5
    ent_coef: float = 0.01
    max_grad_norm: float = 0.5
    advantage: str = "gae"        # "gae" | "mc" (the authors': normalised Monte-Carlo returns)
    torso: str = "mlp"            # "mlp" | "cnn" (the paper's 2 conv + 2 dense)
    hidden: tuple[int, ...] = (64, 64)
    shared_torso: bool = False    # one torso under actor and critic (networks.py)
    recurrent: int = 0            # GRU units after each torso; 0: feed-forward (networks.py)
    window: int = 100             # per-policy outcome window (the convergence test's W)
    unroll: int = 1               # loop bodies per iteration of every scan (rollout, advantages,
                                  # minibatches): a GPU pays per iteration, a CPU compiles longer

    def __post_init__(self):
        if self.advantage not in ADVANTAGES:
            raise ValueError(f"advantage must be one of {ADVANTAGES}, got {self.advantage!r}")
        if self.torso not in ("mlp", "cnn"):
            raise ValueError(f"torso must be 'mlp' or 'cnn', got {self.torso!r}")
        if (self.num_envs * self.rollout_len) % self.minibatches:
            raise ValueError("num_envs * rollout_len must be divisible by minibatches")
        if self.unroll < 1:
            raise ValueError(f"unroll must be a positive integer, got {self.unroll}")
        if self.recurrent < 0:
            raise ValueError(f"recurrent must be 0 or a positive GRU size, got {self.recurrent}")
        if self.recurrent and self.num_envs % self.minibatches:
            raise ValueError("a recurrent policy's minibatches are whole env sequences: "
                             "num_envs must be divisible by minibatches")

    @property
    def chunk_interactions(self) -> int:
        return self.updates_per_chunk * self.rollout_len * self.num_envs

    @property
    def network(self) -> str:
        """How results name the network: torso, widths, the GRU, whether the torso is shared."""
        return (f"{self.torso} {list(self.hidden)}" + (f" gru {self.recurrent}" if self.recurrent
                                                       else "")
                + (" shared" if self.shared_torso else ""))

    def to_dict(self) -> dict:
        return asdict(self)


@struct.dataclass
class Carry:
    params: dict
    opt_state: tuple
    slots: object          # Slot with a leading env axis
    rnn_state: jax.Array   # float[num_envs, S]: each env's recurrent state (S = 0: none)
    memory: object         # the view's per-trial memory (reached-state buffer)
    key: jax.Array
    outcomes: jax.Array    # bool[num_tasks, W]: last W segment outcomes per task
    out_head: jax.Array    # int32[num_tasks]: segments recorded per task (ever)
    interactions: jax.Array  # int32: all env steps of this trial so far
    plan: Plan             # the plan of the last chunk: a new plan restarts the episodes



@struct.dataclass
class Stats:
    """Per trial, per task (the view's num_tasks axis) unless said otherwise, for one chunk."""
    segments: jax.Array        # segments ended
    successes: jax.Array
    return_sum: jax.Array      # summed rewards of those segments' steps
    learner_steps: jax.Array   # scalar: steps taken by trainable policies
    prefix_steps: jax.Array    # scalar: steps of frozen policies (chain walks)
    eval_steps: jax.Array      # scalar: steps of an evaluation plan (no training)
    episodes: jax.Array        # scalar
    episode_successes: jax.Array  # scalar


class Student:
    checkpoint_reference = None   # what checkpoints store leaves against, besides the run's
                                  # start (lsts_jax.checkpoints): nothing here
    # carry fields (leaves [trials, policies, ...]) that only a policy's own training reads:
    # a checkpoint stores a frozen policy's as they began (Teacher.frozen, trainer.py)
    training_state = ("opt_state",)

    def __init__(self, domain, view, config: PPOConfig, max_learners: int | None = None,
                 max_acting: int | None = None):
        """`max_learners`: at most how many policies a plan trains at once (1 for LSTS);
        `max_acting`: at most how many can act in one plan (for LSTS the graph's depth: a route
        plus its learner edge). Rollouts evaluate only the acting policies' networks and the
        update only the learners', which is what makes both cheap when K is large. A plan
        training more than `max_learners` policies trains only the first ones; a plan with more
        than `max_acting` acting policies is refused (`check_plans`)."""
        self.domain, self.view, self.cfg = domain, view, config
        self.dist = for_domain(domain)
        self.net = ActorCritic(self.dist.head_size, config.torso, tuple(config.hidden),
                               config.shared_torso, config.recurrent)
        self.tx = optax.adam(config.lr, eps=1e-5)
        obs, _ = domain.reset(jax.random.PRNGKey(0))
        grid, extra = domain.features(obs)
        self.grid_shape = grid.shape
        self.extra_dim = extra.shape[-1] + view.extra_dim
        self.num_policies, self.num_tasks = view.num_policies, view.num_tasks
        self.max_learners = min(max_learners or view.num_policies, view.num_policies)
        self.max_acting = min(max_acting or view.num_policies, view.num_policies)

    # ------------------------------------------------------------------ set-up
    def init_params(self, keys):
        """Stacked parameters for trials `keys` (int[T, 2]) -> leaves [T, K, ...], from one
        flat vmap over the T * K networks."""
        k = self.num_policies
        flat = jax.vmap(lambda kk: jax.random.split(kk, k))(keys).reshape(-1, keys.shape[-1])
        params = init_stacked(self.net, flat, self.grid_shape, self.extra_dim)
        return jax.tree.map(lambda x: x.reshape((keys.shape[0], k) + x.shape[1:]), params)

    def init(self, key, plan: Plan, params) -> Carry:
        """The carry of one trial around given stacked parameters (leaves [K, ...])."""
        k_mem, k_env, k_run = jax.random.split(key, 3)
        memory = self.view.init_memory(k_mem)
        slots = jax.vmap(self.view.reset, in_axes=(0, None, None))(
            jax.random.split(k_env, self.cfg.num_envs), plan, memory)
        k = self.num_tasks
        rnn_state = jnp.zeros((self.cfg.num_envs, self.net.state_size), jnp.float32)
        return Carry(params, jax.vmap(self.tx.init)(params), slots, rnn_state, memory, k_run,
                     jnp.zeros((k, self.cfg.window), bool), jnp.zeros(k, jnp.int32),
                     jnp.int32(0), plan)

    def restart_if_replanned(self, carry: Carry, plan: Plan) -> Carry:
        """Fresh episodes when the plan differs from the last chunk's, so that every step of a
        chunk serves its own plan (no frozen leftovers of the previous learner), with fresh
        recurrent states (the HER Student's carry, which shares this, has none)."""
        same = jax.tree.reduce(jnp.logical_and, jax.tree.map(
            lambda a, b: jnp.all(a == b), carry.plan, plan))
        key, k_reset = jax.random.split(carry.key)
        fresh = jax.vmap(self.view.reset, in_axes=(0, None, None))(
            jax.random.split(k_reset, self.cfg.num_envs), plan, carry.memory)
        slots = jax.tree.map(lambda old, new: jnp.where(same, old, new), carry.slots, fresh)
        carry = carry.replace(slots=slots, key=key, plan=plan)
        if isinstance(carry, Carry):
            carry = carry.replace(rnn_state=jnp.where(same, carry.rnn_state, 0.0))
        return carry

    def features(self, slot):
        grid, extra = self.domain.features(slot.obs)
        return grid.astype(jnp.float32), jnp.concatenate(
            [extra.astype(jnp.float32), self.view.extra(slot)], -1)

    # ------------------------------------------------------------------ rollout
    def check_plans(self, plans: Plan) -> None:
        """Refuse plans (a leading trial axis) that let more than `max_acting` policies act:
        their extra policies would act with a zero network, silently. Jitted: TSCL replans
        every step, and the eager vmap took about 5 ms, half of a teacher step's host time."""
        if not hasattr(self, "_most_acting"):
            self._most_acting = jax.jit(lambda p: jax.vmap(self.view.acting)(p).sum(-1).max())
        most = int(self._most_acting(plans))
        if most > self.max_acting:
            raise RuntimeError(f"a plan lets {most} policies act, more than this method's "
                               f"max_acting={self.max_acting}")

    def _acting(self, params, plan: Plan):
        """(the networks of the policies that can act under `plan`, their ids, slots in use)."""
        ids, valid = _first_true(self.view.acting(plan), self.max_acting)
        return jax.tree.map(lambda p: p[ids], params), ids, valid

    def _act(self, acting, slots, rnn_state):
        """Network input, acting policy, logits, value and next recurrent state of a batch of
        slots with recurrent states `rnn_state`."""
        params, ids, valid = acting
        grid, extra = jax.vmap(self.features)(slots)
        pol = jax.vmap(self.view.policy)(slots)
        logits, value, rnn_state = apply_members(self.net, params, grid, extra,
                                                 membership(ids, valid, pol), rnn_state)
        return grid, extra, pol, logits, value, rnn_state

    def _advance(self, plan: Plan, memory, slots, env_action, k_env, k_task, k_reset):
        """One env step of every slot and the task layer's bookkeeping: (memory, slots after
        the step before any reset, next slots, StepInfo, terminated). Shared by every Student
        (the HER one too), each with its own way of choosing `env_action`."""
        n = self.cfg.num_envs
        obs, state, term = jax.vmap(self.domain.step)(jax.random.split(k_env, n),
                                                       slots.env_state, env_action)
        moved, info = jax.vmap(self.view.after_step, in_axes=(0, 0, 0, 0, 0, None))(
            jax.random.split(k_task, n), slots, state, obs, term, plan)
        memory = self.view.remember(memory, slots, info, moved)
        fresh = jax.vmap(self.view.reset, in_axes=(0, None, None))(
            jax.random.split(k_reset, n), plan, memory)
        done = info.episode_done
        nxt = jax.tree.map(lambda f, m: jnp.where(done.reshape(done.shape + (1,) * (m.ndim - 1)),
                                                  f, m), fresh, moved)
        return memory, moved, nxt, info, term

    def _env_step(self, acting, plan: Plan, memory, slots, rnn_state, key):
        k_act, k_env, k_task, k_reset = jax.random.split(key, 4)
        grid, extra, pol, logits, value, rnn_state = self._act(acting, slots, rnn_state)
        action, logp = self.dist.sample(k_act, logits)
        memory, moved, nxt, info, term = self._advance(plan, memory, slots,
                                                       self.dist.env_action(action),
                                                       k_env, k_task, k_reset)
        # a blank memory for the next step where this segment ended or another policy acts next
        reset = info.seg_done | (jax.vmap(self.view.policy)(nxt) != pol)
        rnn_state = jnp.where(reset[:, None], 0.0, rnn_state)
        task = jax.vmap(self.view.task)(slots)
        trans = dict(grid=grid, extra=extra, policy=pol, task=task, learn=plan.trainable[task],
                     action=action, logp=logp, value=value,
                     reward=info.reward, done=info.seg_done, success=info.seg_success,
                     episode_done=info.episode_done, episode_success=info.episode_success,
                     reset=reset,
                     **self._step_record(moved, term))
        return memory, nxt, rnn_state, trans

    def _step_record(self, moved, terminated) -> dict:
        """What a subclass's update needs of each step beyond PPO's (QRM: the labels)."""
        return {}

    def rollout(self, params, plan, memory, slots, rnn_state, key):
        """rollout_len steps of every env -> (memory, slots, recurrent states, trajectory
        [T, num_envs, ...]); `traj["reset"]`: the state was zeroed after that step."""
        acting = self._acting(params, plan)

        def body(c, k):
            memory, slots, rnn_state, trans = self._env_step(acting, plan, *c, k)
            return (memory, slots, rnn_state), trans
        (memory, slots, rnn_state), traj = jax.lax.scan(
            body, (memory, slots, rnn_state), jax.random.split(key, self.cfg.rollout_len),
            unroll=self.cfg.unroll)
        return memory, slots, rnn_state, traj

    # ------------------------------------------------------------------ update
    def _targets(self, params, plan, traj, last_slots, last_rnn_state) -> dict:
        """Per-sample training targets: {"adv", "target"} ([T, B]); segments end at `done`
        (no bootstrap)."""
        cfg = self.cfg
        last_value = self._act(self._acting(params, plan), last_slots, last_rnn_state)[4]
        notdone = 1.0 - traj["done"].astype(jnp.float32)
        lam = cfg.gae_lambda if cfg.advantage == "gae" else 1.0

        def back(carry, x):
            adv_next, v_next, g_next = carry
            r, v, nd = x
            delta = r + cfg.gamma * v_next * nd - v
            adv = delta + cfg.gamma * lam * nd * adv_next
            g = r + cfg.gamma * nd * g_next
            return (adv, v, g), (adv, g)

        zero = jnp.zeros_like(last_value)
        _, (adv, ret) = jax.lax.scan(back, (zero, last_value, last_value),
                                     (traj["reward"], traj["value"], notdone), reverse=True,
                                     unroll=cfg.unroll)
        if cfg.advantage == "gae":
            return {"adv": adv, "target": adv + traj["value"]}
        # the authors' variant: returns normalised per policy over its learning samples,
        # A = G_norm - V
        pol = traj["policy"]
        mean, std = _per_policy_moments(ret.reshape(-1), pol.reshape(-1),
                                        traj["learn"].reshape(-1), self.num_policies)
        g = (ret - mean[pol]) / (std[pol] + 1e-8)
        return {"adv": g - traj["value"], "target": g}

    def _learners(self, trainable):
        """(ids of up to max_learners trainable policies, which of those slots are in use, the
        mask of the policies actually trained)."""
        ids, valid = _first_true(trainable, self.max_learners)
        return ids, valid, jnp.zeros(self.num_policies, bool).at[ids].max(valid)

    def _forward(self, params, batch, member):
        """logits and values of a minibatch's samples under the M networks `params` (`member`:
        float[M, B]). A recurrent Student's minibatch is whole env sequences ([b, T, ...], its
        samples env by env) and each env's state at the rollout's start (`rnn_state`): the GRU
        re-runs along them with the rollout's resets, so the gradient flows back through time
        over the whole rollout, not just one step from a stored state."""
        if not self.cfg.recurrent:
            return apply_members(self.net, params, batch["grid"], batch["extra"], member)[:2]
        b, t = batch["reset"].shape
        time_major = lambda x: jnp.swapaxes(x, 0, 1)  # noqa: E731 - [b, T, ...] <-> [T, b, ...]

        def step(rnn_state, x):
            grid, extra, reset, m = x
            logits, value, rnn_state = apply_members(self.net, params, grid, extra, m, rnn_state)
            return jnp.where(reset[:, None], 0.0, rnn_state), (logits, value)

        xs = (time_major(batch["grid"]), time_major(batch["extra"]), time_major(batch["reset"]),
              member.reshape(-1, b, t).transpose(2, 0, 1))
        _, (logits, value) = jax.lax.scan(step, batch["rnn_state"], xs, unroll=self.cfg.unroll)
        return time_major(logits).reshape(b * t, -1), time_major(value).reshape(-1)

    def _samples(self, minibatch):
        """A minibatch as flat samples: a recurrent Student's env sequences, env by env."""
        if not self.cfg.recurrent:
            return minibatch
        size = minibatch["policy"].size
        return {name: x.reshape((size,) + x.shape[2:]) for name, x in minibatch.items()
                if name != "rnn_state"}

    def _loss(self, params, minibatch, ids, valid):
        cfg = self.cfg
        # Only the learners' networks run: gather them, evaluate, and let autodiff scatter
        # their gradients back onto the stacked parameters. member[m, b]: sample b is learner
        # m's; every per-learner statistic is a masked sum over the sample axis.
        batch = self._samples(minibatch)
        member = membership(ids, valid, batch["policy"]) * batch["learn"]
        count = jnp.maximum(member.sum(1), 1.0)
        chosen = jax.tree.map(lambda p: p[ids], params)
        logits, value = self._forward(chosen, minibatch, member)
        logp = self.dist.log_prob(logits, batch["action"])
        mean = (member * batch["adv"]).sum(1) / count
        std = jnp.sqrt((member * (batch["adv"] - mean[:, None]) ** 2).sum(1) / count)
        adv = ((batch["adv"] - mean[:, None]) / (std[:, None] + 1e-8) * member).sum(0)
        ratio = jnp.exp(logp - batch["logp"])
        pg = -jnp.minimum(ratio * adv, jnp.clip(ratio, 1 - cfg.clip, 1 + cfg.clip) * adv)
        v_clip = batch["value"] + jnp.clip(value - batch["value"], -cfg.clip, cfg.clip)
        vf = 0.5 * jnp.maximum((value - batch["target"]) ** 2, (v_clip - batch["target"]) ** 2)
        ent = self.dist.entropy(logits)
        per_sample = pg + cfg.vf_coef * vf - cfg.ent_coef * ent
        return jnp.sum(member * per_sample / count[:, None])

    def _minibatch_source(self, per_sample, traj, first_rnn_state):
        """(data, units): minibatches take `units` rows of every entry of `data`. Feed-forward:
        the rollout's samples ([T * num_envs, ...]). Recurrent: its env sequences, env-major
        ([num_envs, T, ...]), with the resets and each env's first recurrent state."""
        if not self.cfg.recurrent:
            units = self.cfg.rollout_len * self.cfg.num_envs
            return {name: x.reshape((units,) + x.shape[2:])
                    for name, x in per_sample.items()}, units
        data = {name: jnp.swapaxes(x, 0, 1) for name, x in per_sample.items()}
        data.update(reset=jnp.swapaxes(traj["reset"], 0, 1), rnn_state=first_rnn_state)
        return data, self.cfg.num_envs

    def update(self, params, opt_state, traj, first_rnn_state, last_slots, last_rnn_state,
               plan: Plan, key):
        """PPO epochs on one rollout: `traj` from `rollout`, which started from recurrent
        states `first_rnn_state` and ended at `last_slots`, `last_rnn_state`."""
        cfg = self.cfg
        ids, valid, trainable = self._learners(self.view.trainable(plan))
        per_sample = {name: traj[name] for name in ("grid", "extra", "policy", "action", "logp",
                                                    "value")}
        per_sample["learn"] = traj["learn"].astype(jnp.float32)
        per_sample.update(self._targets(params, plan, traj, last_slots, last_rnn_state))
        data, units = self._minibatch_source(per_sample, traj, first_rnn_state)

        def minibatch(c, idx):
            params, opt_state = c
            batch = jax.tree.map(lambda x: x[idx], data)
            grads = jax.grad(self._loss)(params, batch, ids, valid)
            grads = _clip_per_policy(grads, cfg.max_grad_norm)
            updates, new_opt = jax.vmap(self.tx.update)(grads, opt_state, params)
            new_params = optax.apply_updates(params, updates)
            keep = lambda new, old: jnp.where(  # noqa: E731 - frozen policies stay identical
                trainable.reshape((-1,) + (1,) * (old.ndim - 1)), new, old)
            return (jax.tree.map(keep, new_params, params),
                    jax.tree.map(keep, new_opt, opt_state)), None

        def epoch(c, k):
            idx = jax.random.permutation(k, units).reshape(cfg.minibatches, -1)
            return jax.lax.scan(minibatch, c, idx, unroll=cfg.unroll)[0], None

        (params, opt_state), _ = jax.lax.scan(epoch, (params, opt_state),
                                              jax.random.split(key, cfg.epochs),
                                              unroll=cfg.unroll)
        return params, opt_state

    # ------------------------------------------------------------------ the chunk
    def train_chunk(self, carry: Carry, plan: Plan, train: bool = True):
        """One chunk of rollouts and updates; `train=False` only acts (evaluation)."""
        k = self.num_tasks
        carry = self.restart_if_replanned(carry, plan)

        def one_update(c, _):
            key, k_roll, k_upd = jax.random.split(c.key, 3)
            memory, slots, rnn_state, traj = self.rollout(c.params, plan, c.memory, c.slots,
                                                          c.rnn_state, k_roll)
            if train:
                params, opt_state = self.update(c.params, c.opt_state, traj, c.rnn_state, slots,
                                                rnn_state, plan, k_upd)
            else:
                params, opt_state = c.params, c.opt_state
            task = traj["task"].reshape(-1)
            done = traj["done"].reshape(-1)
            succ = traj["success"].reshape(-1)
            outcomes, head = ring_push(c.outcomes, c.out_head, task, done, succ, k)
            steps = jnp.float32(task.shape[0])
            learner = jnp.sum(traj["learn"]).astype(jnp.float32) if train else 0.0
            stats = Stats(
                segments=jax.ops.segment_sum(done.astype(jnp.float32), task, k),
                successes=jax.ops.segment_sum(succ.astype(jnp.float32), task, k),
                return_sum=jax.ops.segment_sum(traj["reward"].reshape(-1), task, k),
                learner_steps=jnp.float32(learner),
                prefix_steps=(steps - learner) if train else jnp.float32(0),
                eval_steps=jnp.float32(0) if train else steps,
                episodes=traj["episode_done"].sum().astype(jnp.float32),
                episode_successes=traj["episode_success"].sum().astype(jnp.float32))
            c = Carry(params, opt_state, slots, rnn_state, memory, key, outcomes, head,
                      c.interactions + task.shape[0], plan)
            return c, stats

        carry, stats = jax.lax.scan(one_update, carry, None, self.cfg.updates_per_chunk)
        return carry, jax.tree.map(lambda x: x.sum(0), stats)

    # ------------------------------------------------------------------ trials as a batch axis
    def init_trials(self, keys, plans):
        """Carries of len(keys) trials (a leading trial axis), one per key (compiled once per
        Student and trial count)."""
        if not hasattr(self, "_init_trials"):
            def go(keys, plans):
                k_par, k_rest = jax.vmap(jax.random.split, out_axes=1)(keys)
                return jax.vmap(self.init)(k_rest, plans, self.init_params(k_par))
            self._init_trials = jax.jit(go)
        return self._init_trials(keys, plans)

    def compiled_chunk(self, train: bool = True, sharding=None):
        """jit(vmap(train_chunk)) over the trial axis; one compile per (shapes, train). A
        training chunk donates its carry; an evaluation chunk leaves it to training. Under a
        trial `sharding` (lsts_jax.sharding) everything enters and leaves sharded the same
        way: left to itself XLA hands some outputs back replicated, and the next call, its
        inputs placed differently, compiled the whole program a second time."""
        placed = {} if sharding is None else {"in_shardings": sharding,
                                              "out_shardings": sharding}
        return jax.jit(jax.vmap(lambda c, p: self.train_chunk(c, p, train)),
                       donate_argnums=0 if train else (), **placed)


def _first_true(mask, size):
    """(the first `size` indices where `mask` holds, padded with 0; which of them are real)."""
    ids = jnp.nonzero(mask, size=size, fill_value=0)[0]
    return ids, jnp.arange(size) < mask.sum()


def _per_policy_moments(x, policy, mask, k):
    w = mask.astype(jnp.float32)
    n = jnp.maximum(jax.ops.segment_sum(w, policy, k), 1.0)
    mean = jax.ops.segment_sum(w * x, policy, k) / n
    var = jax.ops.segment_sum(w * (x - mean[policy]) ** 2, policy, k) / n
    return mean, jnp.sqrt(var)


def _clip_per_policy(grads, max_norm):
    sq = sum(jnp.sum(g.reshape(g.shape[0], -1) ** 2, axis=1) for g in jax.tree.leaves(grads))
    scale = jnp.minimum(1.0, max_norm / (jnp.sqrt(sq) + 1e-6))
    return jax.tree.map(lambda g: g * scale.reshape((-1,) + (1,) * (g.ndim - 1)), grads)
