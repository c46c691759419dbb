"""TSCL (Matiisen et al., Teacher-Student Curriculum Learning) over the sub-tasks of the graph.

Tasks are every edge of the abstract graph from the start: no unlocking, no discarding, no use
of the graph to order them. After each chunk on task a the teacher scores it with x_t, the
success rate of a's segments in the chunk, and keeps a learning-progress estimate:

* ``online``: Q(a) <- Q(a) + alpha * ((x_t - x_prev(a)) - Q(a)), alpha 0.1;
* ``window``: Q(a) = slope of a linear fit to a's last K scores;
* ``sampling``: a's score changes are stored (the last K); each step draws one per task and
  picks the largest |draw| (tasks never tried draw +inf, so every task is tried once).

Selection is epsilon-greedy (0.1) or Boltzmann on |Q| (mastered and forgotten tasks both stay
interesting, the paper's point). Episodes of an edge (q -> p) start at q: in chain mode by walking
a fixed route to q (the first q0 -> q path of the graph) with the current, not necessarily good,
policies of its edges; otherwise from a stored or hand-placed state at q.

The Student is, by default, the paper's: one task-conditioned network for every edge, the
edge's one-hot in its input (`--tscl-policy shared`; episodes.GraphView); `per_edge` gives each
edge its own policy instead. The teacher is the same for both: it reads per-edge statistics,
which the Student keeps per edge either way, and summary.json's settings name the variant
(`edge_policies`). Training an edge through the shared network moves every edge's behaviour, so
a learned edge can be forgotten while another trains: the reason TSCL scores |progress|. The run
stops at the budget, or once every edge of some q0 -> F path passes the LSTS convergence test
(success over its last W segments >= eta); the answer is the path with the best product of window
success rates.
"""

from __future__ import annotations

import numpy as np

from ..spec.graph import AbstractGraph
from .base import ChunkResult, HostPlan, Teacher, edge_plan, route_plan

VARIANTS = ("online", "window", "sampling")
SELECTIONS = ("epsilon", "boltzmann")


class TSCLTeacher(Teacher):
    derived = ("g", "paths", "on_path")   # the graph's q0 -> F paths, as lists and a matrix

    def __init__(self, graph: AbstractGraph, seed: int, *, variant="online", selection="epsilon",
                 alpha=0.1, epsilon=0.1, temperature=0.1, history=10, eta=0.93, window=100,
                 budget=5e7, reset_mode="chain"):
        if variant not in VARIANTS or selection not in SELECTIONS:
            raise ValueError(f"TSCL variant must be one of {VARIANTS} and selection one of "
                             f"{SELECTIONS}, got {variant!r}, {selection!r}")
        self.g = graph
        self.k = len(graph.edges)
        self.variant, self.selection = variant, selection
        self.alpha, self.epsilon, self.temperature, self.history = (alpha, epsilon, temperature,
                                                                    history)
        self.eta, self.window, self.budget, self.reset_mode = eta, window, budget, reset_mode
        self.rng = np.random.default_rng(seed)
        self.q = np.zeros(self.k)
        self.last = np.zeros(self.k)
        self.scores: list[list[float]] = [[] for _ in range(self.k)]
        self.routes = {graph.initial: []}         # a fixed edge path q0 -> q for every node
        for q in range(graph.num_nodes):          # topological numbering: parents come first
            for e in graph.out_edges(q):
                self.routes.setdefault(graph.edges[e].dst, self.routes[q] + [e])
        self.rates = np.zeros(self.k)             # window success rate per edge, and its size
        self.counts = np.zeros(self.k)
        self.path: list[int] = []
        self.paths = graph.paths()
        self.on_path = np.zeros((len(self.paths), self.k), bool)   # [path, edge]
        for i, path in enumerate(self.paths):
            self.on_path[i, path] = True
        self.steps = 0
        self.edge = self._choose()

    # ------------------------------------------------------------------ choosing
    def _progress(self) -> np.ndarray:
        """|learning progress| per task under the chosen variant."""
        if self.variant != "sampling":
            return np.abs(self.q)
        draws = [abs(self.rng.choice(np.diff(s))) if len(s) > 1 else np.inf
                 for s in self.scores]
        return np.array(draws)

    def _choose(self) -> int:
        if self.selection == "epsilon" and self.rng.random() < self.epsilon:
            return int(self.rng.integers(self.k))
        score = self._progress()
        if self.selection == "boltzmann" and np.isfinite(score).all():
            p = np.exp((score - score.max()) / self.temperature)
            return int(self.rng.choice(self.k, p=p / p.sum()))
        best = np.flatnonzero(score == score.max())
        return int(self.rng.choice(best))

    # ------------------------------------------------------------------ plans
    def plan(self) -> HostPlan:
        if self.done:
            return route_plan(self.g, [], [], 0)
        return edge_plan(self.g, self.routes[self.g.edges[self.edge].src], self.edge,
                         self.reset_mode)

    def _best_path(self, paths=None) -> list[int]:
        return max(paths or self.paths, key=lambda p: float(np.prod(self.rates[p])))

    def eval_plan(self) -> HostPlan:
        return route_plan(self.g, self.path or self._best_path(), [], 0)

    # ------------------------------------------------------------------ learning
    def observe(self, r: ChunkResult) -> None:
        self._count(r)
        if self.done:
            return
        a = self.edge
        x = r.successes[a] / r.segments[a] if r.segments[a] else 0.0
        if self.variant == "online":
            self.q[a] += self.alpha * ((x - self.last[a]) - self.q[a])
        self.last[a] = x
        self.scores[a] = (self.scores[a] + [x])[-self.history:]
        if self.variant == "window" and len(self.scores[a]) > 1:
            self.q[a] = np.polyfit(np.arange(len(self.scores[a])), self.scores[a], 1)[0]
        seen = r.rate_counts > 0
        self.rates[seen], self.counts[seen] = r.rates[seen], r.rate_counts[seen]
        learned = (self.counts >= self.window) & (self.rates >= self.eta)
        done = ~(self.on_path & ~learned).any(1)
        done_paths = [self.paths[i] for i in np.flatnonzero(done)]
        if done_paths:
            self.path = self._best_path(done_paths)
            self.converged = self.done = True
        elif self.interactions >= self.budget:
            self.done = True
        else:
            self.edge = self._choose()

    def summary(self) -> dict:
        edges = self.g.edges
        return {"converged": self.converged, "interactions": self.interactions,
                "path": [[edges[i].src, edges[i].dst] for i in self.path],
                "window_success": {f"{e.src}->{e.dst}": float(self.rates[i])
                                   for i, e in enumerate(edges)},
                "teacher_steps": self.steps}
