"""Tests of :mod:`finite_empc.system`: constructors, the order rule, CSR arrays, bad input."""

import math
import re
from fractions import Fraction

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings

from finite_empc import FiniteSystem, solve
from finite_empc.models import motivating_example
from test_dp import INPUT_LABELS, small_systems

T = FiniteSystem.from_transitions
A = FiniteSystem.from_arrays


def csr(system):
    """Everything that defines a compiled system."""
    return (system.states, system.exact, system.indptr.tolist(), system.heads.tolist(), system.tails.tolist(),
            [system.arithmetic.output(c) for c in system.costs], list(system.inputs))


def all_values(system, N=4):
    sol = solve(system, N)
    return [sol.values(n).tolist() for n in range(1, N + 1)], [
        [sol.first_inputs(x, n) for x in system.states] for n in range(1, N + 1)]


# ------------------------------------------------------------ constructors agree
@settings(max_examples=60)
@given(data=small_systems())
def test_constructors_give_the_same_system(data):
    labels, transitions = data
    ref = T(transitions, states=labels)
    assert ref.transitions == [(x, u, y, Fraction(c)) for x, u, y, c in transitions]
    # from_arrays with state indices, the label list and the input labels
    idx = {s: i for i, s in enumerate(labels)}
    inputs = np.empty(len(transitions), dtype=object)
    inputs[:] = [u for _, u, _, _ in transitions]
    costs = np.empty(len(transitions), dtype=object)
    costs[:] = [c for *_, c in transitions]
    arr = A(np.array([idx[x] for x, *_ in transitions]), np.array([idx[y] for _, _, y, _ in transitions]),
            costs, input=inputs, labels=labels)
    assert csr(arr) == csr(ref)
    assert arr.transitions == ref.transitions
    # from_networkx of a MultiDiGraph built edge by edge (no order attribute: G.edges order)
    G = nx.MultiDiGraph()
    G.add_nodes_from(labels)
    for x, u, y, c in transitions:
        G.add_edge(x, y, key=u, cost=c, input=u)
    by_edges = [(x, d["input"], y, d["cost"]) for x, y, d in G.edges(data=True)]
    assert csr(FiniteSystem.from_networkx(G)) == csr(T(by_edges, states=labels))
    # to_networkx round trip keeps the given transition order (the first-listed rule)
    back = FiniteSystem.from_networkx(ref.to_networkx())
    assert csr(back) == csr(ref) and back.transitions == ref.transitions
    # from_function lists transitions state by state, inputs in the given order
    table = {(x, u): (y, c) for x, u, y, c in transitions}
    fun = FiniteSystem.from_function(labels, INPUT_LABELS, lambda x, u: table.get((x, u), (None,))[0],
                                     lambda x, u: table[(x, u)][1])
    rank = {u: k for k, u in enumerate(INPUT_LABELS)}
    ordered = sorted(transitions, key=lambda t: (idx[t[0]], rank[t[1]]))
    assert csr(fun) == csr(T(ordered, states=labels))
    assert all_values(fun) == all_values(T(ordered, states=labels))
    assert all_values(arr) == all_values(ref) == all_values(back)


def test_digraph_uses_head_as_default_input():
    G = nx.DiGraph()
    G.add_edge(-1, -1, cost=1)
    G.add_edge(-1, 0, cost=1)
    G.add_edge(0, 1, cost=0)
    G.add_edge(1, 0, cost=Fraction(3, 2))
    s = FiniteSystem.from_networkx(G)
    assert s.transitions == motivating_example().transitions
    assert csr(s) == csr(motivating_example())
    # from_arrays without inputs: the head's label too
    a = A(np.array([0, 0, 1, 2]), np.array([0, 1, 2, 1]), np.array([1, 1, 0, Fraction(3, 2)], dtype=object),
          labels=[-1, 0, 1])
    assert csr(a) == csr(motivating_example())
    assert all_values(a) == all_values(s) == all_values(motivating_example())


def test_digraph_input_attribute_and_custom_attribute_names():
    G = nx.DiGraph()
    G.add_edge("a", "b", w=2, act="go")
    G.add_edge("b", "a", w=1.5)
    s = FiniteSystem.from_networkx(G, cost="w", input="act")
    assert s.transitions == [("a", "go", "b", 2.0), ("b", "a", "a", 1.5)]
    assert not s.exact


