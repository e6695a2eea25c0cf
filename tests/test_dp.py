"""Tests of :mod:`finite_empc.dp` against the independent brute force of ``brute_force.py``.

Small random systems (up to 6 states, out-degree up to 3, with dead ends,
self-loops and parallel transitions to the same next state), horizons up to 7,
all four discount kinds; exact identities in exact mode (Lemma 'Dynamic
programming principle', eq. (dpp); Remark 'wlog_ell_nn' on shifting the cost),
float mode against exact mode, and every bad input of ``solve`` and ``Solution``.
"""

import math
import re
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from brute_force import WEIGHTS, BruteForce, half_linear
from finite_empc import FiniteSystem, cost, exponential, solve, trajectory, weights
from finite_empc.dp import bellman_step, candidates, row_min
from finite_empc.models import motivating_example

# The library's discounts, keyed like brute_force.WEIGHTS (which writes them out again independently).
DISCOUNTS = {"linear": "linear", "undiscounted": "undiscounted",
             "exponential(1/2)": exponential(Fraction(1, 2)),
             "half_linear": weights(half_linear, name="half-linear")}
KINDS = sorted(DISCOUNTS)
INPUT_LABELS = ("a", "b", 0, (1, 2))
COSTS = st.one_of(st.integers(-3, 3), st.fractions(-3, 3, max_denominator=4))


@st.composite
def small_systems(draw, max_states=6, max_degree=3, costs=COSTS):
    """``(labels, transitions)``: a random small system in exact arithmetic.

    Each state gets 0..max_degree transitions with distinct inputs to any
    states (self-loops and parallel transitions to one next state arise
    often); the transitions are listed in a random interleaved order.
    """
    n = draw(st.integers(1, max_states))
    labels = draw(st.sampled_from([list(range(n)), [f"s{i}" for i in range(n)], [(i, "t") for i in range(n)]]))
    transitions = []
    for i in range(n):
        deg = draw(st.integers(0, max_degree))
        inputs = draw(st.permutations(INPUT_LABELS))[:deg]
        for u in inputs:
            transitions.append((labels[i], u, labels[draw(st.integers(0, n - 1))], draw(costs)))
    if not transitions:
        transitions.append((labels[0], "a", labels[draw(st.integers(0, n - 1))], draw(costs)))
    order = draw(st.permutations(range(len(transitions))))
    return labels, [transitions[k] for k in order]


def build(labels, transitions, **kw):
    return FiniteSystem.from_transitions(transitions, states=labels, **kw)


def row_inputs(system, i, mask):
    lo, hi = system.indptr[i], system.indptr[i + 1]
    return [system.inputs[p] for p in range(lo, hi) if mask[p]]


# ------------------------------------------------------------ against brute force
@settings(max_examples=120)
@pytest.mark.parametrize("kind", KINDS)
@given(data=small_systems(), N=st.integers(1, 7))
def test_exact_solve_matches_brute_force(kind, data, N):
    labels, transitions = data
    system = build(labels, transitions)
    assert system.exact
    bf = BruteForce(transitions, labels)
    w = WEIGHTS[kind]
    sol = solve(system, N, DISCOUNTS[kind])
    for n in range(1, N + 1):
        values = sol.values(n)
        mask = sol.optimal_mask(n)
        policy = sol.policy(n)
        for i, x in enumerate(system.states):
            opt = bf.optimum(x, n, w)
            v = sol.value(x, n)
            assert v == opt.value and values[i] == opt.value, (x, n)
            assert isinstance(v, Fraction) or v == math.inf
            firsts = sol.first_inputs(x, n)
            assert isinstance(firsts, frozenset) and firsts == opt.first_inputs, (x, n)
            # optimal_mask / policy agree with first_inputs and the first-listed rule
            listed = row_inputs(system, i, mask)
            assert frozenset(listed) == firsts and len(listed) == len(firsts)
            if opt.value == math.inf:
                assert policy[i] == -1
                with pytest.raises(ValueError, match="infeasible"):
                    sol.open_loop(x, n)
                continue
            assert system.inputs[policy[i]] == listed[0] and system.tails[policy[i]] == i
            states, inputs = sol.open_loop(x, n)
            assert inputs == opt.sequence and states == opt.states, (x, n)
            assert cost(system, x, inputs, DISCOUNTS[kind], n) == opt.value
            assert bf.cost(x, inputs, w) == opt.value


