"""The off-policy Student: DDPG + hindsight experience replay (HER), SAC + HER as an option.

`HERStudent(domain, view, config)` has the interface of the PPO `Student` (student/ppo.py), so
the trainer and the Teachers drive it unchanged: ``init_trials(keys, plans)``,
``train_chunk(carry, plan, train)`` -> (carry, `Stats`), ``compiled_chunk(train)`` (jit of the
trial vmap, carry donated), ``check_plans``, ``cfg.chunk_interactions``; the carry has the
fields the trainer reads (``outcomes``, ``out_head``, ``interactions``, ``plan``). It inherits
the task-layer plumbing of `Student` (plan restarts, plan checks, acting / learner selection,
the trial vmap) and replaces the learner.

A chunk is ``cycles_per_chunk`` cycles of (``rollout_len`` steps in ``num_envs`` environments,
written to the replay buffer; then ``batches_per_cycle`` gradient steps of ``batch_size``
samples per learner; then a polyak update of the learners' target networks), the shape of
OpenAI baselines' HER epochs.

**K policies, per-policy learning.** Actors, critics, targets, optimiser states and observation
normalisers are stacked on a leading K axis (one policy per edge, as in ppo.py). Each
transition carries the policy that acted. A cycle gathers the plan's learners (at most
``max_learners``), samples each learner's batch from its own transitions only, updates them and
scatters them back: frozen policies are never touched, so they stay bit-identical, and the
update costs the learners' networks only. Which policies learn is data: no recompiles. Frozen
policies (chain-mode prefix walks) and evaluation act without exploration noise, and so do
the last ``greedy_envs`` envs of a trial while training, when set: then only their segments fill
the convergence test's window (the actor's success, not the explorer's; `HERConfig`).

**Learning signal.** Baselines' sparse reward, from the success test: 0 on the step that
succeeds (terminal), -1 on every other step. A failure that no goal change could undo (a broken
constraint, a sibling's predicate, a terminal hazard) is terminal with the return of never
succeeding, -1 / (1 - gamma), so that failing is never cheaper than trying; running out of the
allocation is a time limit, bootstrapped through (the observation has no clock). Q lies in
[-1 / (1 - gamma), 0] as in baselines (their clip_return), which keeps their action_l2 and
learning rates meaningful: with a 0 / 1 reward the same action_l2 = 1 outweighed Q's gradient
and the actor learned to stand still. Sooner is better, as with the view's
``1 - 0.9 t / allocated``; the Teacher's signal is unchanged: `Stats` carry the view's rewards.

**Replay buffer** (per trial, on device): a time-major ring of ``S x num_envs`` transitions, row
= time mod S, so a segment (one edge's sub-task episode) is a contiguous run of rows of one
column. Each transition stores the absolute time of its segment's first step (now - t_seg), and
``last[r, e]`` holds the latest stored step of the segment that began at row r: the 'future'
strategy draws the relabelling step uniformly from [now, last] of the transition's own segment,
in-progress segments included. A segment whose first row was overwritten (only the oldest
ones) relabels with its own next state.

**Relabelling** (HER's 'future', probability 1 - 1/(1 + replay_k)) applies to edges whose reach
predicate is one goal predicate, i.e. an atom that the domain describes in ``Domain.goals``
(`GoalSpec`: achieved(obs), the desired slice of obs, the threshold). Only then is the sub-task
"make achieved equal desired", so that writing a later achieved goal into the desired slice
(`GoalSpec.substitute`, which also refreshes what the observation derives from the goal)
gives a transition of the same task with a known reward. A compound reach (``p1 & p2``,
``p1 | near2``), a predicate with no goal in the observation (Panda's ``near1``, the end
effector at a spot derived from the cube, unless the ``spots`` option writes the spots out),
and whole-task views (MachineView: the policy's task is the whole formula) have no such
substitution; those policies learn from their real transitions. The
relabelled success keeps the real step's other facts: constraints and siblings' predicates are
evaluated on the real state, so a step that failed that way stays a failure.

**Observation normalisation** as baselines: per policy running mean / std of the network input
(clipped to +-clip_obs, std >= norm_eps), inputs normalised and clipped to +-norm_clip; the
statistics count each cycle's fresh transitions of the learners (baselines count relabelled
ones; here the relabelled goals are achieved goals, of the same range).

Defaults (`HERConfig`) and sources: OpenAI baselines' HER (baselines/her/experiment/config.py,
Plappert et al. 2018): 3 x 256 ReLU layers, actor and critic lr 1e-3, polyak 0.95, action l2
1.0, clip_obs 200, norm_eps 0.01, norm_clip 5, 40 batches of 256 per cycle, random_eps 0.3,
noise_eps 0.2, 'future' with replay_k 4, gamma = 1 - 1/T (0.98 for the 50-step sub-tasks of
the Panda domain), clip_return. Scaled down: the buffer (2^17 transitions per trial, not 1e6:
ten trials share one device) and a rollout of 16 environments x 50 steps per cycle (baselines:
2 per MPI worker x 50). SAC (Haarnoija et al. 2018): twin critics, tanh-squashed Gaussian
actor, entropy temperature tuned to -dim(A), here started at 0.1 (the rewards are at most 1).
"""

