"""SPECTRL -> abstract graph (a DAG of sub-tasks), by the rules DiRL uses.

Every edge carries a *reach* predicate and an ordered list of safety *constraints* met one after
the other: while traversing the edge the agent may stay under the current constraint; when it
fails the pointer moves to the next one that holds; the edge fails when the list runs out.
(Greedy pointer moves are exact: if any monotone assignment of constraints to states exists, the
greedy one succeeds.)

Rules (BASELINES.md):
* ``achieve b``: nodes {0, 1}; edge 0->1 reach b, constraints [true]; final {1} with a self-loop
  whose constraints are [true].
* ``phi ensuring b``: the same graph with b and-ed into every reach predicate, every constraint and
  every self-loop constraint.
* ``phi1 ; phi2``: G2's nodes but its initial one are appended; every final node f of G1 gets
  copies of G2's initial out-edges, constraints = f's self-loop constraints + the G2 edge's. All
  final nodes of G1 feed one shared copy of G2 (branches re-join: a DAG, not a tree).
* ``phi1 or phi2``: the two initial nodes merge; nothing else does.
* ``any_order(phi_1..phi_n)``: the lattice of completed subsets. A lattice node is (S, loop): the
  set S of finished components and the self-loop constraints of the node that finished last
  (usually all equal, giving the 2^n subset nodes); component k is embedded between (S, loop) and
  (S + {k}, loop_k) with its inner nodes copied per (S, loop, k). This accepts exactly the traces
  that the `or` of all orderings accepts (a property test checks it), with 2^n instead of
  n!-many chains of nodes.

Finally edges on no q0 -> F path are pruned (forward BFS from q0 meets backward BFS from F) and
nodes are renumbered in topological order, so q0 = 0. Each constraint list then keeps a run of
equal neighbours once ([c, c] accepts what [c] does), so `... ensuring !lava` reads `[!lava]`.

Trace acceptance (`AbstractGraph.accepts`) reads a path q0 -e1-> q1 ... -ek-> F over a trace as
consecutive disjoint segments s_0..s_j1, s_(j1+1)..s_j2, ...: every state of a segment meets the
edge's constraint pointer and the segment's last state meets its reach predicate. This equals the
trace semantics of the spec (tests/test_spec_properties.py).
"""

from __future__ import annotations

import io
from collections import deque
from dataclasses import dataclass, field
from functools import cached_property
from heapq import heapify, heappop, heappush
from typing import Mapping, Sequence

import numpy as np

from .ast import (Achieve, And, AnyOrder, Either, Ensuring, Pred, Seq, Spec, TrueP, pred_text,
                  true)
from .semantics import holds


@dataclass(frozen=True)
class Edge:
    src: int
    dst: int
    reach: Pred
    constraints: tuple[Pred, ...]

    def to_json(self) -> dict:
        return {"src": self.src, "dst": self.dst, "reach": pred_text(self.reach),
                "constraints": [pred_text(c) for c in self.constraints]}


@dataclass
class _Raw:
    """A graph under construction: node 0 initial, finals with their self-loop constraints."""
    n: int
    edges: list[Edge]
    loops: dict[int, tuple[Pred, ...]]  # final node -> self-loop constraints


def _conj(a: Pred, b: Pred) -> Pred:
    """a & b, simplified where `true` is involved and a repeated conjunct kept once (x & x is x;
    keeps compiled predicates readable: `ensuring !lava` twice gives `!lava`)."""
    if isinstance(a, TrueP):
        return b
    if isinstance(b, TrueP):
        return a
    parts = (a.args if isinstance(a, And) else (a,)) + (b.args if isinstance(b, And) else (b,))
    parts = tuple(dict.fromkeys(parts))
    return parts[0] if len(parts) == 1 else And(parts)


def _squeeze(cs: tuple[Pred, ...]) -> tuple[Pred, ...]:
    """The constraint list with each run of equal neighbours kept once.

    [c, c] accepts exactly what [c] does (a state that breaks the first c breaks the second), so
    this changes no semantics; it keeps printed graphs readable (`[!lava]`, not
    `[!lava, !lava]`) and the compiled constraint tables narrow.
    """
    return tuple(c for i, c in enumerate(cs) if i == 0 or c != cs[i - 1])


