"""Text syntax of SPECTRL specifications -> AST (lsts_jax.spec.ast).

Grammar (loosest first; `ensuring` is postfix and binds tightest at the spec level)::

    spec     := seq EOF
    seq      := choice (';' choice)*
    choice   := guarded ('or' guarded)*
    guarded  := primary ('ensuring' pred)*
    primary  := 'achieve' pred | 'any_order' '(' seq (',' seq)* ')' | '(' seq ')'
    pred     := conj ('|' conj)*
    conj     := unary (('&' | 'and') unary)*
    unary    := ('!' | 'not') unary | 'true' | NAME | '(' pred ')'

NAME is `[A-Za-z_][A-Za-z0-9_]*` and not a keyword. `or` is spec-level choice, `|` the
predicate-level disjunction: the two never compete, so `achieve a | b or achieve c` is
unambiguous. Errors raise SpecSyntaxError with line, column and a caret excerpt.
"""

from __future__ import annotations

import re

from .ast import (Achieve, And, AnyOrder, Atom, Either, Ensuring, Not, Or, Pred, Seq, Spec,
                  true)
from .errors import SpecSyntaxError

KEYWORDS = {"achieve", "ensuring", "or", "and", "not", "true", "any_order"}
_TOKEN = re.compile(r"\s*(?:(?P<name>[A-Za-z_][A-Za-z0-9_]*)|(?P<op>[;(),&|!])|(?P<bad>\S))")


class _Tok:
    __slots__ = ("kind", "text", "line", "col")

    def __init__(self, kind, text, line, col):
        self.kind, self.text, self.line, self.col = kind, text, line, col

    def describe(self) -> str:
        return "end of input" if self.kind == "eof" else repr(self.text)


def _tokenize(text: str) -> list[_Tok]:
    toks, pos = [], 0
    line_starts = [0] + [i + 1 for i, c in enumerate(text) if c == "\n"]

    def where(i):
        line = max(k for k, s in enumerate(line_starts) if s <= i)
        return line + 1, i - line_starts[line] + 1

    while True:
        m = _TOKEN.match(text, pos)
        if m is None:  # only trailing whitespace left
            toks.append(_Tok("eof", "", *where(len(text.rstrip()))))
            return toks
        start = m.start(m.lastgroup)
        if m.lastgroup == "bad":
            raise SpecSyntaxError(f"unexpected character {m.group('bad')!r}", text, *where(start))
        kind = "op" if m.lastgroup == "op" else (
            "kw" if m.group("name") in KEYWORDS else "name")
        toks.append(_Tok(kind, m.group(m.lastgroup), *where(start)))
        pos = m.end()


class _Parser:
    def __init__(self, text: str):
        self.text = text
        self.toks = _tokenize(text)
        self.i = 0

    # -- token helpers
    @property
    def tok(self) -> _Tok:
        return self.toks[self.i]

    def at(self, *texts: str) -> bool:
        return self.tok.kind in ("op", "kw") and self.tok.text in texts

    def take(self) -> _Tok:
        t = self.tok
        self.i += 1
        return t

    def error(self, expected: str, tok: _Tok | None = None):
        tok = tok or self.tok
        raise SpecSyntaxError(f"expected {expected}, found {tok.describe()}", self.text,
                              tok.line, tok.col)

    def expect(self, text: str, what: str | None = None) -> _Tok:
        if not self.at(text):
            self.error(what or repr(text))
        return self.take()

    # -- spec level
    def parse_spec(self) -> Spec:
        if self.tok.kind == "eof":
            self.error("a specification (e.g. 'achieve goal')")
        s = self.seq()
        if self.tok.kind != "eof":
            self.error("';', 'or', 'ensuring' or end of input")
        return s

    def seq(self) -> Spec:
        parts = [self.choice()]
        while self.at(";"):
            self.take()
            parts.append(self.choice())
        return parts[0] if len(parts) == 1 else Seq(tuple(parts))

    def choice(self) -> Spec:
        parts = [self.guarded()]
        while self.at("or"):
            self.take()
            parts.append(self.guarded())
        return parts[0] if len(parts) == 1 else Either(tuple(parts))

    def guarded(self) -> Spec:
        s = self.primary()
        while self.at("ensuring"):
            self.take()
            s = Ensuring(s, self.pred())
        return s

    def primary(self) -> Spec:
        if self.at("achieve"):
            self.take()
            return Achieve(self.pred())
        if self.at("any_order"):
            self.take()
            self.expect("(", "'(' after any_order")
            parts = [self.seq()]
            while self.at(","):
                self.take()
                parts.append(self.seq())
            self.expect(")", "',' or ')' to close any_order(")
            return AnyOrder(tuple(parts))
        if self.at("("):
            self.take()
            s = self.seq()
            self.expect(")", "')'")
            return s
        self.error("'achieve', 'any_order' or '(' to start a specification")

    # -- predicate level
    def pred(self) -> Pred:
        parts = [self.conj()]
        while self.at("|"):
            self.take()
            parts.append(self.conj())
        return parts[0] if len(parts) == 1 else Or(tuple(parts))

    def conj(self) -> Pred:
        parts = [self.unary()]
        while self.at("&", "and"):
            self.take()
            parts.append(self.unary())
        return parts[0] if len(parts) == 1 else And(tuple(parts))

    def unary(self) -> Pred:
        if self.at("!", "not"):
            self.take()
            return Not(self.unary())
        if self.at("true"):
            self.take()
            return true
        if self.tok.kind == "name":
            t = self.take()
            return Atom(t.text, pos=(t.line, t.col))
        if self.at("("):
            self.take()
            b = self.pred()
            self.expect(")", "')' to close the predicate")
            return b
        self.error("a predicate name, 'true', '!' or '('")


def parse(text: str) -> Spec:
    """Parse the text syntax into a Spec; raises SpecSyntaxError naming line and column."""
    if not isinstance(text, str):
        raise TypeError(f"parse() takes the formula as text, got {type(text).__name__}")
    return _Parser(text).parse_spec()


def parse_pred(text: str) -> Pred:
    """Parse a predicate alone (e.g. `hard_key & !lava`)."""
    p = _Parser(text)
    b = p.pred()
    if p.tok.kind != "eof":
        p.error("'&', '|' or end of input")
    return b