from __future__ import annotations

import functools
from dataclasses import asdict, dataclass

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct

from ..episodes import GraphView, Plan, ring_push
from ..spec.ast import Atom
from .networks import membership
from .ppo import Stats, Student

ALGOS = ("ddpg", "sac")


@dataclass(frozen=True)
class HERConfig:
    algo: str = "ddpg"            # "ddpg" (the paper's) | "sac"
    num_envs: int = 16            # environments per trial
    rollout_len: int = 50         # steps per environment per cycle
    cycles_per_chunk: int = 5     # x = cycles_per_chunk * rollout_len * num_envs
    batches_per_cycle: int = 40   # gradient steps per cycle (baselines n_batches)
    # gradient steps between polyak updates of the targets (a divisor of batches_per_cycle);
    # 0: one update per cycle, after all batches_per_cycle steps (baselines'), so that more
    # envs per cycle mean fewer target updates per interaction
    target_every: int = 0
    batch_size: int = 256         # per learner
    buffer_size: int = 2 ** 17    # transitions per trial (baselines: 1e6)
    replay_k: int = 4             # 'future' relabels with probability 1 - 1 / (1 + replay_k)
    gamma: float = 0.98           # 1 - 1 / T for T = 50
    polyak: float = 0.95
    lr_actor: float = 1e-3
    lr_critic: float = 1e-3
    action_l2: float = 1.0        # DDPG: penalty on the actor's mean squared action
    noise_eps: float = 0.2        # DDPG: Gaussian action noise (std, fraction of max action)
    random_eps: float = 0.3       # DDPG: probability of a uniformly random action
    clip_return: bool = True      # DDPG: targets clipped to [-1 / (1 - gamma), 0]
    sac_init_alpha: float = 0.1   # SAC: initial entropy temperature
    clip_obs: float = 200.0
    norm_clip: float = 5.0
    norm_eps: float = 0.01
    hidden: tuple[int, ...] = (256, 256, 256)
    window: int = 100             # per-policy outcome window (the convergence test's W)
    # envs (the last ones of each trial) that act with the actor's own action while training;
    # when > 0, only their segments fill the convergence test's window, so that the test asks
    # whether the policy (the actor, as the paper's criterion says) reaches the edge's goal,
    # not whether it does so under exploration noise: on the arm a stray uniform action beside
    # a cube knocks it off its line, and a scripted pusher explored that way reaches its goal
    # in 41 % of layouts against 97 % (benchmarks/panda_noise_ceiling.py). Their transitions are
    # replayed as every other env's. 0: every env explores and fills the window (baselines')
    greedy_envs: int = 0

    def __post_init__(self):
        if self.algo not in ALGOS:
            raise ValueError(f"algo must be one of {ALGOS}, got {self.algo!r}")
        if not 0 <= self.greedy_envs < self.num_envs:
            raise ValueError(f"greedy_envs must lie in [0, num_envs) (one env at least "
                             f"explores), got {self.greedy_envs} of {self.num_envs}")
        if self.buffer_rows < self.rollout_len:
            raise ValueError("buffer_size must hold at least num_envs * rollout_len transitions")
        if self.target_every < 0 or (self.target_every
                                     and self.batches_per_cycle % self.target_every):
            raise ValueError(f"target_every must be 0 or divide batches_per_cycle "
                             f"({self.batches_per_cycle}), got {self.target_every}")

    @property
    def buffer_rows(self) -> int:
        """S: time steps the ring keeps per environment, a multiple of rollout_len (every cycle
        writes one contiguous block)."""
        return self.buffer_size // (self.num_envs * self.rollout_len) * self.rollout_len

    @property
    def future_p(self) -> float:
        return 1.0 - 1.0 / (1.0 + self.replay_k)

    @property
    def chunk_interactions(self) -> int:
        return self.cycles_per_chunk * self.rollout_len * self.num_envs

    @property
    def exploring(self) -> np.ndarray:
        """bool[num_envs]: the envs that explore while training (all but the greedy ones)."""
        return np.arange(self.num_envs) < self.num_envs - self.greedy_envs

    def to_dict(self) -> dict:
        return asdict(self)