@settings(max_examples=60)
@pytest.mark.parametrize("kind", KINDS)
@given(data=small_systems(), N=st.integers(2, 7), k_frac=st.floats(0, 1))
def test_optimal_mask_at_later_steps_matches_brute_force_tail(kind, data, N, k_frac):
    # step k of the horizon-N problem minimises sum_{j >= k} w_N(j) l: a horizon N-k problem with weights w_N(k+j)
    labels, transitions = data
    system = build(labels, transitions)
    bf = BruteForce(transitions, labels)
    w = WEIGHTS[kind]
    k = min(N - 1, int(k_frac * N))
    sol = solve(system, N, DISCOUNTS[kind])
    mask = sol.optimal_mask(N, k)
    for i, x in enumerate(system.states):
        opt = bf.optimum(x, N - k, lambda m, j: w(N, k + j))
        assert frozenset(row_inputs(system, i, mask)) == opt.first_inputs, (x, k)


@settings(max_examples=80)
@given(data=small_systems(), N=st.integers(1, 7), seed=st.randoms(use_true_random=False))
def test_cost_of_random_sequences_matches_brute_force(data, N, seed):
    labels, transitions = data
    system = build(labels, transitions)
    bf = BruteForce(transitions, labels)
    for kind in KINDS:
        for x in system.states:
            seqs = [s for s in bf.sequences(x, min(N, 4))]
            if not seqs:
                continue
            inputs, states, _ = seed.choice(seqs)
            assert trajectory(system, x, inputs)[0] == states
            # J_T^{w_N} with T = len(inputs) <= N (eq. (costfct))
            assert cost(system, x, inputs, DISCOUNTS[kind], max(N, len(inputs))) == \
                bf.cost(x, inputs, WEIGHTS[kind], max(N, len(inputs)))


# ------------------------------------------------------------ float mode
@settings(max_examples=80)
@pytest.mark.parametrize("kind", KINDS)
@given(data=small_systems(), N=st.integers(1, 7))
def test_float_mode_agrees_with_exact_mode(kind, data, N):
    labels, transitions = data
    exact = build(labels, transitions)
    flt = build(labels, transitions, exact=False)
    assert not flt.exact and flt.costs.dtype == np.float64
    bf = BruteForce(transitions, labels)
    se, sf = solve(exact, N, DISCOUNTS[kind]), solve(flt, N, DISCOUNTS[kind])
    for n in range(1, N + 1):
        ve, vf = se.values(n), sf.values(n)
        assert vf.dtype == np.float64
        for i, x in enumerate(exact.states):
            if ve[i] == math.inf:
                assert vf[i] == math.inf
                assert sf.first_inputs(x, n) == frozenset()
                continue
            assert isinstance(sf.value(x, n), float)
            assert abs(vf[i] - float(ve[i])) <= 1e-9 * (1 + abs(float(ve[i]))), (x, n)
            opt = bf.optimum(x, n, WEIGHTS[kind])
            gaps = [J - opt.value for J in opt.first_costs.values() if J != opt.value]
            if all(g > Fraction(1, 10**6) for g in gaps):  # no near-tie that the tolerance may merge
                assert sf.first_inputs(x, n) == se.first_inputs(x, n), (x, n)
                assert np.array_equal(sf.policy(n), se.policy(n))