def _build(spec: Spec) -> _Raw:
    if isinstance(spec, Achieve):
        return _Raw(2, [Edge(0, 1, spec.pred, (true,))], {1: (true,)})
    if isinstance(spec, Ensuring):
        g, b = _build(spec.spec), spec.pred
        return _Raw(g.n,
                    [Edge(e.src, e.dst, _conj(e.reach, b),
                          tuple(_conj(c, b) for c in e.constraints)) for e in g.edges],
                    {f: tuple(_conj(c, b) for c in cs) for f, cs in g.loops.items()})
    parts = [_build(p) for p in spec.parts]
    if isinstance(spec, Seq):
        g = parts[0]
        for h in parts[1:]:
            g = _seq(g, h)
        return g
    if isinstance(spec, Either):
        g = parts[0]
        for h in parts[1:]:
            g = _either(g, h)
        return g
    if isinstance(spec, AnyOrder):
        return _any_order(parts)
    raise TypeError(f"not a specification: {spec!r}")


def _appended(g: _Raw):
    """Node map of a graph appended after g, its initial node dropped (v -> v + |g| - 1)."""
    return lambda v: v + g.n - 1


def _seq(g: _Raw, h: _Raw) -> _Raw:
    m = _appended(g)
    edges = list(g.edges)
    for f, loop in g.loops.items():
        edges += [Edge(f, m(e.dst), e.reach, loop + e.constraints) for e in h.edges if e.src == 0]
    edges += [Edge(m(e.src), m(e.dst), e.reach, e.constraints) for e in h.edges if e.src != 0]
    return _Raw(g.n + h.n - 1, edges, {m(f): cs for f, cs in h.loops.items()})


def _either(g: _Raw, h: _Raw) -> _Raw:
    m = _appended(g)
    mh = lambda v: 0 if v == 0 else m(v)  # noqa: E731 - the initial nodes merge
    edges = list(g.edges) + [Edge(mh(e.src), mh(e.dst), e.reach, e.constraints) for e in h.edges]
    loops = dict(g.loops)
    loops.update({mh(f): cs for f, cs in h.loops.items()})
    return _Raw(g.n + h.n - 1, edges, loops)


def _any_order(parts: list[_Raw]) -> _Raw:
    k_all = frozenset(range(len(parts)))
    ids: dict[tuple, int] = {(frozenset(), None): 0}
    todo = deque([(frozenset(), None)])  # lattice nodes (S, loop) still to expand
    edges: list[Edge] = []

    def node(key, lattice: bool) -> int:
        if key not in ids:
            ids[key] = len(ids)
            if lattice and key[0] != k_all:
                todo.append(key)
        return ids[key]

    while todo:
        done, loop = todo.popleft()
        here = ids[(done, loop)]
        for k in sorted(k_all - done):
            h = parts[k]

            def m(v, k=k, h=h):
                if v == 0:
                    return here
                if v in h.loops:
                    return node((done | {k}, h.loops[v]), lattice=True)
                return node(("inner", done, loop, k, v), lattice=False)

            for e in h.edges:
                prefix = (loop or ()) if e.src == 0 else ()
                edges.append(Edge(m(e.src), m(e.dst), e.reach, prefix + e.constraints))
    loops = {i: key[1] for key, i in ids.items() if key[0] == k_all}
    return _Raw(len(ids), edges, loops)


