"""SPECTRL specifications: Python DSL, text syntax, abstract graph and reward machine.

    >>> from lsts_jax.spec import compile_spec
    >>> c = compile_spec("((achieve hard_key or achieve easy_key) ; achieve door_open ; "
    ...                  "achieve goal) ensuring !lava")
    >>> [(e.src, e.dst) for e in c.graph.edges]
    [(0, 1), (0, 2), (1, 3), (2, 3), (3, 4)]
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from .ast import (Achieve, AnyOrder, Atom, Either, Ensuring, Pred, Seq, Spec, achieve, any_order,
                  atom, atoms_of, either, ensuring, expand_any_order, pred_text, seq, spec_text,
                  true)
from .automaton import RewardMachine, compile_reward_machine
from .errors import SpecError, SpecSyntaxError, UnknownPredicateError
from .graph import AbstractGraph, Edge, compile_graph
from .parser import parse, parse_pred
from .semantics import holds, quantitative, satisfies

__all__ = [
    "ANY_ORDER_FORMS", "AbstractGraph", "Achieve", "AnyOrder", "Atom", "CompiledSpec", "Edge",
    "Either", "Ensuring", "Pred", "RewardMachine", "Seq", "Spec", "SpecError", "SpecSyntaxError",
    "UnknownPredicateError", "achieve", "any_order", "atom", "atoms_of", "compile_graph",
    "compile_reward_machine", "compile_spec", "either", "ensuring", "expand_any_order", "holds",
    "parse", "parse_pred", "pred_text", "quantitative", "satisfies", "seq", "spec_text",
    "to_json", "true",
]


@dataclass(frozen=True)
class CompiledSpec:
    """A spec with its abstract graph and reward machine over `props`."""
    spec: Spec
    props: tuple[str, ...]
    graph: AbstractGraph
    reward_machine: RewardMachine

    def to_json(self) -> dict:
        return {"graph": self.graph.to_json(), "reward_machine": self.reward_machine.to_json()}


def check_predicates(spec: Spec, predicates: Sequence[str], text: str | None = None) -> None:
    """Raise UnknownPredicateError for the first atom that `predicates` does not define."""
    known = set(predicates)
    for a in atoms_of(spec):
        if a.name not in known:
            raise UnknownPredicateError(a.name, list(predicates), text, a.pos)


ANY_ORDER_FORMS = ("lattice", "expanded")


def compile_spec(spec: Spec | str, predicates: Sequence[str] | None = None,
                 any_order: str = "lattice") -> CompiledSpec:
    """Parse (if text), check names against `predicates` (the domain's, in its label order) and
    compile. Without `predicates` the props are the formula's atoms in order of appearance.

    `any_order="expanded"` builds the abstract graph of the spec with every `any_order` written
    out as the plain `or` of its orderings (`expand_any_order`): one chain per ordering, no
    shared subset nodes, so more sub-tasks (search and rescue: 120 edges against the lattice's
    33). The language is the same, so the reward machine (a minimal DFA, unique) is compiled
    from the lattice form, which is also far cheaper to determinise."""
    if any_order not in ANY_ORDER_FORMS:
        raise ValueError(f"any_order must be one of {', '.join(ANY_ORDER_FORMS)}, "
                         f"got {any_order!r}")
    text = spec if isinstance(spec, str) else None
    tree = parse(spec) if text is not None else spec
    if predicates is not None:
        check_predicates(tree, predicates, text)
        props = tuple(predicates)
    else:
        props = tuple(a.name for a in atoms_of(tree))
    graph = compile_graph(expand_any_order(tree) if any_order == "expanded" else tree)
    return CompiledSpec(tree, props, graph, compile_reward_machine(tree, props))


def to_json(text: Spec | str, predicates: Sequence[str] | None = None) -> dict:
    """Exactly what `python -m lsts_jax.spec FORMULA --json` prints."""
    return compile_spec(text, predicates).to_json()
