"""Reference finite-trace semantics of SPECTRL, straight from the definitions.

This is the oracle that the compiled forms (abstract graph, reward machine) are tested against,
so it follows the paper literally and ignores speed:

* ``achieve b``: some state of the (sub)trace satisfies b;
* ``phi ensuring b``: the trace satisfies phi and every one of its states satisfies b;
* ``phi1 ; phi2``: for some i < t, s_0..s_i satisfies phi1 and s_(i+1)..s_t satisfies phi2;
* ``phi1 or phi2``: either; ``any_order(...)``: some ordering as a sequence;
* a whole trace satisfies phi when one of its (non-empty) prefixes does.

A trace is a sequence of label maps (predicate name -> bool).
"""

from __future__ import annotations

from functools import lru_cache
from itertools import permutations, product
from typing import Mapping, Sequence

from .ast import (Achieve, And, AnyOrder, Atom, Either, Ensuring, Not, Or, Pred, Seq, Spec,
                  TrueP, atoms_of)


def holds(b: Pred, labels: Mapping[str, bool]) -> bool:
    """Truth of a state predicate under one state's labels."""
    if isinstance(b, Atom):
        return bool(labels[b.name])
    if isinstance(b, TrueP):
        return True
    if isinstance(b, Not):
        return not holds(b.arg, labels)
    if isinstance(b, And):
        return all(holds(a, labels) for a in b.args)
    if isinstance(b, Or):
        return any(holds(a, labels) for a in b.args)
    raise TypeError(f"not a predicate: {b!r}")


def implies(a: Pred, b: Pred) -> bool:
    """Whether every state that satisfies `a` satisfies `b`, over all assignments of their atoms
    (a truth table: the predicates of a spec name a handful of atoms)."""
    names = [x.name for x in atoms_of(And((a, b)))]
    return all(holds(b, labels) for values in product((False, True), repeat=len(names))
               if holds(a, labels := dict(zip(names, values))))


def quantitative(b: Pred, values: Mapping[str, float]) -> float:
    """Quantitative value (> 0 means true): and = min, or = max, not = negation, true = +inf."""
    if isinstance(b, Atom):
        return float(values[b.name])
    if isinstance(b, TrueP):
        return float("inf")
    if isinstance(b, Not):
        return -quantitative(b.arg, values)
    if isinstance(b, And):
        return min(quantitative(a, values) for a in b.args)
    if isinstance(b, Or):
        return max(quantitative(a, values) for a in b.args)
    raise TypeError(f"not a predicate: {b!r}")


def satisfies(spec: Spec, trace: Sequence[Mapping[str, bool]]) -> bool:
    """Does some non-empty prefix of `trace` satisfy `spec`?"""
    n = len(trace)

    @lru_cache(maxsize=None)
    def val(b: Pred, i: int) -> bool:
        return holds(b, trace[i])

    @lru_cache(maxsize=None)
    def sat(s: Spec, i: int, j: int) -> bool:  # the segment s_i..s_j, inclusive
        if isinstance(s, Achieve):
            return any(val(s.pred, k) for k in range(i, j + 1))
        if isinstance(s, Ensuring):
            return all(val(s.pred, k) for k in range(i, j + 1)) and sat(s.spec, i, j)
        if isinstance(s, Either):
            return any(sat(p, i, j) for p in s.parts)
        if isinstance(s, Seq):
            head, tail = s.parts[0], s.parts[1:]
            rest = tail[0] if len(tail) == 1 else Seq(tail)
            return any(sat(head, i, k) and sat(rest, k + 1, j) for k in range(i, j))
        if isinstance(s, AnyOrder):
            return any(sat(Seq(order), i, j) if len(order) > 1 else sat(order[0], i, j)
                       for order in permutations(s.parts))
        raise TypeError(f"not a specification: {s!r}")

    return any(sat(spec, 0, t) for t in range(n))
