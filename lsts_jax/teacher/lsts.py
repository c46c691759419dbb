"""The LSTS Teacher (Algorithm 1 of the paper) and its continuing variant LSTS^ct.

Per trial, on the host: Active (AT), Learned (LT) and Discarded (DT) edge sets and a teacher
value Q per edge. Each teacher step samples the learner edge e from AT (epsilon-greedy on Q with
random tie-break, or Thompson sampling on Beta posteriors of success counts), asks for one chunk
of x interactions on it, and updates ``Q[e] <- alpha * g + (1 - alpha) * Q[e]`` with g the mean
edge return over the chunk (``signal="return"``, the paper) or the change of e's success rate
since its previous round (``signal="progress"``, the authors' code).

Convergence of e: success over e's last W episodes >= eta, and |g_t - g_(t-1)| < tau when tau is
set (the authors' code has no tau: off by default). Then e joins LT, every unlearned edge into
the reached node p joins DT, and so, repeatedly, does every edge into a non-final node all of
whose out-edges are discarded (the branches back-pruned from p: on NineRooms the hard-key edge
goes once the easy-key path reaches the door). The out-edges of p not in DT join AT with Q = 0.
The run stops when an edge into a final node converges; the answer is the ordered list of
learned edges along the path that reached it.

LSTS^ct: the episode does not end when the learner reaches p: from every node after e the plan
draws the next edge from the out-edges not in DT (epsilon-greedy on Q), and all of those edges
that are not yet learned train at the same time.
"""

from __future__ import annotations

import numpy as np

from ..spec.graph import AbstractGraph
from .base import ChunkResult, HostPlan, RouteTeacher, edge_plan, route_plan