def test_float_tolerance_decides_near_ties():
    # two ways from "a": cost 1 and cost 1 + 1e-12 (tied within the default tolerance) or 1 + 1e-3 (not)
    for delta, tied in ((1e-12, True), (1e-3, False)):
        s = FiniteSystem.from_transitions([("a", "u", "b", 1.0), ("a", "v", "b", 1.0 + delta), ("b", "w", "b", 0.0)])
        assert solve(s, 1).first_inputs("a", 1) == ({"u", "v"} if tied else {"u"})
    strict = s.with_tolerance(atol=0.0, rtol=0.0)
    s2 = FiniteSystem.from_transitions([("a", "u", "b", 1.0), ("a", "v", "b", 1.0 + 1e-12), ("b", "w", "b", 0.0)])
    assert solve(s2.with_tolerance(atol=0.0, rtol=0.0), 1).first_inputs("a", 1) == {"u"}
    assert strict.arithmetic.atol == 0.0


# ------------------------------------------------------------ exact identities
@settings(max_examples=150)
@given(data=small_systems(), N=st.integers(1, 7))
def test_dynamic_programming_principle_holds_exactly(data, N):
    # Lemma 'Dynamic programming principle', eq. (dpp): V_n(x) = l(x, mu) + (n-1)/n V_{n-1}(f(x, mu)),
    # with equality exactly for the optimal first inputs and > for every other feasible input.
    labels, transitions = data
    system = build(labels, transitions)
    sol = solve(system, N, "linear")
    for n in range(1, N + 1):
        for x in system.states:
            V = sol.value(x, n)
            firsts = sol.first_inputs(x, n)
            rhs = {}
            for u, y, c in system.transitions_from(x):
                rhs[u] = c + (Fraction(n - 1, n) * sol.value(y, n - 1) if n > 1 else 0)
            assert V == min(rhs.values(), default=math.inf)
            if V == math.inf:
                assert firsts == frozenset()
                continue
            for u, r in rhs.items():
                assert (r == V) == (u in firsts) and r >= V, (x, n, u)


@settings(max_examples=120)
@given(data=small_systems(), N=st.integers(1, 7), b=st.fractions(Fraction(1, 4), 2, max_denominator=4))
def test_one_step_recursions_of_undiscounted_and_exponential(data, N, b):
    # V_n = min_u l + V_{n-1}(f) (undiscounted) and V_n = min_u l + b V_{n-1}(f) (exponential(b))
    labels, transitions = data
    system = build(labels, transitions)
    for disc, factor in (("undiscounted", 1), (exponential(b), b)):
        sol = solve(system, N, disc)
        for n in range(1, N + 1):
            for x in system.states:
                rhs = {u: c + (factor * sol.value(y, n - 1) if n > 1 else 0) for u, y, c in system.transitions_from(x)}
                V = sol.value(x, n)
                assert V == min(rhs.values(), default=math.inf)
                assert sol.first_inputs(x, n) == (frozenset(u for u, r in rhs.items() if r == V) if V < math.inf
                                                  else frozenset())


@settings(max_examples=80)
@pytest.mark.parametrize("kind", KINDS)
@given(data=small_systems(), N=st.integers(1, 7), q=st.fractions(-5, 5, max_denominator=6))
def test_constant_shift_of_cost_keeps_minimizers(kind, data, N, q):
    # Remark 'wlog_ell_nn': l + q changes J_n by q sum_k w_n(k) and leaves every minimiser unchanged
    labels, transitions = data
    system = build(labels, transitions)
    shifted = build(labels, [(x, u, y, c + q) for x, u, y, c in transitions])
    s0, s1 = solve(system, N, DISCOUNTS[kind]), solve(shifted, N, DISCOUNTS[kind])
    for n in range(1, N + 1):
        total = sum(Fraction(WEIGHTS[kind](n, k)) for k in range(n))
        for x in system.states:
            v0 = s0.value(x, n)
            assert s1.value(x, n) == (v0 + q * total if v0 < math.inf else math.inf)
            assert s1.first_inputs(x, n) == s0.first_inputs(x, n)
            if v0 < math.inf:
                assert s1.open_loop(x, n) == s0.open_loop(x, n)
        assert np.array_equal(s1.policy(n), s0.policy(n))


