"""Property tests: the compiled forms agree with the reference trace semantics.

For random formulas and random traces over a few atoms:
trace semantics == abstract-graph acceptance == reward-machine acceptance, and `any_order`
means exactly the `or` of its orderings (in every form, with as many q0 -> F paths).
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lsts_jax.spec import (compile_graph, compile_reward_machine, compile_spec,
                           expand_any_order, parse, satisfies, spec_text)
from lsts_jax.spec.ast import (Achieve, And, AnyOrder, Atom, Either, Ensuring, Not, Or, Seq,
                               true)

PROPS = ("a", "b", "c")

preds = st.recursive(
    st.sampled_from([Atom(p) for p in PROPS] + [true]),
    lambda sub: st.one_of(
        sub.map(Not),
        st.tuples(sub, sub).map(And),
        st.tuples(sub, sub).map(Or)),
    max_leaves=4)


def _specs(any_order: bool):
    def extend(sub):
        options = [
            st.tuples(sub, preds).map(lambda t: Ensuring(*t)),
            st.lists(sub, min_size=2, max_size=3).map(lambda xs: Seq(tuple(xs))),
            st.lists(sub, min_size=2, max_size=3).map(lambda xs: Either(tuple(xs))),
        ]
        if any_order:
            options.append(st.lists(sub, min_size=2, max_size=3)
                           .map(lambda xs: AnyOrder(tuple(xs))))
        return st.one_of(*options)
    return st.recursive(preds.map(Achieve), extend, max_leaves=5)


specs = _specs(any_order=True)
labels = st.fixed_dictionaries({p: st.booleans() for p in PROPS})
traces = st.lists(labels, min_size=1, max_size=7)
SETTINGS = settings(max_examples=300, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(specs, st.lists(traces, min_size=1, max_size=6))
def test_semantics_graph_and_reward_machine_agree(spec, trace_list):
    graph = compile_graph(spec)
    rm = compile_reward_machine(spec, PROPS)
    for trace in trace_list:
        want = satisfies(spec, trace)
        assert graph.accepts(trace) == want, (spec_text(spec), trace)
        assert rm.accepts(trace) == want, (spec_text(spec), trace)


@SETTINGS
@given(st.lists(_specs(any_order=False), min_size=2, max_size=3),
       st.lists(traces, min_size=1, max_size=6))
def test_any_order_equals_expanded_or(parts, trace_list):
    lattice = AnyOrder(tuple(parts))
    expanded = expand_any_order(lattice)
    g_lat, g_exp = compile_graph(lattice), compile_graph(expanded)
    assert g_lat.num_paths == g_exp.num_paths
    # the reward machine builds any_order on the lattice too: the same minimal machine
    rm_lat, rm_exp = (compile_reward_machine(s, PROPS) for s in (lattice, expanded))
    np.testing.assert_array_equal(rm_lat.delta, rm_exp.delta)
    assert (rm_lat.accepting, rm_lat.sink) == (rm_exp.accepting, rm_exp.sink)
    for trace in trace_list:
        want = satisfies(expanded, trace)
        assert satisfies(lattice, trace) == want
        assert g_lat.accepts(trace) == want
        assert g_exp.accepts(trace) == want


@pytest.mark.parametrize("n, lattice_nodes, chain_nodes", [(3, 8, 1 + 6 * 3), (4, 16, 1 + 24 * 4)])
def test_lattice_is_smaller_than_chains(n, lattice_nodes, chain_nodes):
    parts = tuple(Achieve(Atom(p)) for p in "abcd"[:n])
    assert compile_graph(AnyOrder(parts)).num_nodes == lattice_nodes
    assert compile_graph(expand_any_order(AnyOrder(parts))).num_nodes == chain_nodes


def test_compile_spec_expanded_form():
    """`any_order="expanded"`: the graph of the or-expansion, the lattice's reward machine (the
    same language: the property test above shows the machines are identical)."""
    text = "any_order(achieve a, achieve b, achieve c) ; achieve d"
    props = PROPS + ("d",)
    lat, exp = (compile_spec(text, props, form) for form in ("lattice", "expanded"))
    assert (len(lat.graph.edges), len(exp.graph.edges)) == (13, 24)
    assert exp.graph.num_nodes == compile_graph(expand_any_order(parse(text))).num_nodes
    assert lat.graph.num_paths == exp.graph.num_paths == 6
    np.testing.assert_array_equal(exp.reward_machine.delta, lat.reward_machine.delta)
    with pytest.raises(ValueError, match="any_order must be one of lattice, expanded"):
        compile_spec(text, props, "chains")


@SETTINGS
@given(specs)
def test_text_round_trip(spec):
    assert parse(spec_text(spec)) == spec


@SETTINGS
@given(specs)
def test_compiled_graph_is_a_pruned_topological_dag(spec):
    g = compile_graph(spec)
    assert all(e.src < e.dst for e in g.edges)          # topological numbering, acyclic
    assert g.initial == 0 and g.final
    assert all(not g.out_edges(f) for f in g.final)     # finals are sinks
    on_path = {i for path in g.paths() for i in path}
    assert on_path == set(range(len(g.edges)))          # nothing off a q0 -> F path survives
