"""Sub-task and whole-task episodes on device: rewards, success, failure, resets.

Two *views* turn environment steps into learning signals for a stack of K policies:

``GraphView`` (LSTS, LSTS^ct, DiRL, TSCL): the tasks are the abstract graph's edges. An episode
sits at a node q and follows edge e. Edge e = (q -> p) succeeds when its reach predicate holds
while its constraint pointer has not run out and no sibling's reach predicate holds (the paper's
reach-avoid Task(q, p)); it fails on a sibling's predicate, on the constraint list running out
(DiRL's pointer rule), on a terminal hazard (lava) or when its `allocated` steps are spent. On
success the episode moves to p and draws the next edge from the plan's row ``edge_probs[p]``; a
zero row ends the episode there (a whole-task success when p is final).

Who acts (``edge_policies``): ``per_edge``, one policy per edge (LSTS, DiRL: an edge's policy is
trained once and then frozen), or ``shared``, one network for every edge with the edge's one-hot
appended to its input (the TSCL paper's task-conditioned Student). The one-hot names the edge,
not its target node: edges into one node can have different reach predicates (any_order
lattices), which a target one-hot would give one input. Either way statistics and
``Plan.trainable`` are per edge (``task``); only the edge's own, trainable steps train its network
(the route walked to its source in chain mode trains nothing, even through a shared network).

Edge reward (``edge_reward``): ``sparse``, the LSTS reward ``1 - 0.9 * steps / allocated`` on
success, else 0; or ``dense``, DiRL's quantitative reward: the same success reward, plus
potential-based shaping ``gamma * Phi_e(s') - Phi_e(s)`` toward the edge's reach predicate
(Phi_e = its value under the domain's quantitative labels, capped at 0: 0 where it holds, minus
the distance to holding elsewhere), plus a penalty of ``SAFETY_PENALTY`` on every step once the
constraint list has run out. As in DiRL's reach environment, a broken constraint then no longer
ends the segment: the penalty sticks for the rest of it (it cannot succeed any more and ends with
its allocation, a terminal hazard or a sibling's predicate), so breaking early costs more than
breaking late. Phi is not zeroed where a segment ends (a failure would then collect -Phi(s) >= 0
on its last step, as much shaping as reaching collects): a segment's shaping sums to
``gamma^T Phi(s_T) - Phi(s_0)``, so every success is worth more than every failure. Dense needs a
domain with quantitative labels (``Domain.quantitative``).

Resets put the episode at the plan's ``start_node`` by one of three modes:

* ``chain`` (the paper): from s0 ~ S0 at q0, walking the plan's learned edges to the start node
  (those steps are *prefix* interactions, counted apart);
* ``reached`` (DiRL): restore an environment state stored when an earlier episode reached the
  start node (a per-node ring buffer on device; q0 uses S0; an empty buffer falls back to chain).
  A node's ring fills only while its in-edges train: once they are learnt, no episode arrives
  there any more (every one starts at or beyond it), so its out-edges train from the ring's
  last ``buffer_size`` states for good. DiRL keeps the successes of 300 rollouts of the learnt
  edge; with a ring of 64 the arm's later edges trained on 64 layouts reached a greedy window
  of 0.93 but 0.63-0.76 from fresh ones, and a ring of 1024 raised the planar pusher's
  whole-task success in reached mode from 0.685 to 0.802, level with chain mode's 0.838
  (five paired trials, docs/PANDA.md): hence REACHED_BUFFER;
* ``teleport``: the domain's hand-placed start state for that node.

``MachineView`` (LFS, GSRS, QRM): one whole-task episode tracked by the reward machine on device;
reward on acceptance (same formula with the whole horizon), failure on the rejecting sink, a
terminal hazard or the horizon. The machine state can be appended to the observation and can
select the policy (QRM's policy bank).

Both views expose the same functions used by the Student's rollout: ``reset`` (a fresh slot),
``policy`` (which of the K policies acts), ``task`` (which of the ``num_tasks`` statistics a step
counts for: the edge, or for MachineView the policy), ``acting`` and ``trainable`` (which
policies a plan can make act or train, so that only their networks run) and ``after_step``
(reward, segment end, episode end, statistics) so one PPO serves every method.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from .domain import Domain
from .spec import CompiledSpec
from .tasks import SubTaskTable, bool_values

RESET_MODES = ("chain", "reached", "teleport")
# reached mode's stored states per node: a chunk of the arm's near-converged in-edge (64 envs)
# fills it with about that many distinct layouts; 440 bytes each on the arm
REACHED_BUFFER = 1024
EDGE_POLICIES = ("shared", "per_edge")
EDGE_REWARDS = ("sparse", "dense")
# DiRL's safety_penalty, charged per step; DiRL charges the violated constraint's value instead
# where that is worse, which boolean labels (+1 / -1) never are
SAFETY_PENALTY = 1.0


@struct.dataclass
class Slot:
    """One environment of one trial, with its place in the task."""
    env_state: Any
    obs: Any
    node: jax.Array       # abstract node (GraphView) or machine state (MachineView)
    edge: jax.Array       # active edge (GraphView) or policy (MachineView) id
    pointer: jax.Array    # constraint pointer of the active edge
    t_seg: jax.Array      # steps in the current segment (edge or whole episode)
    prefix: jax.Array     # bool: the active edge does not train (a chain prefix, walked as is)


@struct.dataclass
class Plan:
    """The Teacher's orders for one trial and one chunk (arrays only: no recompiles)."""
    edge_probs: jax.Array   # float[N, K]: on entering node q, draw the edge from row q
    trainable: jax.Array    # bool[num_tasks]: whose transitions update their policy
    start_node: jax.Array   # int: where episodes begin (chain mode walks there from q0)