@settings(max_examples=120)
@pytest.mark.parametrize("kind", KINDS)
@given(data=small_systems(), N=st.integers(1, 7))
def test_relative_values_plus_offset_is_values(kind, data, N):
    labels, transitions = data
    sol = solve(build(labels, transitions), N, DISCOUNTS[kind])
    for n in range(1, N + 1):
        rel, off, vals = sol.relative_values(n), sol.offset(n), sol.values(n)
        assert isinstance(off, Fraction)
        assert list(rel + off) == list(vals)
        finite = [r for r in rel if r != math.inf]
        if finite:
            assert min(finite) == 0  # renormalised: least finite entry is 0
        assert (rel == math.inf).tolist() == (vals == math.inf).tolist()


def test_linear_float_at_horizon_1e4_stays_accurate():
    # V_N - (N+1)/2 l* for the motivating example (l* = (1 + eps)/2) in float mode equals the exact value
    # computed on the same (binary) costs: the renormalisation keeps N V_N ~ N^2 l*/2 out of subtractions.
    N = 10_000
    flt = motivating_example(eps=0.1)
    assert not flt.exact
    ex = FiniteSystem.from_transitions(flt.transitions, exact=True)
    lstar_f, lstar_e = (1 + 0.1) / 2, (1 + Fraction(0.1)) / 2
    sf, se = solve(flt, N, "linear"), solve(ex, N, "linear")
    for x in flt.states:
        exact_gap = se.value(x, N) - Fraction(N + 1, 2) * lstar_e
        float_gap = sf.value(x, N) - (N + 1) / 2 * lstar_f
        assert abs(exact_gap) < 2
        assert abs(float_gap - float(exact_gap)) < 1e-10, x
        assert sf.first_inputs(x, N) == se.first_inputs(x, N)
    rel_f, rel_e = sf.relative_values(N), se.relative_values(N)
    assert np.allclose(rel_f, rel_e.astype(float), rtol=0, atol=1e-10)
    assert abs(sf.offset(N) - float(se.offset(N))) <= 1e-12 * float(se.offset(N))
    assert np.allclose(rel_f + sf.offset(N), sf.values(N), rtol=1e-15, atol=0)


def test_motivating_example_values_closed_form():
    # x = 0 with N = 2: 0 + (1/2)(3/2) = 3/4; x = -1 with N = 1: tie between u = -1 and u = 0
    sol = solve(motivating_example(), 2)
    assert sol.value(0, 2) == Fraction(3, 4)
    assert sol.first_inputs(-1, 1) == {-1, 0}
    assert sol.open_loop(-1, 1) == ((-1, -1), (-1,))  # the first-listed transition (-1, -1)


def test_default_discount_is_linear_and_names_work():
    s = motivating_example()
    assert solve(s, 4).values(4).tolist() == solve(s, 4, "linear").values(4).tolist()
    assert solve(s, 4, "undiscounted").value(0, 4) == Fraction(3)  # 0 + 3/2 + 0 + 3/2


def test_exponential_float_base_works_in_float_mode():
    s = motivating_example(eps=0.5)
    sol = solve(s, 3, exponential(0.5))
    assert sol.value(1, 2) == pytest.approx(1.5 + 0.5 * 0.0)


def test_kernels_on_a_dead_end():
    s = FiniteSystem.from_transitions([("a", 0, "b", 2), ("a", 1, "a", 1), ("b", 0, "c", 1)], states=["a", "b", "c"])
    prev = s.arithmetic.zeros(3)
    cand = candidates(s, 2, 1, prev)
    assert list(cand) == [4, 2, 2]
    assert list(row_min(s, cand)) == [2, 2, math.inf]
    U, delta = bellman_step(s, 2, 1, prev)
    assert delta == 2 and list(U) == [0, 0, math.inf]
    prev2 = np.array([1, 2, 0], dtype=object)
    assert list(candidates(s, 2, 3, prev2)) == [4 + 6, 2 + 3, 2 + 0]
    assert list(bellman_step(s, 2, 3, prev2)[0]) == [3, 0, math.inf]
    assert list(prev2) == [1, 2, 0] and list(prev) == [0, 0, 0]  # inputs are not modified
    fl = FiniteSystem.from_transitions(s.transitions, states=s.states, exact=False)
    assert candidates(fl, 2.0, 3.0, np.array([1.0, 2.0, 0.0])).tolist() == [10.0, 5.0, 2.0]
    assert list(bellman_step(fl, 1.0, 1.0, np.zeros(3))[0]) == [0.0, 0.0, math.inf]
    # prev of another dtype (ints) is converted to the system's number type
    assert list(bellman_step(fl, 1.0, 0.5, np.array([0, 2, 4]))[0]) == [0.0, 2.0, math.inf]
    U, delta = bellman_step(s, 1, 1, np.array([0, 2, 4]))
    assert list(U) == [0, 4, math.inf] and delta == 1 and all(type(v) is not np.int64 for v in U)