# ---------------------------------------------------------------------------------- networks
class _MLP(nn.Module):
    hidden: tuple[int, ...]

    @nn.compact
    def __call__(self, x):
        for h in self.hidden:
            x = nn.relu(nn.Dense(h)(x))
        return x


class Actor(nn.Module):
    """x -> action in [-1, 1]^A (deterministic), or (mean, log_std) of the pre-tanh Gaussian."""
    num_actions: int
    hidden: tuple[int, ...]
    gaussian: bool = False

    @nn.compact
    def __call__(self, x):
        z = _MLP(self.hidden)(x)
        if not self.gaussian:
            return jnp.tanh(nn.Dense(self.num_actions)(z))
        mean, log_std = jnp.split(nn.Dense(2 * self.num_actions)(z), 2, -1)
        return mean, jnp.clip(log_std, -5.0, 2.0)


class Critic(nn.Module):
    """(x, a) -> Q[..., heads]: `heads` independent critics (SAC's twin)."""
    hidden: tuple[int, ...]
    heads: int = 1

    @nn.compact
    def __call__(self, x, a):
        z = jnp.concatenate([x, a], -1)
        return jnp.concatenate([nn.Dense(1)(_MLP(self.hidden)(z)) for _ in range(self.heads)],
                               -1)


# ---------------------------------------------------------------------------------- exploration
def ddpg_exploration(mu, key, cfg: HERConfig):
    """DDPG's exploring action around the actor's ``mu`` [..., A]: with probability
    ``random_eps`` a uniform action, else ``mu`` plus Gaussian noise of std ``noise_eps``,
    clipped to [-1, 1] (baselines HER)."""
    k_noise, k_pick, k_uniform = jax.random.split(key, 3)
    noisy = jnp.clip(mu + cfg.noise_eps * jax.random.normal(k_noise, mu.shape), -1.0, 1.0)
    uniform = jax.random.uniform(k_uniform, mu.shape, minval=-1.0, maxval=1.0)
    pick = jax.random.uniform(k_pick, mu.shape[:-1] + (1,)) < cfg.random_eps
    return jnp.where(pick, uniform, noisy)


# ---------------------------------------------------------------------------------- algorithms
class _DDPG:
    """Deterministic actor and one critic, both with target copies (baselines' HER)."""
    targets = ("actor", "critic")

    def __init__(self, cfg: HERConfig, num_actions: int):
        self.cfg, self.num_actions = cfg, num_actions
        self.actor = Actor(num_actions, tuple(cfg.hidden))
        self.critic = Critic(tuple(cfg.hidden))
        self.tx = {"actor": optax.adam(cfg.lr_actor), "critic": optax.adam(cfg.lr_critic)}

    def init(self, key, x):
        k_a, k_c = jax.random.split(key)
        return {"actor": self.actor.init(k_a, x),
                "critic": self.critic.init(k_c, x, jnp.zeros(self.num_actions))}

    def act(self, actor_params, x, key, explore):
        """pi(x); where `explore`: Gaussian noise, or with random_eps a uniform action."""
        cfg = self.cfg
        mu = self.actor.apply(actor_params, x)
        return jnp.where(explore[..., None], ddpg_exploration(mu, key, cfg), mu)

    def loss(self, params, target, batch, key):
        """Critic TD loss plus actor loss; each part moves only its own network (the other's
        parameters enter through stop_gradient), so one gradient serves both optimisers."""
        cfg = self.cfg
        x, x2 = batch["x"], batch["x2"]
        q2 = self.critic.apply(target["critic"], x2, self.actor.apply(target["actor"], x2))[..., 0]
        y = batch["reward"] + cfg.gamma * (1.0 - batch["done"]) * q2
        y = jax.lax.stop_gradient(jnp.clip(y, -1.0 / (1.0 - cfg.gamma), 0.0)
                                  if cfg.clip_return else y)
        q = self.critic.apply(params["critic"], x, batch["action"])[..., 0]
        pi = self.actor.apply(params["actor"], x)
        q_pi = self.critic.apply(jax.lax.stop_gradient(params["critic"]), x, pi)[..., 0]
        return (jnp.mean((q - y) ** 2) - jnp.mean(q_pi)
                + cfg.action_l2 * jnp.mean(pi ** 2))