def test_multidigraph_with_parallel_edges():
    G = nx.MultiDiGraph()
    G.add_edge("x", "y", cost=3, input="slow")
    G.add_edge("x", "y", cost=1, input="fast")
    G.add_edge("y", "x", cost=0, input="back")
    G.add_node("isolated")
    s = FiniteSystem.from_networkx(G)
    assert s.states == ("x", "y", "isolated")
    sol = solve(s, 2)
    assert sol.first_inputs("x", 1) == {"fast"} and sol.value("isolated", 1) == math.inf


def test_multidigraph_parallel_edges_without_input_repeat_a_pair():
    G = nx.MultiDiGraph()
    G.add_edge("x", "y", cost=3)
    G.add_edge("x", "y", cost=1)
    with pytest.raises(ValueError, match=re.escape("repeats the (state, input) pair ('x', 'y')")):
        FiniteSystem.from_networkx(G)


def test_to_networkx_round_trip_keeps_interleaved_order_and_tie_breaking():
    # state "a" lists input 2 before input 1, both optimal: the first-listed rule picks 2, also after a round trip
    s = T([("a", 2, "b", 1), ("b", 0, "a", 0), ("a", 1, "b", 1)])
    G = s.to_networkx()
    assert isinstance(G, nx.MultiDiGraph)
    assert sorted((x, y, d["input"], d["cost"], d["order"]) for x, y, d in G.edges(data=True)) == [
        ("a", "b", 1, 1, 2), ("a", "b", 2, 1, 0), ("b", "a", 0, 0, 1)]
    back = FiniteSystem.from_networkx(G)
    assert back.transitions == s.transitions
    for system in (s, back):
        assert solve(system, 3).open_loop("a", 1) == (("a", "b"), (2,))
        assert system.transitions_from("a") == [(2, "b", 1), (1, "b", 1)]


# ------------------------------------------------------------ order rule, modes, accessors
def test_states_in_first_seen_order():
    s = T([("b", 0, "c", 1), ("a", 0, "b", 1), ("c", 0, "d", 0), ("c", 1, "a", 0)])
    assert s.states == ("b", "c", "a", "d")
    assert [s.index(x) for x in s.states] == [0, 1, 2, 3]
    assert s.out_degree.tolist() == [1, 2, 1, 0]
    assert s.indptr.tolist() == [0, 1, 3, 4, 4]


def test_given_states_order_and_dead_ends():
    s = T([("a", 0, "b", 1)], states=["z", "b", "a"])
    assert s.states == ("z", "b", "a")
    sol = solve(s, 2)
    assert sol.value("z", 1) == math.inf and sol.value("b", 1) == math.inf
    assert sol.value("a", 1) == 1 and sol.value("a", 2) == math.inf
    assert sol.values(1).tolist() == [math.inf, math.inf, 1]


def test_transitions_keep_given_order_within_and_across_rows():
    given_order = [("a", "u", "b", 2), ("b", "u", "a", 1), ("a", "v", "a", 0), ("b", "v", "b", 5), ("a", "w", "b", 1)]
    s = T(given_order)
    assert s.transitions == [(x, u, y, Fraction(c)) for x, u, y, c in given_order]
    assert list(s.inputs) == ["u", "v", "w", "u", "v"]  # CSR: grouped by state, given order inside a row
    assert s.tails.tolist() == [0, 0, 0, 1, 1]
    assert [s.position_of("a", u) for u in "uvw"] == [0, 1, 2]
    assert s.transitions_from("b") == [("u", "a", 1), ("v", "b", 5)]


