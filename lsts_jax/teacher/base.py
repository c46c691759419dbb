"""The host-side Teacher interface, and the trivial teacher of single-task methods.

A Teacher runs per trial on the host. After every compiled chunk it reads a few numbers (the
chunk's per-task statistics and the per-task window of recent segment outcomes; a task is an edge
of the graph, or a policy of a single-task method) and writes the next plan: numpy arrays of
fixed shapes, so the Student never recompiles.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class HostPlan:
    """numpy mirror of lsts_jax.episodes.Plan for one trial."""
    edge_probs: np.ndarray   # float32[N, K]
    trainable: np.ndarray    # bool[K]
    start_node: int = 0


@dataclass
class ChunkResult:
    """What one trial's teacher sees after a chunk (numpy, host side), per task (K: edges).

    `rates` and `rate_counts` are derived once here, because the trainer's log and most
    teachers read them every step: task k's success rate over its last min(count, W) recorded
    outcomes (0 before any) and that count, W being the ring's width (the config's window)."""
    segments: np.ndarray        # float[K]
    successes: np.ndarray       # float[K]
    return_sum: np.ndarray      # float[K]
    window: np.ndarray          # bool[K, W] last W outcomes per task (ring order)
    window_count: np.ndarray    # int[K] outcomes recorded per task, ever
    episodes: float
    episode_successes: float
    steps: int                  # interactions of this chunk (all kinds)
    rates: np.ndarray = field(init=False)        # float64[K]
    rate_counts: np.ndarray = field(init=False)  # int64[K]

    def __post_init__(self):
        # The ring holds the last W outcomes in ring order; with fewer than W recorded, the
        # first `count` slots are the filled ones, so one mask covers both cases.
        n = np.minimum(self.window_count, self.window.shape[1]).astype(np.int64)
        hits = (self.window & (np.arange(self.window.shape[1]) < n[:, None])).sum(1)
        self.rates = np.where(n > 0, hits / np.maximum(n, 1), 0.0)
        self.rate_counts = n


def route_plan(graph, path: list[int], trainable: list[int], start: int) -> HostPlan:
    """A plan that walks `path` (edge ids: from each edge's source take that edge), trains the
    `trainable` edges and starts episodes at node `start`."""
    probs = np.zeros((graph.num_nodes, len(graph.edges)), np.float32)
    for eid in path:
        probs[graph.edges[eid].src, eid] = 1.0
    mask = np.zeros(len(graph.edges), bool)
    mask[trainable] = True
    return HostPlan(probs, mask, start)


def edge_plan(graph, route: list[int], edge: int, reset_mode: str) -> HostPlan:
    """Train `edge` from its source q: chain mode walks `route` (learned edges q0 -> q) from
    S0 first; the other modes start episodes at q (a stored or a hand-placed state)."""
    if reset_mode == "chain":
        return route_plan(graph, route + [edge], [edge], 0)
    return route_plan(graph, [edge], [edge], graph.edges[edge].src)


class Teacher:
    done: bool = False          # stop training this trial
    converged: bool = False     # reached the method's success criterion
    interactions: int = 0       # training interactions so far (all env steps of training)

    def plan(self) -> HostPlan:
        raise NotImplementedError

    def observe(self, result: ChunkResult) -> None:
        raise NotImplementedError

    def frozen(self) -> list[int]:
        """Tasks this teacher will never train again, though the trial goes on: their
        learners' optimiser state is dead, and a checkpoint stores it as it began (trainer.py).
        None unless a teacher knows better; a finished trial's tasks all are."""
        return []

    def eval_plan(self) -> HostPlan:
        """The plan whose episodes from S0 measure final whole-task success."""
        raise NotImplementedError

    def _count(self, r: ChunkResult) -> None:
        """Every chunk's interactions count, whatever the teacher does with it."""
        self.steps += 1
        self.interactions += int(r.steps)

    def summary(self) -> dict:
        return {}

    derived: tuple[str, ...] = ("g",)   # rebuilt by __init__ from the config: not saved

    def state_dict(self) -> dict:
        """Everything but what `derived` names, numpy RNG state included."""
        d = {k: v for k, v in vars(self).items() if k not in self.derived + ("rng",)}
        if hasattr(self, "rng"):
            d["rng"] = self.rng.bit_generator.state
        return d

    def load_state_dict(self, state: dict) -> None:
        state = dict(state)
        if "rng" in state:
            self.rng.bit_generator.state = state.pop("rng")
        vars(self).update(state)


class RouteTeacher(Teacher):
    """A teacher over the abstract graph that keeps a learned route per reached node (`route`)
    and answers with a q0 -> F path (`path`)."""

    def eval_plan(self) -> HostPlan:
        """Walk the answer path from S0 (or the longest route when not converged)."""
        path = self.path or max(self.route.values(), key=len)
        return route_plan(self.g, path, [], 0)


class SingleTaskTeacher(Teacher):
    """LFS, GSRS, QRM: train every policy on the whole task until the last W episodes succeed
    at rate >= eta (then `converged`) or the budget is spent."""

    def __init__(self, num_nodes: int, num_policies: int, eta: float, window: int,
                 budget: float):
        self.num_nodes, self.k = num_nodes, num_policies
        self.eta, self.window, self.budget = eta, window, budget
        self.recent: list[tuple[float, float]] = []   # (successes, episodes) per chunk
        self.steps = 0

    def plan(self) -> HostPlan:
        return HostPlan(np.zeros((self.num_nodes, self.k), np.float32),
                        np.full(self.k, not self.done), 0)

    eval_plan = plan

    def observe(self, r: ChunkResult) -> None:
        self._count(r)
        self.recent.append((float(r.episode_successes), float(r.episodes)))
        while len(self.recent) > 1 and sum(e for _, e in self.recent[1:]) >= self.window:
            self.recent.pop(0)
        succ, eps = map(sum, zip(*self.recent))
        self.success = succ / eps if eps else 0.0
        if eps >= self.window and self.success >= self.eta:
            self.converged = self.done = True
        if self.interactions >= self.budget:
            self.done = True

    def summary(self) -> dict:
        return {"converged": self.converged, "interactions": self.interactions,
                "train_success": getattr(self, "success", 0.0), "path": []}