@struct.dataclass
class StepInfo:
    reward: jax.Array       # float
    seg_done: jax.Array     # bool: the acting policy's segment ended (no bootstrap)
    seg_success: jax.Array  # bool
    episode_done: jax.Array
    episode_success: jax.Array  # the episode reached a node with no further edge / acceptance


def draw(key, weights):
    """Index drawn with probability proportional to the non-negative `weights` (last axis), by
    inverting the cumulative sum with one uniform per draw: the plan's edge draws, twice per
    env step (reset and after success), where jax.random.categorical's Gumbel trick needs a
    random number per edge; all-zero weights give index 0."""
    cdf = jnp.cumsum(weights, -1)
    u = jax.random.uniform(key, weights.shape[:-1] + (1,)) * cdf[..., -1:]
    return jnp.minimum(jnp.sum(cdf <= u, -1), weights.shape[-1] - 1).astype(jnp.int32)


def ring_push(buf, head, keys, mask, values, num_keys):
    """Append values[b] (where mask[b]) to ring buffer row keys[b]; buf leaves are [N, W, ...].

    Several rows may receive several items in one call: each item goes to its row's head plus
    its rank among this call's items for that row."""
    onehot = (keys[:, None] == jnp.arange(num_keys)[None, :]) & mask[:, None]
    rank = jnp.cumsum(onehot, axis=0) - 1
    width = jax.tree.leaves(buf)[0].shape[1]
    pos = (head[keys] + rank[jnp.arange(keys.shape[0]), keys]) % width
    row = jnp.where(mask, keys, num_keys)  # out of range: dropped
    buf = jax.tree.map(lambda b, v: b.at[row, pos].set(v, mode="drop"), buf, values)
    return buf, head + onehot.sum(0)