def test_mode_decision():
    assert T([("a", 0, "a", 1), ("a", 1, "a", Fraction(1, 3))]).exact
    assert not T([("a", 0, "a", 1), ("a", 1, "a", 0.5)]).exact
    forced = T([("a", 0, "a", 0.1)], exact=True)
    assert forced.exact and forced.transitions[0][3] == Fraction(0.1)
    flt = T([("a", 0, "a", Fraction(1, 3))], exact=False)
    assert not flt.exact and flt.costs.dtype == np.float64 and flt.transitions[0][3] == 1 / 3
    assert A(np.array([0]), np.array([0]), np.array([2])).exact
    assert not A(np.array([0]), np.array([0]), np.array([2]), exact=False).exact
    assert A(np.array([0]), np.array([0]), np.array([0.5]), exact=True).transitions[0][3] == Fraction(1, 2)
    with pytest.raises(TypeError, match=r"exact='yes'"):
        T([("a", 0, "a", 1)], exact="yes")


def test_tolerance_arguments_are_checked_and_kept():
    s = T([("a", 0, "a", 1.0)], atol=1e-6, rtol=0)
    assert (s.arithmetic.atol, s.arithmetic.rtol) == (1e-6, 0)
    with pytest.raises(ValueError, match=r"atol=-1"):
        T([("a", 0, "a", 1.0)], atol=-1)
    with pytest.raises(ValueError, match=r"rtol=nan"):
        T([("a", 0, "a", 1.0)], rtol=math.nan)


def test_from_arrays_defaults_and_isolated_states():
    s = A(np.array([0, 1]), np.array([1, 0]), np.array([1.0, 2.0]), n_states=4)
    assert s.states == (0, 1, 2, 3) and s.out_degree.tolist() == [1, 1, 0, 0]
    assert list(s.inputs) == [1, 0]
    assert solve(s, 1).value(3, 1) == math.inf


def test_from_arrays_unsorted_sources_keep_given_order():
    s = A(np.array([1, 0, 1, 0]), np.array([0, 1, 1, 0]), np.array([1.0, 2.0, 3.0, 4.0]), input=np.array([7, 8, 9, 6]))
    assert s.transitions == [(1, 7, 0, 1.0), (0, 8, 1, 2.0), (1, 9, 1, 3.0), (0, 6, 0, 4.0)]
    assert list(s.inputs) == [8, 6, 7, 9]


def test_from_arrays_does_not_freeze_or_alias_the_callers_arrays():
    src, tgt = np.array([0, 0, 1], dtype=np.int32), np.array([0, 1, 0], dtype=np.int32)
    cost, inp = np.array([1.0, 0.0, 2.0]), np.array([5, 6, 7])
    s = A(src, tgt, cost, input=inp)
    for arr in (src, tgt, cost, inp):
        assert arr.flags.writeable
    cost[0] = 100.0
    tgt[0] = 1
    assert s.costs[0] == 1.0 and s.heads[0] == 0
    tgt = np.array([0, 1, 0], dtype=np.int32)
    s2 = A(src, tgt, cost)  # default inputs = heads
    assert tgt.flags.writeable
    tgt[:] = 1
    assert list(s2.inputs) == [0, 1, 0] and s2.heads.tolist() == [0, 1, 0]


def test_system_arrays_are_read_only():
    s = motivating_example()
    for arr in (s.indptr, s.heads, s.tails, s.costs, s.inputs):
        with pytest.raises(ValueError):
            arr[0] = arr[0]


def test_from_arrays_large_is_vectorised():
    # 2e5 transitions build quickly (no per-transition Python loop in float mode)
    import time
    S, D = 20_000, 10
    rng = np.random.default_rng(1)
    src = np.repeat(np.arange(S), D)
    t = time.perf_counter()
    s = A(src, rng.integers(0, S, S * D), rng.random(S * D), input=np.tile(np.arange(D), S))
    assert time.perf_counter() - t < 2.0
    assert s.n_transitions == S * D and not s.exact


# ------------------------------------------------------------ bad input
@pytest.mark.parametrize("c, exc, shown", [
    (math.nan, ValueError, "is nan"), (math.inf, ValueError, "is inf"), (-math.inf, ValueError, "is -inf"),
    (True, TypeError, "is a bool"), (np.bool_(False), TypeError, "is a bool"), (1j, TypeError, "is complex"),
    ("1", TypeError, "is str"), (None, TypeError, "is NoneType"), (np.float64("nan"), ValueError, "is np.float64(nan)"),
])
def test_bad_cost_in_from_transitions(c, exc, shown):
    with pytest.raises(exc, match=re.escape(f"cost of transition #1 ('b', 0, 'a', {c!r}) {shown}")):
        T([("a", 0, "b", 1), ("b", 0, "a", c)])