class _SAC:
    """Tanh-squashed Gaussian actor, twin critics with targets, a tuned entropy temperature."""
    targets = ("critic",)

    def __init__(self, cfg: HERConfig, num_actions: int):
        self.cfg, self.num_actions = cfg, num_actions
        self.actor = Actor(num_actions, tuple(cfg.hidden), gaussian=True)
        self.critic = Critic(tuple(cfg.hidden), heads=2)
        self.target_entropy = -float(num_actions)
        self.tx = {"actor": optax.adam(cfg.lr_actor), "critic": optax.adam(cfg.lr_critic),
                   "log_alpha": optax.adam(cfg.lr_actor)}

    def init(self, key, x):
        k_a, k_c = jax.random.split(key)
        return {"actor": self.actor.init(k_a, x),
                "critic": self.critic.init(k_c, x, jnp.zeros(self.num_actions)),
                "log_alpha": jnp.log(jnp.float32(self.cfg.sac_init_alpha))}

    def _sample(self, actor_params, x, key):
        """(tanh-squashed sample, its log-density with the tanh correction)."""
        mean, log_std = self.actor.apply(actor_params, x)
        u = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)
        a = jnp.tanh(u)
        logp = jnp.sum(-0.5 * ((u - mean) / jnp.exp(log_std)) ** 2 - log_std
                       - 0.5 * jnp.log(2 * jnp.pi) - jnp.log(1.0 - a ** 2 + 1e-6), -1)
        return a, logp

    def act(self, actor_params, x, key, explore):
        """A sample where `explore`, else the squashed mean."""
        sample, _ = self._sample(actor_params, x, key)
        mode = jnp.tanh(self.actor.apply(actor_params, x)[0])
        return jnp.where(explore[..., None], sample, mode)

    def loss(self, params, target, batch, key):
        """Twin-critic soft TD loss, actor loss and temperature loss (each part moves only its
        own parameters, as in `_DDPG.loss`)."""
        cfg, sg = self.cfg, jax.lax.stop_gradient
        k_next, k_pi = jax.random.split(key)
        x, x2 = batch["x"], batch["x2"]
        alpha = jnp.exp(sg(params["log_alpha"]))
        a2, logp2 = self._sample(sg(params["actor"]), x2, k_next)
        v2 = self.critic.apply(target["critic"], x2, a2).min(-1) - alpha * logp2
        y = sg(batch["reward"] + cfg.gamma * (1.0 - batch["done"]) * v2)
        q = self.critic.apply(params["critic"], x, batch["action"])
        a_pi, logp = self._sample(params["actor"], x, k_pi)
        q_pi = self.critic.apply(sg(params["critic"]), x, a_pi).min(-1)
        return (jnp.mean(jnp.sum((q - y[:, None]) ** 2, -1)) + jnp.mean(alpha * logp - q_pi)
                - jnp.mean(params["log_alpha"] * sg(logp + self.target_entropy)))


# ---------------------------------------------------------------------------------- state
@struct.dataclass
class Replay:
    """One trial's transitions, time-major: leaves of `data` are [S, E, ...] (module
    docstring). data: obs, next_obs, vx / next_vx (the view's extra input), action, policy,
    success, spoiled (failed whatever the goal), start (absolute time of the segment's first
    step)."""
    data: dict
    last: jax.Array   # int32[S, E]: latest absolute time of the segment that began at row r
    head: jax.Array   # int32: rows written, i.e. the absolute time of the next row


@struct.dataclass
class HERCarry:
    params: dict           # {"actor", "critic"(, "log_alpha")}: leaves [K, ...]
    target: dict           # target copies of the algorithm's `targets`
    opt_state: dict        # one Adam state per entry of params
    norm: dict             # observation normaliser: count [K], sum [K, D], sumsq [K, D]
    replay: Replay
    slots: object          # Slot with a leading env axis
    memory: object         # the view's per-trial memory (reached-state buffer)
    key: jax.Array
    outcomes: jax.Array    # bool[K, W]: last W segment outcomes per policy
    out_head: jax.Array    # int32[K]: segments recorded per policy (ever)
    interactions: jax.Array  # int32: all env steps of this trial so far
    plan: Plan             # the plan of the last chunk: a new plan restarts the episodes


def cycle_stats(traj, plan: Plan, train: bool, k: int) -> Stats:
    """`Stats` of one rollout (leaves [T, E]) of K policies under `plan`."""
    pol = traj["policy"].reshape(-1)
    done = traj["done"].reshape(-1).astype(jnp.float32)
    succ = traj["success"].reshape(-1).astype(jnp.float32)
    steps = jnp.float32(pol.shape[0])
    learner = jnp.sum(plan.trainable[pol]).astype(jnp.float32) if train else jnp.float32(0)
    return Stats(segments=jax.ops.segment_sum(done, pol, k),
                 successes=jax.ops.segment_sum(succ, pol, k),
                 return_sum=jax.ops.segment_sum(traj["reward"].reshape(-1), pol, k),
                 learner_steps=learner,
                 prefix_steps=steps - learner if train else jnp.float32(0),
                 eval_steps=jnp.float32(0) if train else steps,
                 episodes=traj["episode_done"].sum().astype(jnp.float32),
                 episode_successes=traj["episode_success"].sum().astype(jnp.float32))