@settings(max_examples=60)
@given(data=small_systems(), block=st.integers(1, 4), N=st.integers(1, 5),
       prev=st.lists(st.one_of(st.integers(-5, 5), st.just(math.inf)), min_size=6, max_size=6))
def test_blocked_bellman_step_equals_unblocked_kernels(data, block, N, prev):
    # bellman_step runs over blocks of rows (block_sizes()["rows"] transitions); tiny blocks must give the same values
    from finite_empc import block_sizes
    from finite_empc._csr import row_blocks
    labels, transitions = data
    for system in (build(labels, transitions), build(labels, transitions, exact=False)):
        p = system.arithmetic.array(prev[:system.n_states])
        with block_sizes(rows=block):
            cuts = row_blocks(system.indptr)
            assert cuts[0] == 0 and cuts[-1] == system.n_states and np.all(np.diff(cuts) > 0)
            U, delta = bellman_step(system, 3, Fraction(1, 2), p)
            blocked = solve(system, N, "linear")
        best = row_min(system, candidates(system, 3, Fraction(1, 2), p))
        finite = best != math.inf
        assert delta == (min(best[finite]) if finite.any() else 0)
        assert list(U) == list(best - delta)
        whole = solve(system, N, "linear")
        assert [blocked.values(n).tolist() for n in range(1, N + 1)] == [whole.values(n).tolist() for n in range(1, N + 1)]


def test_dead_end_values_are_infinite():
    s = FiniteSystem.from_transitions([("a", 0, "b", 1), ("b", 0, "d", 1), ("a", 1, "a", 5)])
    sol = solve(s, 3)
    assert sol.value("d", 1) == math.inf and sol.first_inputs("d", 3) == frozenset()
    assert sol.value("b", 1) == 1 and sol.value("b", 2) == math.inf
    assert sol.first_inputs("a", 2) == {0} and sol.value("a", 2) == 1 + Fraction(1, 2) * 1
    assert sol.first_inputs("a", 3) == {1} and sol.value("a", 3) == 5 + Fraction(2, 3) * Fraction(3, 2)
    assert sol.policy(3).tolist()[s.index("d")] == -1
    with pytest.raises(ValueError, match=r"horizon=2 is infeasible from state 'b'"):
        sol.open_loop("b", 2)


# ------------------------------------------------------------ bad input
@pytest.fixture
def sol():
    return solve(motivating_example(), 3)


@pytest.mark.parametrize("call", ["value", "first_inputs", "open_loop"])
def test_unknown_state_names_the_state(sol, call):
    with pytest.raises(ValueError, match=r"unknown state 'nowhere'"):
        getattr(sol, call)("nowhere", 2)


def test_unknown_state_in_cost_and_trajectory():
    s = motivating_example()
    with pytest.raises(ValueError, match=r"unknown state 7"):
        cost(s, 7, [0])
    with pytest.raises(ValueError, match=r"unknown state 7"):
        trajectory(s, 7, [0])


def test_infeasible_input_in_cost_names_step_and_input():
    with pytest.raises(ValueError, match=r"step 1: input 0 is not feasible at state 0: feasible inputs are \[1\]"):
        cost(motivating_example(), -1, [0, 0])


@pytest.mark.parametrize("bad, exc", [(0, ValueError), (-3, ValueError), (True, TypeError), (2.0, TypeError),
                                      ("3", TypeError), (None, TypeError)])