def test_repeated_state_input_pair():
    with pytest.raises(ValueError, match=re.escape("transition #2 ('a', 0, 'c', 5) repeats the (state, input) pair ('a', 0)")):
        T([("a", 0, "b", 1), ("b", 0, "a", 1), ("a", 0, "c", 5)])


@pytest.mark.parametrize("t, what", [((["a"], 0, "b", 1), "state ['a'] is unhashable"),
                                     (("a", {0}, "b", 1), "input {0} is unhashable"),
                                     (("a", 0, {"b": 1}, 1), "next state {'b': 1} is unhashable")])
def test_unhashable_labels(t, what):
    with pytest.raises(TypeError, match=re.escape(what)):
        T([t])


@pytest.mark.parametrize("t", [("a", 0, "b"), "abcd", ("a", 0, "b", 1, 2), 5])
def test_malformed_transition(t):
    with pytest.raises(ValueError, match=re.escape(f"transition #0 {t!r}: expected a 4-tuple")):
        T([t])


def test_empty_systems():
    with pytest.raises(ValueError, match="empty system"):
        T([])
    with pytest.raises(ValueError, match="empty system"):
        T(iter([]), states=["a"])
    with pytest.raises(ValueError, match="empty system"):
        A(np.array([], dtype=int), np.array([], dtype=int), np.array([]))
    with pytest.raises(ValueError, match="empty system"):
        FiniteSystem.from_function([0, 1], [0], lambda x, u: None, lambda x, u: 0)
    with pytest.raises(ValueError, match="empty system"):
        FiniteSystem.from_networkx(nx.DiGraph([]))


def test_states_argument_errors():
    with pytest.raises(ValueError, match=re.escape("state 'q' is not in the given states")):
        T([("a", 0, "q", 1)], states=["a"])
    with pytest.raises(ValueError, match=re.escape("state 'a' appears twice")):
        T([("a", 0, "a", 1)], states=["a", "a"])
    with pytest.raises(TypeError, match=re.escape("state ['a'] is unhashable")):
        T([("a", 0, "a", 1)], states=[["a"]])


def test_unknown_state_in_system_accessors():
    s = motivating_example()
    for call in (lambda: s.index(2), lambda: s.transitions_from(2), lambda: s.position_of(2, 0)):
        with pytest.raises(ValueError, match=r"unknown state 2: expected one of the system's states \(-1, 0, 1\)"):
            call()
    with pytest.raises(ValueError, match=r"unknown state \[0\]"):
        s.index([0])
    with pytest.raises(ValueError, match=r"input 5 is not feasible at state 0: feasible inputs are \[1\]"):
        s.position_of(0, 5)
    assert 0 in s and 2 not in s and [0] not in s


def test_from_function_bad_next_state_and_costs():
    with pytest.raises(ValueError, match=re.escape("f(1, 'up') = 2 is not one of the given states")):
        FiniteSystem.from_function([0, 1], ["up"], lambda x, u: x + 1, lambda x, u: 0)
    with pytest.raises(ValueError, match=re.escape("cost of transition #0 (0, 'up', 1, nan) is nan")):
        FiniteSystem.from_function([0, 1], ["up"], lambda x, u: 1, lambda x, u: math.nan)
    with pytest.raises(TypeError, match=re.escape("state [0] is unhashable")):
        FiniteSystem.from_function([[0]], ["up"], lambda x, u: None, lambda x, u: 0)


def test_from_networkx_errors():
    G = nx.DiGraph()
    G.add_edge("a", "b", cost=1)
    G.add_edge("b", "a", price=1)
    with pytest.raises(ValueError, match=re.escape("edge ('b', 'a') has no 'cost' attribute")):
        FiniteSystem.from_networkx(G)
    M = nx.MultiDiGraph()
    M.add_edge("a", "b", key=7, input=0)
    with pytest.raises(ValueError, match=re.escape("edge ('a', 'b', 7) has no 'cost' attribute")):
        FiniteSystem.from_networkx(M)
    with pytest.raises(ValueError, match="undirected graph"):
        FiniteSystem.from_networkx(nx.Graph([(0, 1)]))
    bad = nx.DiGraph()
    bad.add_edge("a", "b", cost=math.nan)
    with pytest.raises(ValueError, match=re.escape("cost of transition #0 ('a', 'b', 'b', nan) is nan")):
        FiniteSystem.from_networkx(bad)