def _time_limit(view) -> int:
    """Steps after which a segment is cut (a time limit, not a failure of the task)."""
    return view.allocated if isinstance(view, GraphView) else view.horizon


class HERStudent(Student):
    training_state = ("opt_state", "target")    # the replay is one ring for every policy

    def __init__(self, domain, view, config: HERConfig, max_learners: int | None = None,
                 max_acting: int | None = None):
        """As `Student`: `max_learners` policies train at once at most, `max_acting` act at
        once at most (`check_plans`). Student.__init__ is not called: it builds PPO's network
        and optimiser; the inherited methods need only the attributes set here."""
        if not domain.continuous:
            raise ValueError(f"the HER Student needs continuous actions; domain {domain.name!r} "
                             "has discrete ones: use the PPO Student")
        if view.num_policies != view.num_tasks:
            raise ValueError("the HER Student relabels goals per policy and needs one policy per "
                             "edge: use --tscl-policy per_edge")
        self.domain, self.view, self.cfg = domain, view, config
        self.num_policies = view.num_policies
        self.max_learners = min(max_learners or view.num_policies, view.num_policies)
        self.max_acting = min(max_acting or view.num_policies, view.num_policies)
        self.algo = (_DDPG if config.algo == "ddpg" else _SAC)(config, domain.num_actions)
        self.time_limit = _time_limit(view)
        if config.buffer_rows <= self.time_limit:
            raise ValueError(f"the replay buffer keeps {config.buffer_rows} steps per "
                             f"environment, not more than a segment's {self.time_limit}: "
                             "raise buffer_size")
        self.goal_specs, self.edge_goal = self._goal_edges()
        obs, _ = domain.reset(jax.random.PRNGKey(0))
        self.input_dim = self._input(obs, jnp.zeros(view.extra_dim)).shape[-1]

    def _goal_edges(self):
        """(the distinct GoalSpecs used, int32[K]: each policy's index into them or -1): the
        edges whose reach predicate is one goal predicate (module docstring)."""
        goals = self.domain.goals or {}
        names: list[str] = []
        edge_goal = np.full(self.num_policies, -1, np.int32)
        edges = self.view.graph.edges if isinstance(self.view, GraphView) else ()
        for k, edge in enumerate(edges):
            if isinstance(edge.reach, Atom) and edge.reach.name in goals:
                if edge.reach.name not in names:
                    names.append(edge.reach.name)
                edge_goal[k] = names.index(edge.reach.name)
        return [goals[n] for n in names], edge_goal

    def relabelled_policies(self) -> np.ndarray:
        """bool[K]: the policies whose transitions are relabelled."""
        return self.edge_goal >= 0

    # ------------------------------------------------------------------ inputs
    def _input(self, obs, vx):
        """The network input of one observation: features flattened, then the view's extra."""
        grid, extra = self.domain.features(obs)
        return jnp.concatenate([grid.reshape(-1).astype(jnp.float32),
                                extra.astype(jnp.float32), vx.astype(jnp.float32)])

    def _normalise(self, norm, x):
        cfg = self.cfg
        x = jnp.clip(x, -cfg.clip_obs, cfg.clip_obs)
        n = jnp.maximum(norm["count"], 1.0)
        mean = norm["sum"] / n
        var = norm["sumsq"] / n - mean ** 2
        std = jnp.where(norm["count"] > 0, jnp.sqrt(jnp.maximum(var, cfg.norm_eps ** 2)), 1.0)
        return jnp.clip((x - mean) / std, -cfg.norm_clip, cfg.norm_clip)

    def _count(self, norm, x, ids, valid, policy):
        """Normaliser statistics of the learners `ids` (leaves [M, ...]) plus their own inputs
        among `x` [N, D] (acted by `policy` [N])."""
        x = jnp.clip(x, -self.cfg.clip_obs, self.cfg.clip_obs)
        member = membership(ids, valid, policy)
        return {"count": norm["count"] + member.sum(1), "sum": norm["sum"] + member @ x,
                "sumsq": norm["sumsq"] + member @ x ** 2}

    # ------------------------------------------------------------------ set-up
    def init_params(self, keys):
        """Stacked networks for trials `keys` (int[T, 2]) -> leaves [T, K, ...]."""
        k = self.num_policies
        flat = jax.vmap(lambda kk: jax.random.split(kk, k))(keys).reshape(-1, keys.shape[-1])
        x = jnp.zeros(self.input_dim)
        params = jax.vmap(lambda kk: self.algo.init(kk, x))(flat)
        return jax.tree.map(lambda a: a.reshape((keys.shape[0], k) + a.shape[1:]), params)

    def _empty_replay(self, slots) -> Replay:
        s, n = self.cfg.buffer_rows, self.cfg.num_envs
        vx = jax.vmap(self.view.extra)(slots)
        obs = jnp.zeros_like(slots.obs)
        like = {"obs": obs, "next_obs": obs, "vx": vx, "next_vx": vx,
                "action": jnp.zeros((n, self.domain.num_actions), jnp.float32),
                "policy": jnp.zeros(n, jnp.int32), "success": jnp.zeros(n, bool),
                "spoiled": jnp.zeros(n, bool), "start": jnp.full(n, -1, jnp.int32)}
        data = jax.tree.map(lambda a: jnp.broadcast_to(a, (s,) + a.shape), like)
        return Replay(data, jnp.full((s, n), -1, jnp.int32), jnp.int32(0))

    @staticmethod
    def checkpoint_reference(initial: HERCarry, carry: HERCarry) -> HERCarry:
        """`initial` with the replay's next_obs / next_vx replaced by the next row's obs / vx
        (trial-batched host carries): what a checkpoint stores them against
        (lsts_jax.checkpoints), equal except where a segment ended or at the ring's head."""
        data = carry.replay.data
        ahead = {f"next_{n}": np.roll(data[n], -1, axis=1) for n in ("obs", "vx")}
        return initial.replace(replay=initial.replay.replace(
            data=initial.replay.data | ahead))

    def init(self, key, plan: Plan, params) -> HERCarry:
        """The carry of one trial around given stacked networks (leaves [K, ...])."""
        k_mem, k_env, k_run = jax.random.split(key, 3)
        memory = self.view.init_memory(k_mem)
        slots = jax.vmap(self.view.reset, in_axes=(0, None, None))(
            jax.random.split(k_env, self.cfg.num_envs), plan, memory)
        k, d = self.num_policies, self.input_dim
        opt = {name: jax.vmap(self.algo.tx[name].init)(p) for name, p in params.items()}
        norm = {"count": jnp.zeros(k), "sum": jnp.zeros((k, d)), "sumsq": jnp.zeros((k, d))}
        return HERCarry(params, {n: params[n] for n in self.algo.targets}, opt, norm,
                        self._empty_replay(slots), slots, memory, k_run,
                        jnp.zeros((k, self.cfg.window), bool), jnp.zeros(k, jnp.int32),
                        jnp.int32(0), plan)

    # ------------------------------------------------------------------ rollout
    def _actions(self, acting, x, policy, key, explore):
        """Each sample's action under its own policy's actor (acting: the gathered actors and
        normalisers of the plan's acting policies, their ids, slots in use)."""
        nets, ids, valid = acting
        actions = jax.vmap(lambda p, n: self.algo.act(p, self._normalise(n, x), key, explore))(
            nets["actor"], nets["norm"])
        return jnp.einsum("mb,mba->ba", membership(ids, valid, policy), actions)

    def _collect_step(self, acting, plan: Plan, memory, slots, key, train: bool):
        k_act, k_step = jax.random.split(key)
        vx = jax.vmap(self.view.extra)(slots)
        x = jax.vmap(self._input)(slots.obs, vx)
        pol = jax.vmap(self.view.policy)(slots)
        explore = ~slots.prefix & train & jnp.asarray(self.cfg.exploring)
        action = self._actions(acting, x, pol, k_act, explore)
        memory, moved, nxt, info, term = self._advance(plan, memory, slots, action,
                                                       *jax.random.split(k_step, 3))
        timeout = (slots.t_seg + 1 >= self.time_limit) & ~term
        spoiled = info.seg_done & ~info.seg_success & ~timeout
        trans = {"obs": slots.obs, "next_obs": moved.obs, "vx": vx,
                 "next_vx": jax.vmap(self.view.extra)(moved), "x": x, "action": action,
                 "policy": pol, "t_seg": slots.t_seg, "reward": info.reward,
                 "done": info.seg_done, "success": info.seg_success, "spoiled": spoiled,
                 "episode_done": info.episode_done, "episode_success": info.episode_success}
        return memory, nxt, trans

    def collect(self, carry: HERCarry, plan: Plan, key, train: bool):
        """rollout_len steps of every env: (memory, slots, transitions [T, E, ...])."""
        acting = self._acting({"actor": carry.params["actor"], "norm": carry.norm}, plan)

        def body(c, k):
            memory, slots = c
            memory, slots, trans = self._collect_step(acting, plan, memory, slots, k, train)
            return (memory, slots), trans
        (memory, slots), traj = jax.lax.scan(body, (carry.memory, carry.slots),
                                             jax.random.split(key, self.cfg.rollout_len))
        return memory, slots, traj

    # ------------------------------------------------------------------ replay
    def store(self, replay: Replay, traj) -> Replay:
        """Write one rollout (leaves [T, E]) as the next T rows, and extend its segments'
        `last` entries."""
        t, n = traj["policy"].shape
        now = replay.head + jnp.arange(t, dtype=jnp.int32)[:, None]
        start = now - traj["t_seg"]
        new = {name: traj[name] for name in replay.data if name != "start"} | {"start": start}
        row = replay.head % self.cfg.buffer_rows
        data = jax.tree.map(lambda b, v: jax.lax.dynamic_update_slice_in_dim(b, v.astype(b.dtype),
                                                                             row, 0),
                            replay.data, new)
        cols = jnp.broadcast_to(jnp.arange(n), (t, n))
        last = replay.last.at[start % self.cfg.buffer_rows, cols].max(
            jnp.broadcast_to(now, (t, n)))
        return Replay(data, last, replay.head + t)

    def _cdf(self, replay: Replay, ids):
        """int32[M, S * E]: running count of the stored transitions of each learner."""
        s = self.cfg.buffer_rows
        filled = jnp.arange(s) < jnp.minimum(replay.head, s)
        mine = (replay.data["policy"][None] == ids[:, None, None]) & filled[None, :, None]
        return jnp.cumsum(mine.reshape(ids.shape[0], -1), axis=1, dtype=jnp.int32)

    def _relabel(self, goal_id, obs, next_obs, future_next_obs):
        """(obs, next_obs with the desired goal replaced by the achieved goal of
        `future_next_obs`, whether next_obs achieves it), for the goal `goal_id` (-1: none)."""
        new_obs, new_next = obs, next_obs
        hit = jnp.zeros(obs.shape[:-1], bool)
        for g, spec in enumerate(self.goal_specs):
            goal = spec.achieved(future_next_obs)
            mine = goal_id == g
            new_obs = jnp.where(mine, spec.substitute(obs, goal), new_obs)
            new_next = jnp.where(mine, spec.substitute(next_obs, goal), new_next)
            dist = jnp.linalg.norm(spec.achieved(next_obs) - goal, axis=-1)
            hit = jnp.where(mine, dist < spec.threshold, hit)
        return new_obs, new_next, hit

    def reward(self, success, spoiled):
        """The learner's reward (module docstring): 0 on success, -1 / (1 - gamma) on a
        failure whatever the goal, else -1."""
        never = -1.0 / (1.0 - self.cfg.gamma)
        return jnp.where(success, 0.0, jnp.where(spoiled, never, -1.0)).astype(jnp.float32)

    def sample(self, replay: Replay, cdf, policy, key):
        """`batch_size` transitions of `policy` (its running count `cdf`), relabelled by the
        'future' strategy where its edge has a goal. Returns (batch: x, action, reward, done,
        x2; where: row, col, future absolute time, relabelled)."""
        cfg, s, n = self.cfg, self.cfg.buffer_rows, self.cfg.num_envs
        k_idx, k_future, k_her = jax.random.split(key, 3)
        b = cfg.batch_size
        draw = jax.random.randint(k_idx, (b,), 0, jnp.maximum(cdf[-1], 1))
        flat = jnp.searchsorted(cdf, draw, side="right")
        row, col = flat // n, flat % n
        d = jax.tree.map(lambda a: a[row, col], replay.data)
        now = replay.head - 1 - (replay.head - 1 - row) % s
        first = d["start"] % s
        intact = replay.data["start"][first, col] == d["start"]
        last = jnp.where(intact, replay.last[first, col], now)
        future = now + jnp.floor(jax.random.uniform(k_future, (b,)) * (last - now + 1)
                                 ).astype(jnp.int32)
        goal_id = jnp.asarray(self.edge_goal)[policy]
        relabel = (jax.random.uniform(k_her, (b,)) < cfg.future_p) & (goal_id >= 0)
        obs, next_obs, hit = self._relabel(goal_id, d["obs"], d["next_obs"],
                                           replay.data["next_obs"][future % s, col])
        def pick(new, old):
            return jnp.where(relabel.reshape((-1,) + (1,) * (new.ndim - 1)), new, old)
        success = jnp.where(relabel, hit & ~d["spoiled"], d["success"])
        batch = {"x": jax.vmap(self._input)(pick(obs, d["obs"]), d["vx"]),
                 "x2": jax.vmap(self._input)(pick(next_obs, d["next_obs"]), d["next_vx"]),
                 "action": d["action"], "reward": self.reward(success, d["spoiled"]),
                 "done": (success | d["spoiled"]).astype(jnp.float32)}
        return batch, {"row": row, "col": col, "future": future, "relabelled": relabel}

    # ------------------------------------------------------------------ update
    def _gradient_step(self, params, opt_state, target, norm, batch, key):
        """One Adam step of one learner's networks on its batch: (params, opt_state)."""
        batch = batch | {"x": self._normalise(norm, batch["x"]),
                         "x2": self._normalise(norm, batch["x2"])}
        grads = jax.grad(self.algo.loss)(params, target, batch, key)
        new_params, new_opt = {}, {}
        for name, tx in self.algo.tx.items():
            updates, new_opt[name] = tx.update(grads[name], opt_state[name], params[name])
            new_params[name] = optax.apply_updates(params[name], updates)
        return new_params, new_opt

    def _polyak(self, params, target):
        p = self.cfg.polyak
        return {n: jax.tree.map(lambda t, q: p * t + (1 - p) * q, target[n], params[n])
                for n in target}

    def learn(self, carry: HERCarry, traj, plan: Plan, key) -> HERCarry:
        """Store the rollout, then batches_per_cycle steps of the plan's learners with a
        target update after every target_every of them (or after all); only learners with
        stored transitions change, frozen policies are not touched."""
        replay = self.store(carry.replay, traj)
        ids, valid, _ = self._learners(plan.trainable)
        m = ids.shape[0]
        cdf = self._cdf(replay, ids)

        def take(tree):
            return jax.tree.map(lambda a: a[ids], tree)
        norm = self._count(take(carry.norm), traj["x"].reshape(-1, self.input_dim), ids, valid,
                           traj["policy"].reshape(-1))
        target = take(carry.target)

        def step(target, nets, k):
            k_batch, k_loss = jax.random.split(k)
            batch, _ = jax.vmap(self.sample, in_axes=(None, 0, 0, 0))(
                replay, cdf, ids, jax.random.split(k_batch, m))
            return jax.vmap(self._gradient_step)(*nets, target, norm, batch,
                                                 jax.random.split(k_loss, m)), None

        def steps_then_polyak(nets_target, keys):
            nets, target = nets_target
            nets, _ = jax.lax.scan(functools.partial(step, target), nets, keys)
            return (nets, self._polyak(nets[0], target)), None

        per_update = self.cfg.target_every or self.cfg.batches_per_cycle
        keys = jax.random.split(key, self.cfg.batches_per_cycle)
        ((params, opt_state), target), _ = jax.lax.scan(
            steps_then_polyak, ((take(carry.params), take(carry.opt_state)), target),
            keys.reshape(-1, per_update, *keys.shape[1:]))
        learned = {"params": params, "target": target, "opt_state": opt_state, "norm": norm}
        rows = jnp.where(valid & (cdf[:, -1] > 0), ids, self.num_policies)  # else dropped
        return carry.replace(replay=replay, **{
            name: jax.tree.map(lambda full, new: full.at[rows].set(new, mode="drop"),
                               getattr(carry, name), sub) for name, sub in learned.items()})

    # ------------------------------------------------------------------ the chunk
    def train_chunk(self, carry: HERCarry, plan: Plan, train: bool = True):
        """cycles_per_chunk rollouts, each followed (if `train`) by storing and learning;
        `train=False` only acts, without noise (evaluation)."""
        k = self.num_policies
        carry = self.restart_if_replanned(carry, plan)
        # the envs whose segments the convergence window counts: the greedy ones while
        # training, if there are any (HERConfig.greedy_envs), else all
        window_envs = ~self.cfg.exploring if train and self.cfg.greedy_envs else True

        def cycle(c, _):
            key, k_roll, k_learn = jax.random.split(c.key, 3)
            memory, slots, traj = self.collect(c, plan, k_roll, train)
            c = c.replace(memory=memory, slots=slots, key=key,
                          interactions=c.interactions + traj["policy"].size)
            if train:
                c = self.learn(c, traj, plan, k_learn)
            counted = traj["done"] & window_envs
            outcomes, head = ring_push(c.outcomes, c.out_head, traj["policy"].reshape(-1),
                                       counted.reshape(-1), traj["success"].reshape(-1), k)
            return c.replace(outcomes=outcomes, out_head=head), cycle_stats(traj, plan, train, k)

        carry, stats = jax.lax.scan(cycle, carry, None, self.cfg.cycles_per_chunk)
        return carry, jax.tree.map(lambda x: x.sum(0), stats)