class GraphView:
    """Sub-task episodes over the abstract graph's edges (module docstring)."""

    def __init__(self, domain: Domain, compiled: CompiledSpec, allocated: int = 100,
                 reset_mode: str = "chain", buffer_size: int = REACHED_BUFFER,
                 edge_policies: str = "per_edge", edge_reward: str = "sparse",
                 gamma: float = 0.99):
        for what, value, options in (("reset mode", reset_mode, RESET_MODES),
                                     ("edge policies", edge_policies, EDGE_POLICIES),
                                     ("edge reward", edge_reward, EDGE_REWARDS)):
            if value not in options:
                raise ValueError(f"{what} must be one of {', '.join(options)}, got {value!r}")
        if reset_mode == "teleport" and domain.teleport is None:
            raise ValueError(f"domain {domain.name!r} has no hand-placed starts: use reset mode "
                             "'chain' or 'reached'")
        if edge_reward == "dense" and not domain.quantitative:
            raise ValueError(f"domain {domain.name!r} has no quantitative predicate values "
                             "(label_values), which the dense edge reward needs: use 'sparse'")
        self.domain, self.graph = domain, compiled.graph
        self.table = SubTaskTable.build(compiled.graph, domain.predicates)
        self.num_tasks = self.table.num_edges
        self.edge_policies, self.edge_reward, self.gamma = edge_policies, edge_reward, gamma
        self.shared = edge_policies == "shared"
        self.num_policies = 1 if self.shared else self.num_tasks
        self.num_nodes = compiled.graph.num_nodes
        self.allocated, self.reset_mode, self.buffer_size = allocated, reset_mode, buffer_size
        self.extra_dim = self.num_tasks if self.shared else 0
        self.final = np.isin(np.arange(self.num_nodes), compiled.graph.final)

    # -- per-trial state beyond the slots: the reached-state buffer
    def init_memory(self, key):
        if self.reset_mode != "reached":
            return ()
        _, s0 = self.domain.reset(key)
        buf = jax.tree.map(lambda x: jnp.broadcast_to(x, (self.num_nodes, self.buffer_size)
                                                      + x.shape), s0)
        return (buf, jnp.zeros(self.num_nodes, jnp.int32))

    def _draw_edge(self, key, plan: Plan, node):
        probs = plan.edge_probs[node]
        return jnp.where(probs.sum() > 0, draw(key, probs), -1)

    def reset(self, key, plan: Plan, memory) -> Slot:
        k_env, k_edge, k_buf, k_tp = jax.random.split(key, 4)
        obs, state = self.domain.reset(k_env)
        node = jnp.int32(0)
        if self.reset_mode != "chain":
            start = plan.start_node.astype(jnp.int32)
            if self.reset_mode == "teleport":
                placed, usable = self.domain.teleport(k_tp, start), jnp.bool_(True)
            else:
                buf, count = memory
                n = jnp.minimum(count[start], self.buffer_size)
                usable = n > 0
                pick = jax.random.randint(k_buf, (), 0, jnp.maximum(n, 1))
                placed = jax.tree.map(lambda b: b[start, pick], buf)
            usable = usable & (start != 0)
            state = jax.tree.map(lambda a, b: jnp.where(usable, a, b), placed, state)
            obs = jax.tree.map(lambda a, b: jnp.where(usable, a, b),
                               self.domain.observe(placed), obs)
            node = jnp.where(usable, start, 0)
        edge = self._draw_edge(k_edge, plan, node)
        return Slot(state, obs, node, edge, jnp.int32(0), jnp.int32(0),
                    ~plan.trainable[jnp.maximum(edge, 0)])

    def task(self, slot: Slot):
        return jnp.maximum(slot.edge, 0)

    def policy(self, slot: Slot):
        return jnp.zeros_like(slot.edge) if self.shared else self.task(slot)

    def _policies(self, edges):
        """bool[E] over edges -> bool[K] over policies: the shared one where any edge is set."""
        return edges.any(keepdims=True) if self.shared else edges

    def acting(self, plan: Plan):
        """bool[K]: the policies of the edges an episode can follow under `plan`."""
        return self._policies(plan.edge_probs.max(0) > 0)

    def trainable(self, plan: Plan):
        """bool[K]: the policies of the plan's trainable edges."""
        return self._policies(plan.trainable)

    def task_name(self, k: int) -> str:
        e = self.graph.edges[k]
        return f"{e.src}->{e.dst}"

    def extra(self, slot: Slot):
        if not self.shared:
            return jnp.zeros((0,), jnp.float32)
        return jax.nn.one_hot(self.task(slot), self.num_tasks, dtype=jnp.float32)

    def potential(self, values, e):
        """Phi_e of the dense reward from quantitative labels float[P]: edge e's reach value,
        capped at 0 (0 where it holds; the cap also tames an unbounded `true`)."""
        return jnp.minimum(self.table.edge_values(values)[0][e], 0.0)

    def after_step(self, key, slot: Slot, state, obs, terminated, plan: Plan):
        """Advance the task after one env step; returns (slot before any reset, StepInfo)."""
        t = self.table
        e = self.task(slot)
        dense = self.edge_reward == "dense"
        values = self.domain.label_values(state) if dense else None
        labels = values > 0 if dense else self.domain.labels(state)
        reach, cons = t.edge_values(bool_values(labels))
        reach = reach > 0
        pointer = t.advance(slot.pointer, cons[e] > 0, e)
        t_seg = slot.t_seg + 1
        broke = pointer >= jnp.asarray(t.num_constraints)[e]
        avoided = t.avoid_hit(reach)[e]
        success = reach[e] & ~broke & ~avoided
        ends = avoided | terminated | (t_seg >= self.allocated)
        fail = ~success & (ends if dense else ends | broke)
        reward = jnp.where(success, 1.0 - 0.9 * t_seg / self.allocated, 0.0)
        if dense:
            before = self.domain.label_values(slot.env_state)
            reward = (reward + self.gamma * self.potential(values, e)
                      - self.potential(before, e) - jnp.where(broke, SAFETY_PENALTY, 0.0))
        nxt_node = jnp.where(success, jnp.asarray(t.dst)[e], slot.node)
        nxt_edge = jnp.where(success, self._draw_edge(key, plan, nxt_node), slot.edge)
        ends_here = success & (nxt_edge < 0)
        info = StepInfo(reward.astype(jnp.float32), success | fail, success, fail | ends_here,
                        ends_here & jnp.asarray(self.final)[nxt_node])
        new = Slot(state, obs, nxt_node, nxt_edge,
                   jnp.where(success, 0, pointer).astype(jnp.int32),
                   jnp.where(success, 0, t_seg).astype(jnp.int32),
                   ~plan.trainable[jnp.maximum(nxt_edge, 0)])
        return new, info

    def remember(self, memory, slots_before: Slot, info: StepInfo, slots_after: Slot):
        """Store the env states where a segment succeeded (the reached-state buffer)."""
        if self.reset_mode != "reached":
            return memory
        buf, count = memory
        return ring_push(buf, count, slots_after.node, info.seg_success, slots_after.env_state,
                         self.num_nodes)