@dataclass(frozen=True)
class AbstractGraph:
    """The pruned DAG. Edge ids index `edges`; node 0 is q0; `final` are the accepting nodes."""
    num_nodes: int
    edges: tuple[Edge, ...]
    final: tuple[int, ...]
    final_loops: Mapping[int, tuple[Pred, ...]] = field(default_factory=dict)
    initial: int = 0

    # -- structure
    def out_edges(self, q: int) -> list[int]:
        return [i for i, e in enumerate(self.edges) if e.src == q]

    def in_edges(self, p: int) -> list[int]:
        return [i for i, e in enumerate(self.edges) if e.dst == p]

    def successors(self, q: int) -> list[int]:
        return [self.edges[i].dst for i in self.out_edges(q)]

    def predecessors(self, p: int) -> list[int]:
        return [self.edges[i].src for i in self.in_edges(p)]

    @cached_property
    def adjacency(self) -> np.ndarray:
        """X[q, p] = id of the edge q -> p, or -1 (the paper's adjacency matrix, with ids)."""
        x = np.full((self.num_nodes, self.num_nodes), -1, dtype=np.int32)
        for i, e in enumerate(self.edges):
            x[e.src, e.dst] = i
        return x

    def paths(self) -> list[list[int]]:
        """Every q0 -> F path as a list of edge ids (exponential: use `num_paths` to count)."""
        out, stack = [], [(self.initial, [])]
        while stack:
            q, path = stack.pop()
            if q in self.final:
                out.append(path)
            stack += [(self.edges[i].dst, path + [i]) for i in reversed(self.out_edges(q))]
        return out

    @cached_property
    def num_paths(self) -> int:
        count = [0] * self.num_nodes
        for q in reversed(range(self.num_nodes)):  # topological numbering: successors are larger
            count[q] = int(q in self.final) + sum(count[d] for d in self.successors(q))
        return count[self.initial]

    @cached_property
    def depth(self) -> int:
        """Edges on the longest path from q0: the most policies one episode can chain."""
        longest = [0] * self.num_nodes
        for q in reversed(range(self.num_nodes)):  # topological numbering: successors are larger
            longest[q] = max((1 + longest[d] for d in self.successors(q)), default=0)
        return longest[self.initial]

    # -- semantics
    def accepts(self, trace: Sequence[Mapping[str, bool]]) -> bool:
        """Does some q0 -> F path cover a prefix of `trace` (see the module docstring)?"""
        n = len(trace)
        frontier, seen = [(self.initial, 0)], set()
        while frontier:
            q, i = frontier.pop()
            for eid in self.out_edges(q):
                e = self.edges[eid]
                ptr = 0
                for j in range(i, n):
                    while ptr < len(e.constraints) and not holds(e.constraints[ptr], trace[j]):
                        ptr += 1
                    if ptr == len(e.constraints):
                        break
                    if holds(e.reach, trace[j]):
                        if e.dst in self.final:
                            return True
                        if j + 1 < n and (e.dst, j + 1) not in seen:
                            seen.add((e.dst, j + 1))
                            frontier.append((e.dst, j + 1))
        return False

    # -- output
    def to_json(self) -> dict:
        return {"initial": self.initial, "final": list(self.final), "paths": self.num_paths,
                "edges": [e.to_json() for e in self.edges]}

    def to_dot(self, highlight: Sequence[int] = ()) -> str:
        """Graphviz DOT text; edges in `highlight` (ids) drawn red."""
        lines = ["digraph spec {", "  rankdir=LR;", "  node [shape=circle];"]
        for q in range(self.num_nodes):
            shape = ', shape=doublecircle' if q in self.final else ""
            lines.append(f'  q{q} [label="q{q}"{shape}];')
        for i, e in enumerate(self.edges):
            label = pred_text(e.reach).replace('"', r'\"')
            color = ", color=red, fontcolor=red, penwidth=2" if i in highlight else ""
            lines.append(f'  q{e.src} -> q{e.dst} [label="{label}"{color}];')
        lines.append("}")
        return "\n".join(lines) + "\n"

    def layers(self) -> list[int]:
        """Longest-path depth of each node from q0 (the drawing's columns)."""
        depth = [0] * self.num_nodes
        for q in range(self.num_nodes):
            for d in self.successors(q):
                depth[d] = max(depth[d], depth[q] + 1)
        return depth

    def draw_png(self, path: str, highlight: Sequence[int] = (), title: str | None = None) -> None:
        """Draw the DAG (the paper's Fig. 1b) with matplotlib; written atomically."""
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        depth = self.layers()
        cols: dict[int, list[int]] = {}
        for q in range(self.num_nodes):
            cols.setdefault(depth[q], []).append(q)
        xy = {q: (d * 3.0, (len(c) - 1) / 2.0 - k * 1.6)
              for d, c in cols.items() for k, q in enumerate(c)}
        width = 2.2 + 2.2 * max(cols)
        height = 1.5 + 1.2 * max(len(c) for c in cols.values())
        fig, ax = plt.subplots(figsize=(min(width, 30), min(height, 30)))
        for i, e in enumerate(self.edges):
            (x0, y0), (x1, y1) = xy[e.src], xy[e.dst]
            red = i in highlight
            ax.annotate("", xy=(x1, y1), xytext=(x0, y0),
                        arrowprops=dict(arrowstyle="-|>", lw=2.2 if red else 1.0,
                                        color="red" if red else "0.3",
                                        shrinkA=14, shrinkB=14))
            ax.text((x0 + x1) / 2, (y0 + y1) / 2 + 0.12, pred_text(e.reach), fontsize=7,
                    ha="center", color="red" if red else "0.1",
                    bbox=dict(fc="white", ec="none", alpha=0.8, pad=0.5))
        for q, (x, y) in xy.items():
            ax.add_patch(plt.Circle((x, y), 0.32, fc="#dde8f6", ec="black",
                                    lw=2.5 if q in self.final else 1.0, zorder=3))
            ax.text(x, y, f"q{q}", ha="center", va="center", fontsize=9, zorder=4)
        ax.set_aspect("equal")
        ax.autoscale_view()
        ax.margins(0.15)
        ax.axis("off")
        if title:
            ax.set_title(title, fontsize=9)
        atomic_savefig(fig, path)
        plt.close(fig)


