"""SPECTRL -> reward machine: task automaton, subset construction, minimisation.

The task automaton follows DiRL's recursion (``achieve b`` = {0 -true-> 0, 0 -b-> 1,
1 -true-> 1}, guards and-ed for ``ensuring``, sequencing by copying the second automaton's initial
transitions onto the first's final states, choice through a fresh initial state). It reads one
state per step, starting before s_0, and accepts a trace once it has reached a final state on some
prefix, so acceptance is made absorbing.

The deterministic machine runs over *valuations* of the atomic predicates: valuation index
``v = sum(2**i for true props[i])``. The result is minimal (Moore partition refinement), complete,
numbered in BFS order from the initial state 0, with one absorbing accepting state when the spec
is satisfiable and at most one rejecting sink (a state from which acceptance is unreachable).
``delta[u, v]`` is a dense int32 table that jitted code indexes directly.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from functools import cached_property
from typing import Mapping, Sequence

import numpy as np

from .ast import (Achieve, And, AnyOrder, Atom, Ensuring, Not, Or, Pred, Seq, Spec,
                  TrueP, true)
from .graph import _conj


@dataclass
class _NFA:
    delta: list[list[tuple[int, Pred]]]  # state -> [(target, guard)]
    final: set[int]


def _nfa(spec: Spec) -> _NFA:
    if isinstance(spec, Achieve):
        return _NFA([[(0, true), (1, spec.pred)], [(1, true)]], {1})
    if isinstance(spec, Ensuring):
        a, b = _nfa(spec.spec), spec.pred
        return _NFA([[(t, _conj(g, b)) for t, g in tr] for tr in a.delta], set(a.final))
    if isinstance(spec, AnyOrder):
        return _nfa_any_order([_nfa(p) for p in spec.parts])
    parts = [_nfa(p) for p in spec.parts]
    a = parts[0]
    for b in parts[1:]:
        a = _nfa_seq(a, b) if isinstance(spec, Seq) else _nfa_or(a, b)
    return a


def _nfa_seq(a: _NFA, b: _NFA) -> _NFA:
    n = len(a.delta)
    delta = [list(tr) for tr in a.delta] + [[(t + n, g) for t, g in tr] for tr in b.delta]
    for f in a.final:
        delta[f] += [(t + n, g) for t, g in b.delta[0]]
    return _NFA(delta, {f + n for f in b.final})


def _nfa_any_order(parts: list[_NFA]) -> _NFA:
    """The or of every ordering's sequence, built on the subset lattice instead of n! copies.

    One copy of part i per set S of parts already done (i not in S); the final states of copy
    (S, i) take the initial transitions of every copy (S + {i}, j), exactly what sequencing
    does, and a fresh start takes those of every copy (empty, i), exactly what choice does.
    Orderings that share a done-set share the rest of their automaton, so the language is that
    of the expanded or, but the automaton has n 2^(n-1) part copies instead of n! n and the
    subset construction over it stays small (four goals and an exit: 70 states instead of a
    construction that did not finish)."""
    n = len(parts)
    offset, size = {}, 1          # state 0: the fresh start
    for done in range(1 << n):
        for i in range(n):
            if not done >> i & 1:
                offset[done, i] = size
                size += len(parts[i].delta)

    def entry(done):
        """The initial transitions of every part that may come after `done`."""
        return [(t + offset[done, j], g) for j in range(n) if not done >> j & 1
                for t, g in parts[j].delta[0]]

    delta, final = [entry(0)], set()
    for (done, i), base in offset.items():
        after = done | 1 << i
        for s, tr in enumerate(parts[i].delta):
            row = [(t + base, g) for t, g in tr]
            if s in parts[i].final:
                if after == (1 << n) - 1:
                    final.add(s + base)
                else:
                    row += entry(after)
            delta.append(row)
    return _NFA(delta, final)


def _nfa_or(a: _NFA, b: _NFA) -> _NFA:
    na = len(a.delta)
    start = [(t + 1, g) for t, g in a.delta[0]] + [(t + na + 1, g) for t, g in b.delta[0]]
    delta = ([start] + [[(t + 1, g) for t, g in tr] for tr in a.delta]
             + [[(t + na + 1, g) for t, g in tr] for tr in b.delta])
    return _NFA(delta, {f + 1 for f in a.final} | {f + na + 1 for f in b.final})


def truth_table(b: Pred, props: Sequence[str]) -> np.ndarray:
    """bool[2**P]: the value of b under every valuation (index = sum of 2**i over true props)."""
    bits = (np.arange(2 ** len(props))[:, None] >> np.arange(len(props))[None, :]) & 1
    index = {p: i for i, p in enumerate(props)}

    def ev(b):
        if isinstance(b, Atom):
            return bits[:, index[b.name]].astype(bool)
        if isinstance(b, TrueP):
            return np.ones(len(bits), bool)
        if isinstance(b, Not):
            return ~ev(b.arg)
        if isinstance(b, And):
            return np.logical_and.reduce([ev(a) for a in b.args])
        if isinstance(b, Or):
            return np.logical_or.reduce([ev(a) for a in b.args])
        raise TypeError(f"not a predicate: {b!r}")

    return ev(b)


def valuation_index(labels: Mapping[str, bool], props: Sequence[str]) -> int:
    return sum(1 << i for i, p in enumerate(props) if labels[p])


@dataclass(frozen=True)
class RewardMachine:
    """Minimal complete DFA over valuations of `props`; accepting states are absorbing."""
    props: tuple[str, ...]
    delta: np.ndarray          # int32[U, 2**P]
    accepting: tuple[int, ...]
    sink: int | None
    initial: int = 0

    @property
    def num_states(self) -> int:
        return self.delta.shape[0]

    @cached_property
    def distance(self) -> np.ndarray:
        """int32[U]: fewest transitions to acceptance; `num_states` where unreachable (sink)."""
        u = self.num_states
        dist = np.full(u, u, dtype=np.int32)
        queue = deque(self.accepting)
        dist[list(self.accepting)] = 0
        preds = [set() for _ in range(u)]
        for s in range(u):
            for t in set(self.delta[s].tolist()):
                preds[t].add(s)
        while queue:
            t = queue.popleft()
            for s in preds[t]:
                if dist[s] == u:
                    dist[s] = dist[t] + 1
                    queue.append(s)
        return dist

    def run(self, trace: Sequence[Mapping[str, bool]]) -> list[int]:
        """Machine states after each state of the trace (the initial state excluded)."""
        u, out = self.initial, []
        for labels in trace:
            u = int(self.delta[u, valuation_index(labels, self.props)])
            out.append(u)
        return out

    def accepts(self, trace: Sequence[Mapping[str, bool]]) -> bool:
        states = self.run(trace)
        return bool(states) and states[-1] in self.accepting

    def to_json(self) -> dict:
        return {"props": list(self.props), "initial": self.initial,
                "accepting": list(self.accepting), "sink": self.sink,
                "delta": self.delta.tolist()}


def compile_reward_machine(spec: Spec, props: Sequence[str]) -> RewardMachine:
    """Determinise the task automaton of `spec` over valuations of `props`, then minimise.

    The subset construction handles every valuation of a subset at once: each NFA state's
    moves are a (targets x valuations) truth table, so a subset's successors under all 2**P
    valuations are the OR of its members' tables (the search-and-rescue lattice: 2 s
    instead of 14 s of looping valuation by valuation)."""
    props = tuple(props)
    nfa = _nfa(spec)
    n, nv = len(nfa.delta), 2 ** len(props)
    moves = np.zeros((n, n + 1, nv), bool)  # moves[s, t, v]: s -> t under valuation v
    for s, tr in enumerate(nfa.delta):
        for t, g in tr:
            moves[s, t] |= truth_table(g, props)
    final = np.zeros(n + 1, bool)
    final[list(nfa.final)] = True

    # Subsets as bit vectors over the NFA states plus one flag bit (n): every subset holding a
    # final state collapses into one ACCEPT subset (the flag alone), which loops on every
    # valuation. A subset's id is the order of its discovery.
    start = np.zeros(n + 1, bool)
    start[0] = True
    ids, order, rows = {_row_keys(np.packbits(start)[None]).item(): 0}, [start], []
    while len(rows) < len(order):
        subset = order[len(rows)]
        if subset[n]:
            rows.append(np.full(nv, len(rows)))
            continue
        nxt = moves[subset[:n]].any(axis=0)     # nxt[t, v]: t follows the subset under v
        accepted = nxt[final].any(axis=0)
        nxt[:, accepted] = False
        nxt[n, accepted] = True
        keys = _row_keys(np.packbits(nxt, axis=0).T)
        distinct, first, back = np.unique(keys, return_index=True, return_inverse=True)
        found = np.empty(len(distinct), np.int64)
        for j in np.argsort(first):             # new subsets numbered in valuation order
            key = distinct[j].item()
            if key not in ids:
                ids[key] = len(order)
                order.append(nxt[:, first[j]].copy())
            found[j] = ids[key]
        rows.append(found[back.reshape(-1)])
    delta = np.stack(rows).astype(np.int64)
    is_acc = np.array([bool(s[n]) for s in order])
    return _minimise(props, delta, is_acc)


def _row_keys(a: np.ndarray) -> np.ndarray:
    """Each row of a 2-D array as one opaque byte string (numpy void): hashable by `item()`
    and sorted by memcmp, far faster than `np.unique(axis=0)`'s field-by-field compare."""
    a = np.ascontiguousarray(a)
    return a.view(np.dtype((np.void, a.dtype.itemsize * a.shape[1]))).ravel()


