"""The sub-task table: every edge of the abstract graph as arrays that jitted code evaluates.

For edge e = (q -> p) the paper's Task(q, p) is: reach b_e, avoid every other successor predicate
b_(q, r) (r != p), and keep the edge's safety constraints in order (DiRL's pointer rule). Here

* every distinct predicate (reaches and constraints) is compiled once into a *formula bank*: a
  tiny straight-line program per formula (postorder nodes ATOM / TRUE / NOT / AND / OR, padded to
  one length), evaluated for all formulas at once by a static loop of gathers, so one jitted
  function serves any spec and a change of spec never changes the code, only the arrays;
* ``reach[e]`` and ``constraints[e, k]`` index the bank (``num_constraints[e]`` valid entries);
* ``avoid[e, r]`` marks the sibling edges whose reach predicate fails edge e: every other
  out-edge of e's source, except those whose predicate follows from e's own. Taken literally,
  the paper's rule would fail e on such a sibling whenever e succeeds, so e could never be
  learned; that is the case of every first edge of an `or` of sequences that begin alike (the
  24 orders of search and rescue written out: six out-edges of q0 reach `has_extinguisher`).

Values are quantitative: > 0 means true, and = min, or = max, not = negation, true = +inf.
Boolean labels enter as +1 / -1, which makes the same program exact on booleans.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import jax.numpy as jnp
import numpy as np

from .spec.ast import And, Atom, Not, Or, Pred, TrueP
from .spec.errors import UnknownPredicateError
from .spec.graph import AbstractGraph
from .spec.semantics import implies

OP_ATOM, OP_TRUE, OP_NOT, OP_AND, OP_OR, OP_COPY = range(6)


def _program(b: Pred, props: dict[str, int]) -> list[tuple[int, int, int]]:
    """Postorder (op, a, b): for ATOM a = prop index; for NOT/AND/OR a, b = earlier node ids."""
    nodes: list[tuple[int, int, int]] = []

    def emit(n) -> int:
        if isinstance(n, Atom):
            if n.name not in props:
                raise UnknownPredicateError(n.name, list(props), pos=n.pos)
            nodes.append((OP_ATOM, props[n.name], 0))
        elif isinstance(n, TrueP):
            nodes.append((OP_TRUE, 0, 0))
        elif isinstance(n, Not):
            a = emit(n.arg)
            nodes.append((OP_NOT, a, a))
        elif isinstance(n, (And, Or)):
            op = OP_AND if isinstance(n, And) else OP_OR
            acc = emit(n.args[0])
            for arg in n.args[1:]:
                nxt = emit(arg)
                nodes.append((op, acc, nxt))
                acc = len(nodes) - 1
        else:
            raise TypeError(f"not a predicate: {n!r}")
        return len(nodes) - 1

    emit(b)
    return nodes


@dataclass(frozen=True)
class FormulaBank:
    """F straight-line programs of length L over P props (numpy, host side)."""
    ops: np.ndarray   # int32[F, L]
    arg_a: np.ndarray  # int32[F, L]
    arg_b: np.ndarray  # int32[F, L]
    formulas: tuple[Pred, ...]

    @classmethod
    def build(cls, formulas: Sequence[Pred], props: Sequence[str]) -> FormulaBank:
        index = {p: i for i, p in enumerate(props)}
        progs = [_program(f, index) for f in formulas]
        length = max(len(p) for p in progs)
        ops = np.full((len(progs), length), OP_COPY, np.int32)
        arg_a = np.zeros_like(ops)
        arg_b = np.zeros_like(ops)
        for f, prog in enumerate(progs):
            for k, (op, a, b) in enumerate(prog):
                ops[f, k], arg_a[f, k], arg_b[f, k] = op, a, b
            arg_a[f, len(prog):] = np.arange(len(prog) - 1, length - 1)  # copy the root forward
        return cls(ops, arg_a, arg_b, tuple(formulas))

    def evaluate(self, values: jnp.ndarray) -> jnp.ndarray:
        """float[F] formula values from float[P] predicate values (jit/vmap friendly)."""
        ops, a, b = jnp.asarray(self.ops), jnp.asarray(self.arg_a), jnp.asarray(self.arg_b)
        f, length = self.ops.shape
        regs = jnp.zeros((f, length), values.dtype)
        rows = jnp.arange(f)
        inf = jnp.asarray(jnp.inf, values.dtype)
        for k in range(length):  # static: L is a handful of nodes
            left, right = regs[rows, a[:, k]], regs[rows, b[:, k]]
            atom = values[jnp.clip(a[:, k], 0, values.shape[0] - 1)]
            out = jnp.select(
                [ops[:, k] == OP_ATOM, ops[:, k] == OP_TRUE, ops[:, k] == OP_NOT,
                 ops[:, k] == OP_AND, ops[:, k] == OP_OR],
                [atom, jnp.full_like(atom, inf), -left, jnp.minimum(left, right),
                 jnp.maximum(left, right)], default=left)
            regs = regs.at[:, k].set(out)
        return regs[:, -1]


def bool_values(labels: jnp.ndarray) -> jnp.ndarray:
    """bool[P] labels -> the +1 / -1 quantitative encoding."""
    return jnp.where(labels, 1.0, -1.0).astype(jnp.float32)


@dataclass(frozen=True)
class SubTaskTable:
    """Edges of an AbstractGraph as index arrays into one FormulaBank."""
    props: tuple[str, ...]
    bank: FormulaBank
    src: np.ndarray              # int32[E]
    dst: np.ndarray              # int32[E]
    reach: np.ndarray            # int32[E] -> bank
    constraints: np.ndarray      # int32[E, C] -> bank (padding repeats the last valid entry)
    num_constraints: np.ndarray  # int32[E]
    avoid: np.ndarray            # bool[E, E]: avoid[e, r] = sibling r's predicate fails e

    @classmethod
    def build(cls, graph: AbstractGraph, props: Sequence[str]) -> SubTaskTable:
        formulas: dict[Pred, int] = {}

        def ref(b: Pred) -> int:
            return formulas.setdefault(b, len(formulas))

        edges = graph.edges
        reach = [ref(e.reach) for e in edges]
        width = max(len(e.constraints) for e in edges)
        cons = [[ref(c) for c in e.constraints] for e in edges]
        cons = [c + [c[-1]] * (width - len(c)) for c in cons]
        src = np.array([e.src for e in edges], np.int32)
        avoid = np.array([[i != j and e.src == r.src and not implies(e.reach, r.reach)
                           for j, r in enumerate(edges)] for i, e in enumerate(edges)], bool)
        return cls(tuple(props), FormulaBank.build(list(formulas), props), src,
                   np.array([e.dst for e in edges], np.int32), np.array(reach, np.int32),
                   np.array(cons, np.int32),
                   np.array([len(e.constraints) for e in edges], np.int32), avoid)

    @property
    def num_edges(self) -> int:
        return len(self.src)

    def edge_values(self, values: jnp.ndarray):
        """From float[P] predicate values: (reach float[E], constraints float[E, C])."""
        f = self.bank.evaluate(values)
        return f[jnp.asarray(self.reach)], f[jnp.asarray(self.constraints)]

    def avoid_hit(self, reach_true: jnp.ndarray) -> jnp.ndarray:
        """bool[E]: a sibling's reach predicate holds (Task(q, p) fails)."""
        return jnp.any(jnp.asarray(self.avoid) & reach_true[None, :], axis=1)

    def advance(self, pointer: jnp.ndarray, cons_true: jnp.ndarray, edges=None) -> jnp.ndarray:
        """DiRL's pointer rule: move each pointer to the first holding constraint at or after
        it; the result equals the edge's constraint count where the list ran out (it failed).
        Without `edges`, pointer is int[E] and cons_true bool[E, C]; with `edges` (int, any
        shape), pointer and cons_true[..., C] belong to those edges."""
        k = jnp.arange(cons_true.shape[-1])
        n = jnp.asarray(self.num_constraints)
        n = n if edges is None else n[edges]
        ok = cons_true & (k >= pointer[..., None]) & (k < n[..., None])
        return jnp.where(jnp.any(ok, axis=-1), jnp.argmax(ok, axis=-1), n)