@pytest.mark.parametrize("kw, exc, shown", [
    (dict(target=[1]), ValueError, "same length: got 2, 1"),
    (dict(cost=[1.0]), ValueError, "same length: got 2, 2, (1,)"),
    (dict(input=[0]), ValueError, "input must have shape (2,), got (1,)"),
    (dict(target=[1, 2], labels=["p", "q"]), ValueError, "target[1] = 2 is out of range: expected 0 <= index < 2"),
    (dict(source=[0, -1]), ValueError, "source[1] = -1 is out of range"),
    (dict(target=[1, 5], n_states=3), ValueError, "target[1] = 5 is out of range: expected 0 <= index < 3"),
    (dict(source=[0.0, 1.0]), TypeError, "source must hold integer state indices, got dtype float64"),
    (dict(target=[1.5, 0]), TypeError, "target must hold integer state indices, got dtype float64"),
    (dict(target=[True, False]), TypeError, "target must hold integer state indices, got dtype bool"),
    (dict(source=[[0, 1]]), ValueError, "source must be a 1-D array"),
    (dict(cost=[1.0, math.nan]), ValueError, "cost[1] of transition 1 -> 0 is nan"),
    (dict(cost=[math.inf, 1.0]), ValueError, "cost[0] of transition 0 -> 1 is inf"),
    (dict(cost=[True, False]), TypeError, "cost has dtype bool"),
    (dict(cost=[1j, 2]), TypeError, "cost has complex dtype"),
    (dict(cost=np.array(["a", "b"])), TypeError, "cost has dtype <U1"),
    (dict(cost=np.array([1, "b"], dtype=object)), TypeError, "cost[1] of transition 1 -> 0 is str ('b')"),
    (dict(cost=np.array([1, True], dtype=object)), TypeError, "cost[1] of transition 1 -> 0 is a bool"),
    (dict(labels=["p", "p"]), ValueError, "repeated state label"),
    (dict(labels=[["p"], "q"]), TypeError, "state label ['p'] is unhashable"),
    (dict(input=np.array(["u", "u"], dtype=object)), None, None),
])
def test_from_arrays_bad_input(kw, exc, shown):
    args = dict(source=[0, 1], target=[1, 0], cost=[1.0, 2.0])
    args.update(kw)
    args = {k: (np.asarray(v) if k in ("source", "target", "cost") else v) for k, v in args.items()}
    if exc is None:  # the same input label at different states is fine
        A(**args)
        return
    with pytest.raises(exc, match=re.escape(shown)):
        A(**args)


def test_from_arrays_repeated_pairs_name_the_pair():
    with pytest.raises(ValueError, match=re.escape("transition #2 repeats the (state, input) pair (0, 1)")):
        A(np.array([0, 1, 0]), np.array([1, 0, 1]), np.array([1.0, 2.0, 3.0]))
    with pytest.raises(ValueError, match=re.escape("transition #1 repeats the (state, input) pair ('p', 'u')")):
        A(np.array([0, 0]), np.array([0, 1]), np.array([1.0, 2.0]), input=np.array(["u", "u"], dtype=object),
          labels=["p", "q"])
    with pytest.raises(ValueError, match=re.escape("transition #3 repeats the (state, input) pair (1, 4)")):
        A(np.array([1, 0, 0, 1]), np.array([0, 1, 0, 1]), np.array([1.0, 2.0, 3.0, 0.0]), input=np.array([4, 4, 5, 4]))
    with pytest.raises(TypeError, match=re.escape("input of transition #1 [0] is unhashable")):
        A(np.array([0, 1]), np.array([1, 0]), np.array([1.0, 2.0]), input=np.array(["u", [0]], dtype=object))
