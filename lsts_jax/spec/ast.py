"""SPECTRL abstract syntax and the Python DSL that builds it.

Two layers, as in the paper: *predicates* (`b`: and/or/not over atomic predicates, evaluated on
one state) and *specifications* (`phi ::= achieve b | phi ensuring b | phi ; phi | phi or phi`,
plus `any_order(...)`, the `or` of every ordering, kept as one node so that the graph compiler can
build the lattice of completed subsets instead of n! chains).

Nodes are frozen dataclasses, so equal formulas compare and hash equal; an `Atom` remembers where
the parser found it (`pos`, excluded from equality) so errors can name the place.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import permutations


class Pred:
    """A state predicate; combine with `&`, `|`, `~`."""

    def __and__(self, other: Pred) -> Pred:
        return And(_flat(And, self) + _flat(And, _pred(other)))

    def __or__(self, other: Pred) -> Pred:
        return Or(_flat(Or, self) + _flat(Or, _pred(other)))

    def __invert__(self) -> Pred:
        return Not(self)

    def __str__(self) -> str:
        return pred_text(self)


@dataclass(frozen=True, eq=True)
class Atom(Pred):
    name: str
    pos: tuple[int, int] | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class TrueP(Pred):
    pass


@dataclass(frozen=True)
class Not(Pred):
    arg: Pred


@dataclass(frozen=True)
class And(Pred):
    args: tuple[Pred, ...]


@dataclass(frozen=True)
class Or(Pred):
    args: tuple[Pred, ...]


class Spec:
    """A SPECTRL specification."""

    def ensuring(self, b: Pred) -> Spec:
        return Ensuring(self, _pred(b))

    def __str__(self) -> str:
        return spec_text(self)


@dataclass(frozen=True)
class Achieve(Spec):
    pred: Pred


@dataclass(frozen=True)
class Ensuring(Spec):
    spec: Spec
    pred: Pred


@dataclass(frozen=True)
class Seq(Spec):
    parts: tuple[Spec, ...]


@dataclass(frozen=True)
class Either(Spec):
    parts: tuple[Spec, ...]


@dataclass(frozen=True)
class AnyOrder(Spec):
    parts: tuple[Spec, ...]


# ---------------------------------------------------------------------------- the Python DSL

true = TrueP()


def atom(name: str) -> Atom:
    """An atomic predicate, named as the domain names it (e.g. `atom("door_open")`)."""
    if not isinstance(name, str) or not name.isidentifier():
        raise ValueError(f"predicate name {name!r} is not an identifier")
    return Atom(name)


def achieve(b: Pred | str) -> Spec:
    return Achieve(_pred(b))


def ensuring(phi: Spec, b: Pred | str) -> Spec:
    return Ensuring(_spec(phi), _pred(b))


def seq(*phis: Spec) -> Spec:
    return _nary(Seq, phis, "seq")


def either(*phis: Spec) -> Spec:
    return _nary(Either, phis, "either")


def any_order(*phis: Spec) -> Spec:
    return _nary(AnyOrder, phis, "any_order")


def expand_any_order(spec: Spec) -> Spec:
    """The same spec with every `any_order` replaced by the `or` of all its orderings."""
    if isinstance(spec, Achieve):
        return spec
    if isinstance(spec, Ensuring):
        return Ensuring(expand_any_order(spec.spec), spec.pred)
    parts = tuple(expand_any_order(p) for p in spec.parts)
    if isinstance(spec, Seq):
        return Seq(parts)
    if isinstance(spec, Either):
        return Either(parts)
    if len(parts) == 1:
        return parts[0]
    return Either(tuple(Seq(order) for order in permutations(parts)))


def atoms_of(node: Spec | Pred) -> list[Atom]:
    """Atoms in order of first appearance (with their source positions)."""
    out: list[Atom] = []
    seen: set[str] = set()

    def walk(n):
        if isinstance(n, Atom):
            if n.name not in seen:
                seen.add(n.name)
                out.append(n)
        elif isinstance(n, Not):
            walk(n.arg)
        elif isinstance(n, (And, Or)):
            for a in n.args:
                walk(a)
        elif isinstance(n, Achieve):
            walk(n.pred)
        elif isinstance(n, Ensuring):
            walk(n.spec)
            walk(n.pred)
        elif isinstance(n, (Seq, Either, AnyOrder)):
            for p in n.parts:
                walk(p)

    walk(node)
    return out


# ---------------------------------------------------------------------------- text rendering
# Precedence, loosest first: predicates `|` < `&` < `!`; specs `;` < `or` < `ensuring`.

def pred_text(b: Pred, _level: int = 0) -> str:
    if isinstance(b, Atom):
        return b.name
    if isinstance(b, TrueP):
        return "true"
    if isinstance(b, Not):
        return "!" + pred_text(b.arg, 3)
    op, level = (" | ", 1) if isinstance(b, Or) else (" & ", 2)
    text = op.join(pred_text(a, level + 1 if isinstance(a, type(b)) else level) for a in b.args)
    return f"({text})" if _level > level else text


def spec_text(s: Spec, _level: int = 0) -> str:
    if isinstance(s, Achieve):
        return "achieve " + pred_text(s.pred)
    if isinstance(s, Ensuring):
        return f"{spec_text(s.spec, 3)} ensuring {pred_text(s.pred)}"
    if isinstance(s, AnyOrder):
        return "any_order(" + ", ".join(spec_text(p) for p in s.parts) + ")"
    op, level = (" ; ", 1) if isinstance(s, Seq) else (" or ", 2)
    # `or` inside `;` needs no parentheses (it binds tighter) but reads better with them.
    text = op.join(spec_text(p, 3 if isinstance(s, Seq) else level + 1) for p in s.parts)
    return f"({text})" if _level > level else text


# ---------------------------------------------------------------------------- helpers

def _pred(b) -> Pred:
    if isinstance(b, str):
        return atom(b)
    if isinstance(b, bool) and b:
        return true
    if not isinstance(b, Pred):
        raise TypeError(f"expected a predicate, got {type(b).__name__}: {b!r}")
    return b


def _flat(cls, b: Pred) -> tuple[Pred, ...]:
    return b.args if isinstance(b, cls) else (b,)


def _spec(phi) -> Spec:
    if not isinstance(phi, Spec):
        raise TypeError(f"expected a specification, got {type(phi).__name__}: {phi!r}")
    return phi


def _nary(cls, phis, name) -> Spec:
    if not phis:
        raise ValueError(f"{name}() needs at least one specification")
    phis = tuple(_spec(p) for p in phis)
    return phis[0] if len(phis) == 1 and cls is not AnyOrder else cls(phis)