def atomic_savefig(fig, path: str) -> None:
    """Save a matplotlib figure as PNG so that `path` is either absent or complete."""
    from ..runio import write_bytes

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    write_bytes(path, buf.getvalue())


def _reachable(starts, pairs) -> set[int]:
    """BFS closure of `starts` along directed (from, to) `pairs`."""
    seen, queue = set(starts), deque(starts)
    while queue:
        q = queue.popleft()
        for a, b in pairs:
            if a == q and b not in seen:
                seen.add(b)
                queue.append(b)
    return seen


def _prune_and_number(raw: _Raw) -> AbstractGraph:
    fwd = _reachable([0], [(e.src, e.dst) for e in raw.edges])
    bwd = _reachable(list(raw.loops), [(e.dst, e.src) for e in raw.edges])
    keep = fwd & bwd
    edges = [e for e in raw.edges if e.src in keep and e.dst in keep]
    if 0 not in keep:
        raise ValueError("the specification's graph has no path from the initial node to a "
                         "final node")
    # Kahn's algorithm; ties broken by construction order, so numbering is deterministic.
    indeg = {q: 0 for q in keep}
    for e in edges:
        indeg[e.dst] += 1
    ready = [q for q in keep if indeg[q] == 0]
    heapify(ready)
    order = []
    while ready:
        q = heappop(ready)
        order.append(q)
        for e in edges:
            if e.src == q:
                indeg[e.dst] -= 1
                if indeg[e.dst] == 0:
                    heappush(ready, e.dst)
    new = {q: i for i, q in enumerate(order)}
    edges = sorted((Edge(new[e.src], new[e.dst], e.reach, _squeeze(e.constraints))
                    for e in edges), key=lambda e: (e.src, e.dst))
    final = tuple(sorted(new[f] for f in raw.loops if f in keep))
    loops = {new[f]: _squeeze(cs) for f, cs in raw.loops.items() if f in keep}
    return AbstractGraph(len(order), tuple(edges), final, loops)


def compile_graph(spec: Spec) -> AbstractGraph:
    """The pruned, topologically numbered abstract graph of `spec`."""
    return _prune_and_number(_build(spec))
