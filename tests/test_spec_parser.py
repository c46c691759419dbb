"""Text syntax and DSL: same trees, precedence, round trips, and errors that name the place."""

import pytest

from lsts_jax.spec import (SpecSyntaxError, UnknownPredicateError, achieve, any_order, atom,
                           compile_spec, either, ensuring, parse, parse_pred, seq, spec_text,
                           true)
from lsts_jax.spec.ast import And, Atom, Either, Ensuring, Not, Or, Seq

hk, ek, door, goal, lava = map(atom, ["hard_key", "easy_key", "door_open", "goal", "lava"])


def test_gridworld_objective_text_equals_dsl(grid_spec):
    dsl = seq(either(achieve(hk), achieve(ek)), achieve(door), achieve(goal)).ensuring(~lava)
    assert parse(grid_spec) == dsl
    assert ensuring(seq(either(achieve(hk), achieve(ek)), achieve(door), achieve(goal)),
                    ~lava) == dsl


def test_precedence_ensuring_then_or_then_seq():
    s = parse("achieve a or achieve b ; achieve c ensuring d")
    assert isinstance(s, Seq)
    assert isinstance(s.parts[0], Either)
    assert s.parts[1] == Ensuring(achieve("c"), atom("d"))


def test_predicate_operators_and_keywords():
    assert parse_pred("a & b | !c") == Or((And((atom("a"), atom("b"))), Not(atom("c"))))
    assert parse_pred("a and not (b | c)") == And((atom("a"), Not(Or((atom("b"), atom("c"))))))
    assert parse_pred("true") == true
    assert (atom("a") & atom("b") & atom("c")) == And((atom("a"), atom("b"), atom("c")))


@pytest.mark.parametrize("text", [
    "achieve a",
    "achieve a & !b ensuring c | d",
    "(achieve a ; achieve b) or achieve c",
    "((achieve a or achieve b) ; achieve c ; achieve d) ensuring !e",
    "any_order(achieve a, achieve b ; achieve c, achieve d ensuring e) ; achieve f",
    "achieve a ensuring b ensuring c",
    "(achieve a ; achieve b) ; achieve c",
])
def test_text_round_trip(text):
    tree = parse(text)
    assert parse(spec_text(tree)) == tree


def test_any_order_dsl():
    assert parse("any_order(achieve a, achieve b)") == any_order(achieve("a"), achieve("b"))


@pytest.mark.parametrize("text, line, col, fragment", [
    ("achieve a ;; achieve b", 1, 12, "expected 'achieve'"),
    ("achieve", 1, 8, "expected a predicate"),
    ("achieve a or", 1, 13, "expected 'achieve'"),
    ("achieve (a & b", 1, 15, "')' to close the predicate"),
    ("achieve a $ b", 1, 11, "unexpected character '$'"),
    ("achieve a\n; achieve b c", 2, 13, "expected ';', 'or', 'ensuring' or end of input"),
    ("any_order(achieve a achieve b)", 1, 21, "',' or ')'"),
    ("", 1, 1, "expected a specification"),
    ("achieve or", 1, 9, "expected a predicate"),
])
def test_syntax_errors_name_line_and_column(text, line, col, fragment):
    with pytest.raises(SpecSyntaxError) as err:
        parse(text)
    assert (err.value.line, err.value.col) == (line, col)
    assert fragment in str(err.value)
    assert f"line {line}, column {col}" in str(err.value)
    assert str(err.value).splitlines()[-1].index("^") == col + 1  # caret under the column


def test_unknown_predicate_names_it_and_suggests(grid_predicates):
    with pytest.raises(UnknownPredicateError) as err:
        compile_spec("achieve hard_key ; achieve dor_open", grid_predicates)
    msg = str(err.value)
    assert "'dor_open'" in msg and "'door_open'" in msg and "line 1, column 28" in msg
    assert err.value.name == "dor_open"


def test_unknown_predicate_without_close_match_lists_known(grid_predicates):
    with pytest.raises(UnknownPredicateError, match="known predicates: hard_key, easy_key"):
        compile_spec(achieve(Atom("zzz")), grid_predicates)


def test_dsl_rejects_non_specs():
    with pytest.raises(TypeError):
        seq(achieve("a"), "b")
    with pytest.raises(ValueError):
        atom("not a name")
