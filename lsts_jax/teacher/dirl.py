"""DiRL (Jothimurugan et al. 2021) and DiRL^c as host-side Teachers over the abstract graph.

Dijkstra with edge cost -log p_hat(e). The popped node v is settled; each out-edge v -> w with w
unsettled is trained, one at a time, then its success p_hat is estimated from
`eval_segments` rollouts of the frozen policy (those interactions count, like every other; the
edge budget caps them too, for a source node the walk from S0 seldom reaches), and
w is relaxed with cost c(v) - log p_hat. Episodes of an edge start at v: in chain mode by walking
v's Dijkstra path from S0 with its learned policies, in `reached` mode from the stored states
where the parent edge's rollouts reached v (episodes.GraphView), or from a hand-placed start.
The run stops when a final node is settled; the answer is its Dijkstra path (the best product of
success estimates). An edge whose evaluation never succeeded (p_hat = 0) costs -log 0 = inf and
reaches nothing, so a run whose every route to a final node has such an edge ends with the heap
empty, unconverged, instead of "finding" a path that never succeeds.

How long an edge trains is the only difference between the two: DiRL gives every edge a fixed
budget of `edge_budget` interactions (DiRL's hand-tuned limit; the value here is ours, see
config.py); DiRL^c (the LSTS paper's variant) trains it in chunks until the LSTS convergence
test passes (success over its last W segments >= eta) or the edge budget, as a cap, runs out.
DiRL^c's criterion is that test, so its run counts as converged only when every edge of the
answer path passed it; an edge stopped by the cap is kept (its p_hat still ranks routes) but
marks the run unconverged. DiRL, with no such test, converges when a final node settles.
"""

from __future__ import annotations

import heapq

import numpy as np

from ..spec.graph import AbstractGraph
from .base import ChunkResult, HostPlan, RouteTeacher, edge_plan, route_plan


class DiRLTeacher(RouteTeacher):
    def __init__(self, graph: AbstractGraph, *, edge_budget=5e5, convergent=False, eta=0.93,
                 window=100, eval_segments=100, budget=5e7, reset_mode="reached"):
        self.g = graph
        self.edge_budget, self.convergent = edge_budget, convergent
        self.eta, self.window, self.eval_segments = eta, window, eval_segments
        self.budget, self.reset_mode = budget, reset_mode
        self.cost = {graph.initial: 0.0}           # tentative Dijkstra costs
        self.route = {graph.initial: []}           # node -> best edge path from q0 found so far
        self.settled: list[int] = []
        self.heap = [(0.0, graph.initial)]
        self.todo: list[int] = []                  # out-edges of the last settled node
        self.p_hat: dict[int, float] = {}
        self.capped: list[int] = []                # DiRL^c: edges stopped by the cap, not the test
        self.path: list[int] = []
        self.edge, self.phase, self.spent = -1, "train", 0
        self.seen = np.zeros(2)                    # (segments, successes) of the evaluation
        self.steps = 0
        self._next_edge()

    # ------------------------------------------------------------------ Dijkstra
    def _settle_next(self) -> bool:
        """Pop the cheapest unsettled node; False when none is left or a final node settles."""
        while self.heap:
            c, v = heapq.heappop(self.heap)
            if v in self.settled or c > self.cost[v]:
                continue
            self.settled.append(v)
            if v in self.g.final:
                self.path = self.route[v]
                self.done = True
                self.converged = not any(e in self.capped for e in self.path)
                return False
            self.todo = [e for e in self.g.out_edges(v) if self.g.edges[e].dst not in self.settled]
            return True
        self.done = True
        return False

    def _next_edge(self) -> None:
        while not self.todo:
            if not self._settle_next():
                self.edge = -1
                return
        self.edge, self.phase, self.spent = self.todo.pop(0), "train", 0

    def _relax(self, e: int, p_hat: float) -> None:
        edge = self.g.edges[e]
        self.p_hat[e] = p_hat
        if p_hat <= 0.0:
            return
        c = self.cost[edge.src] - np.log(p_hat)
        if c < self.cost.get(edge.dst, np.inf):
            self.cost[edge.dst] = c
            self.route[edge.dst] = self.route[edge.src] + [e]
            heapq.heappush(self.heap, (c, edge.dst))

    # ------------------------------------------------------------------ plans
    def plan(self) -> HostPlan:
        e = self.edge
        if self.done or e < 0:
            return route_plan(self.g, [], [], 0)
        hp = edge_plan(self.g, self.route[self.g.edges[e].src], e, self.reset_mode)
        if self.phase == "eval":
            hp.trainable[:] = False
        return hp

    def frozen(self) -> list[int]:
        """Edges past their training phase: DiRL trains each out-edge of a settled node once,
        then evaluates it with nothing trainable (`plan`) and never returns to it."""
        done = set(self.p_hat) | ({self.edge} if self.phase == "eval" and self.edge >= 0
                                  else set())
        return sorted(done)

    # ------------------------------------------------------------------ learning
    def observe(self, r: ChunkResult) -> None:
        self._count(r)
        e = self.edge
        if self.done or e < 0:
            return
        self.spent += int(r.steps)
        if self.phase == "train":
            rate, n = r.rates[e], r.rate_counts[e]
            passed = self.convergent and n >= self.window and rate >= self.eta
            if passed or self.spent >= self.edge_budget:
                if self.convergent and not passed:
                    self.capped.append(e)
                self.phase, self.seen, self.spent = "eval", np.zeros(2), 0
        else:
            self.seen += (r.segments[e], r.successes[e])
            # the edge budget caps the evaluation too: when the walk to the edge's source
            # (chain mode) almost never arrives, its segments would never add up
            if self.seen[0] >= self.eval_segments or self.spent >= self.edge_budget:
                self._relax(e, self.seen[1] / self.seen[0] if self.seen[0] else 0.0)
                self._next_edge()
        if self.interactions >= self.budget:
            self.done = True

    def summary(self) -> dict:
        edges = self.g.edges
        name = lambda i: f"{edges[i].src}->{edges[i].dst}"  # noqa: E731
        return {"converged": self.converged, "interactions": self.interactions,
                "path": [[edges[i].src, edges[i].dst] for i in self.path],
                "settled": list(self.settled),
                "p_hat": {name(i): p for i, p in self.p_hat.items()},
                **({"capped": [name(i) for i in self.capped]} if self.convergent else {}),
                "teacher_steps": self.steps}