def test_bad_horizon_in_solve(bad, exc):
    with pytest.raises(exc, match=re.escape(f"horizon={bad!r}")):
        solve(motivating_example(), bad)


@pytest.mark.parametrize("bad, exc", [(0, ValueError), (-1, ValueError), (True, TypeError), (1.0, TypeError)])
@pytest.mark.parametrize("call", ["value", "first_inputs", "open_loop"])
def test_bad_horizon_in_solution(sol, call, bad, exc):
    with pytest.raises(exc, match=re.escape(f"horizon={bad!r}")):
        getattr(sol, call)(0, bad)


@pytest.mark.parametrize("call", ["values", "relative_values", "offset", "policy", "optimal_mask"])
def test_bad_horizon_in_table_methods(sol, call):
    with pytest.raises(ValueError, match=re.escape("horizon=0")):
        getattr(sol, call)(0)
    with pytest.raises(ValueError, match="horizon=4 exceeds the solved horizon 3"):
        getattr(sol, call)(4)


@pytest.mark.parametrize("call", ["value", "first_inputs", "open_loop"])
def test_horizon_beyond_solved_horizon(sol, call):
    with pytest.raises(ValueError, match="horizon=4 exceeds the solved horizon 3"):
        getattr(sol, call)(0, 4)


def test_bad_step_k(sol):
    with pytest.raises(ValueError, match=r"step k=3 is outside 0..2 of horizon=3"):
        sol.optimal_mask(3, 3)


def test_cost_horizon_shorter_than_inputs():
    with pytest.raises(ValueError, match=r"horizon=1 is shorter than the 2 inputs"):
        cost(motivating_example(), 0, [1, 0], "linear", 1)
    with pytest.raises(TypeError, match=r"horizon=1.5"):
        cost(motivating_example(), 0, [1, 0], "linear", 1.5)


@pytest.mark.parametrize("b", [0, -1, Fraction(-1, 2), -0.5])
def test_exponential_base_must_be_positive(b):
    with pytest.raises(ValueError, match=re.escape(f"b={b!r}") + ".*expected b > 0"):
        exponential(b)


@pytest.mark.parametrize("b, exc", [(math.nan, ValueError), (True, TypeError), (1j, TypeError), ("1", TypeError)])
def test_exponential_base_must_be_a_real_number(b, exc):
    with pytest.raises(exc, match=re.escape(f"b={b!r}")):
        exponential(b)


def test_float_exponential_base_in_exact_mode():
    with pytest.raises(TypeError, match=r"base b=0.5 is the float 0.5 but the system is in exact mode"):
        solve(motivating_example(), 2, exponential(0.5))


def test_float_weight_in_exact_mode_names_the_weight():
    with pytest.raises(TypeError, match=r"weight w\(1, 0\) of discount half-float is the float 0.5 .* exact mode"):
        solve(motivating_example(), 2, weights(lambda n, k: 0.5, name="half-float"))


@pytest.mark.parametrize("w, exc", [(math.nan, ValueError), (math.inf, ValueError), (True, TypeError),
                                    ("1", TypeError), (None, TypeError)])
def test_bad_weight_values(w, exc):
    with pytest.raises(exc, match=r"weight w\(1, 0\) of discount bad"):
        solve(motivating_example(eps=0.5), 2, weights(lambda n, k: w, name="bad"))


def test_bad_discount_specs():
    with pytest.raises(ValueError, match=r"unknown discount 'geometric'"):
        solve(motivating_example(), 2, "geometric")
    with pytest.raises(TypeError, match=r"discount 3"):
        solve(motivating_example(), 2, 3)
    with pytest.raises(TypeError, match=r"expected a callable"):
        weights(3)
    with pytest.raises(TypeError, match=r"system: expected a FiniteSystem, got list"):
        solve([("a", 0, "a", 1)], 2)


def test_plain_callable_is_a_custom_discount():
    s = motivating_example()
    a = solve(s, 5, half_linear)
    b = solve(s, 5, DISCOUNTS["half_linear"])
    assert [a.values(n).tolist() for n in range(1, 6)] == [b.values(n).tolist() for n in range(1, 6)]