class LSTSTeacher(RouteTeacher):
    def __init__(self, graph: AbstractGraph, seed: int, *, alpha=0.1, epsilon=0.5, window=100,
                 eta=0.93, tau=-1.0, signal="return", sampler="epsilon", budget=5e7,
                 reset_mode="chain", continuing=False):
        self.g = graph
        self.e_count, self.n = len(graph.edges), graph.num_nodes
        self.alpha, self.epsilon, self.window, self.eta, self.tau = alpha, epsilon, window, eta, tau
        self.signal, self.sampler, self.budget = signal, sampler, budget
        self.reset_mode, self.continuing = reset_mode, continuing
        self.rng = np.random.default_rng(seed)
        self.active = list(graph.out_edges(graph.initial))
        self.learned: list[int] = []
        self.discarded: set[int] = set()
        self.q = np.zeros(self.e_count)
        self.last_g = np.full(self.e_count, np.nan)
        self.last_rate = np.zeros(self.e_count)
        self.wins = np.zeros(self.e_count)      # Thompson: successes / failures per edge
        self.losses = np.zeros(self.e_count)
        self.route = {graph.initial: []}        # node -> learned edge path from q0
        self.converged_at: dict[int, int] = {}  # edge -> interactions when it converged
        self.path: list[int] = []
        self.edge = self._choose()
        self.steps = 0

    # ------------------------------------------------------------------ choosing
    def _choose(self) -> int:
        if not self.active:
            return -1
        acts = np.array(self.active)
        if self.sampler == "thompson":
            score = self.rng.beta(self.wins[acts] + 1, self.losses[acts] + 1)
        elif self.rng.random() < self.epsilon:
            return int(self.rng.choice(acts))
        else:
            score = self.q[acts]
        best = acts[score == score.max()]
        return int(self.rng.choice(best))

    def _greedy_probs(self, edges: list[int]) -> np.ndarray:
        """epsilon-greedy distribution over `edges` by Q (ties share the greedy mass)."""
        p = np.zeros(self.e_count, np.float32)
        if not edges:
            return p
        e = np.array(edges)
        p[e] = self.epsilon / len(e)
        best = e[self.q[e] == self.q[e].max()]
        p[best] += (1 - self.epsilon) / len(best)
        return p

    # ------------------------------------------------------------------ plans
    def plan(self) -> HostPlan:
        e = self.edge
        if self.done or e < 0:
            return route_plan(self.g, [], [], 0)
        hp = edge_plan(self.g, self.route[self.g.edges[e].src], e, self.reset_mode)
        if self.continuing:
            # after e: draw from the out-edges not discarded; the unlearned ones train too
            seen, todo = set(), [self.g.edges[e].dst]
            while todo:
                p = todo.pop()
                if p in seen or p in self.g.final:
                    continue
                seen.add(p)
                nxt = [x for x in self.g.out_edges(p) if x not in self.discarded]
                hp.edge_probs[p] = self._greedy_probs(nxt)
                hp.trainable[[x for x in nxt if x not in self.learned]] = True
                todo += [self.g.edges[x].dst for x in nxt]
        return hp

    def frozen(self) -> list[int]:
        """Learnt and discarded edges: no plan trains them again (`plan` marks only unlearned,
        undiscarded edges trainable), also under LSTS^ct's continuing."""
        return sorted(set(self.learned) | self.discarded)

    # ------------------------------------------------------------------ learning
    def observe(self, r: ChunkResult) -> None:
        self._count(r)
        e = self.edge
        if e < 0 or self.done:
            return
        g = r.return_sum[e] / r.segments[e] if r.segments[e] else 0.0
        rate = r.rates[e]
        signal = g if self.signal == "return" else rate - self.last_rate[e]
        self.q[e] = self.alpha * signal + (1 - self.alpha) * self.q[e]
        self.wins[e] += r.successes[e]
        self.losses[e] += r.segments[e] - r.successes[e]
        plateau = (self.tau < 0 or (not np.isnan(self.last_g[e])
                                    and abs(g - self.last_g[e]) < self.tau))
        self.last_g[e], self.last_rate[e] = g, rate
        candidates = [e]
        if self.continuing:   # edges trained along the way may converge too
            candidates += [x for x in range(self.e_count) if x != e and r.segments[x] > 0
                           and x not in self.learned and x not in self.discarded
                           and self.g.edges[x].src in self.route]
        for x in candidates:
            if r.rate_counts[x] >= self.window and r.rates[x] >= self.eta and (x != e or plateau):
                self._learned(x)
                if self.done:
                    return
        if self.interactions >= self.budget:
            self.done = True
            return
        self.edge = self._choose()
        if self.edge < 0:
            self.done = True

    def _learned(self, e: int) -> None:
        edge = self.g.edges[e]
        self.learned.append(e)
        self.converged_at[e] = self.interactions
        if e in self.active:
            self.active.remove(e)
        p = edge.dst
        if p not in self.route:
            self.route[p] = self.route[edge.src] + [e]
        if p in self.g.final:
            self.path = self.route[p]
            self.converged = self.done = True
            return
        self._discard_into(p)
        for x in self.g.out_edges(p):
            if x not in self.discarded and x not in self.learned and x not in self.active:
                self.active.append(x)
                self.q[x] = 0.0

    def _discard_into(self, p: int) -> None:
        """DT += unlearned edges into p, then back-prune nodes whose every way on is discarded."""
        dead = {x for x in self.g.in_edges(p) if x not in self.learned}
        while dead:
            self.discarded |= dead
            dead = set()
            for v in range(self.n):
                outs = self.g.out_edges(v)
                if v in self.g.final or not outs or v == p:
                    continue
                if all(x in self.discarded for x in outs):
                    dead |= {x for x in self.g.in_edges(v)
                             if x not in self.learned and x not in self.discarded}
        self.active = [x for x in self.active if x not in self.discarded]

    # ------------------------------------------------------------------ output
    def summary(self) -> dict:
        edges = self.g.edges
        pairs = lambda ids: [[edges[i].src, edges[i].dst] for i in ids]  # noqa: E731
        return {"converged": self.converged, "interactions": self.interactions,
                "path": pairs(self.path), "learned": pairs(self.learned),
                "discarded": pairs(sorted(self.discarded)),
                "converged_at": {f"{edges[i].src}->{edges[i].dst}": n
                                 for i, n in self.converged_at.items()},
                "teacher_steps": self.steps}