class MachineView:
    """Whole-task episodes tracked by the reward machine (module docstring)."""

    def __init__(self, domain: Domain, compiled: CompiledSpec, horizon: int = 500,
                 machine_in_obs: bool = True, policy_per_state: bool = False,
                 shaping: np.ndarray | None = None, gamma: float = 0.99):
        rm = compiled.reward_machine
        if tuple(rm.props) != tuple(domain.predicates):
            raise ValueError("the reward machine must be compiled over the domain's predicates")
        self.domain, self.rm = domain, rm
        self.delta = jnp.asarray(rm.delta)
        self.accepting = jnp.asarray(np.isin(np.arange(rm.num_states), rm.accepting))
        self.sink = jnp.asarray(np.arange(rm.num_states) == (rm.sink if rm.sink is not None
                                                              else -1))
        self.horizon = horizon
        self.machine_in_obs, self.policy_per_state = machine_in_obs, policy_per_state
        self.num_policies = rm.num_states if policy_per_state else 1
        self.num_tasks = self.num_policies
        self.extra_dim = rm.num_states if machine_in_obs else 0
        self.potential = None if shaping is None else jnp.asarray(shaping, jnp.float32)
        self.gamma = gamma
        self.weights = 2 ** jnp.arange(len(rm.props))

    def init_memory(self, key):
        return ()

    def reset(self, key, plan: Plan, memory) -> Slot:
        obs, state = self.domain.reset(key)
        u = jnp.int32(self.rm.initial)
        return Slot(state, obs, u, self._policy_of(u), jnp.int32(0), jnp.int32(0),
                    jnp.bool_(False))

    def _policy_of(self, u):
        return u if self.policy_per_state else jnp.zeros_like(u)

    def policy(self, slot: Slot):
        return self._policy_of(slot.node)

    task = policy   # statistics per policy: the whole task, or each machine state's head

    def acting(self, plan: Plan):
        """bool[K]: every policy may act (the machine state picks it)."""
        return jnp.ones(self.num_policies, bool)

    def trainable(self, plan: Plan):
        return plan.trainable

    def task_name(self, k: int) -> str:
        return f"u{k}" if self.policy_per_state else "whole task"

    def extra(self, slot: Slot):
        if not self.machine_in_obs:
            return jnp.zeros((0,), jnp.float32)
        return jax.nn.one_hot(slot.node, self.rm.num_states, dtype=jnp.float32)

    def after_step(self, key, slot: Slot, state, obs, terminated, plan: Plan):
        labels = self.domain.labels(state)
        u = self.delta[slot.node, jnp.sum(labels * self.weights)]
        t_seg = slot.t_seg + 1
        success = self.accepting[u]
        fail = ~success & (self.sink[u] | terminated | (t_seg >= self.horizon))
        reward = jnp.where(success, 1.0 - 0.9 * t_seg / self.horizon, 0.0)
        if self.potential is not None:  # potential-based shaping; Phi(terminal) = 0
            phi_next = jnp.where(success | fail, 0.0, self.potential[u])
            reward = reward + self.gamma * phi_next - self.potential[slot.node]
        done = success | fail
        info = StepInfo(reward.astype(jnp.float32), done, success, done, success)
        new = Slot(state, obs, u, self._policy_of(u), jnp.int32(0), t_seg.astype(jnp.int32),
                   jnp.bool_(False))
        return new, info

    def remember(self, memory, slots_before, info, slots_after):
        return memory