def _minimise(props, delta: np.ndarray, is_acc: np.ndarray) -> RewardMachine:
    # Moore refinement: split blocks by (block, blocks of successors) until stable.
    block = is_acc.astype(np.int64)
    while True:
        sig = np.concatenate([block[:, None], block[delta]], axis=1)
        _, new = np.unique(_row_keys(sig), return_inverse=True)
        new = new.reshape(-1)
        if len(np.unique(new)) == len(np.unique(block)):
            break
        block = new
    # Renumber blocks in BFS order from the initial state.
    rep = {}
    for s in range(len(block)):
        rep.setdefault(int(block[s]), s)
    number, queue = {int(block[0]): 0}, deque([int(block[0])])
    while queue:
        b = queue.popleft()
        for t in delta[rep[b]]:
            tb = int(block[t])
            if tb not in number:
                number[tb] = len(number)
                queue.append(tb)
    table = np.zeros((len(number), delta.shape[1]), dtype=np.int32)
    accepting = set()
    for b, u in number.items():
        table[u] = [number[int(block[t])] for t in delta[rep[b]]]
        if is_acc[rep[b]]:
            accepting.add(u)
    rm = RewardMachine(props, table, tuple(sorted(accepting)), None)
    dead = [u for u in range(rm.num_states) if rm.distance[u] == rm.num_states]
    return RewardMachine(props, table, rm.accepting, dead[0] if dead else None)
