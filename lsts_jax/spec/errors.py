"""Errors a person can act on: each names the place in the formula and what was expected."""

from __future__ import annotations

import difflib


class SpecError(ValueError):
    """Base class of every specification error (a ValueError, so callers may catch either)."""


def _excerpt(text: str, line: int, col: int) -> str:
    src = text.splitlines()[line - 1] if text.splitlines() else ""
    return f"\n  {src}\n  {' ' * (col - 1)}^"


class SpecSyntaxError(SpecError):
    """Malformed formula text; `line` and `col` are 1-based."""

    def __init__(self, message: str, text: str, line: int, col: int):
        self.message, self.text, self.line, self.col = message, text, line, col
        super().__init__(f"line {line}, column {col}: {message}{_excerpt(text, line, col)}")


class UnknownPredicateError(SpecError):
    """The formula names a predicate that the domain does not define."""

    def __init__(self, name: str, known: list[str] | tuple[str, ...],
                 text: str | None = None, pos: tuple[int, int] | None = None):
        self.name, self.known, self.pos = name, tuple(known), pos
        close = difflib.get_close_matches(name, self.known, n=3, cutoff=0.5)
        hint = (f"; did you mean {' or '.join(repr(c) for c in close)}?" if close
                else f"; known predicates: {', '.join(self.known) or '(none)'}")
        where = f"line {pos[0]}, column {pos[1]}: " if pos else ""
        excerpt = _excerpt(text, *pos) if text is not None and pos else ""
        super().__init__(f"{where}unknown predicate {name!r}{hint}{excerpt}")
