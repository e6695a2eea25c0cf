"""Tests of :mod:`finite_empc.theory.identities`: eq. (rcf) and eq. (dpp), exactly."""

from fractions import Fraction

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from theory_cases import MOTIV_ORBIT, MOTIV_STORAGE, SETTINGS, SYSTEMS, H, shown

from finite_empc import cost, solve
from finite_empc.models import motivating_example
from finite_empc.strategies import dissipative_systems
from finite_empc.theory import (
    average_performance,
    dynamic_programming_principle,
    practical_stability,
    recursive_feasibility,
    rotated_cost_functional,
    weak_turnpike_bound,
)


@SETTINGS
@given(SYSTEMS, st.data())
def test_rotated_cost_functional_holds_exactly_for_any_input_sequence(ex, data):
    s = ex.system
    x = data.draw(st.sampled_from(s.states))
    n = data.draw(st.integers(1, 8))
    inputs, cur = [], x
    for _ in range(n):
        u, y, _ = data.draw(st.sampled_from(s.transitions_from(cur)))
        inputs.append(u)
        cur = y
    r = rotated_cost_functional(s, x, inputs, ex.l_star, ex.storage)
    assert r.holds and r.difference == 0, shown(ex)
    # and the left side is the rotated cost of eq. (rot_cost) weighted by beta_N, computed here by hand
    states = [x]
    for u in inputs:
        states.append(next(y for v, y, _ in s.transitions_from(states[-1]) if v == u))
    by_hand = sum(Fraction(n - k, n) * ex.rotated_cost[(states[k], u)] for k, u in enumerate(inputs))
    assert r.lhs == by_hand


def test_rotated_cost_functional_by_hand():
    r = rotated_cost_functional(motivating_example(), -1, [-1, 0, 1], Fraction(3, 4), MOTIV_STORAGE)
    # l~ = 1/4, 1/4, 0 with weights 1, 2/3, 1/3; J = 1 + 2/3 = 5/3; (N+1)/2 l* = 3/2; lambda tail -1/3 (0 + 0 - 3/4)
    assert r.lhs == Fraction(5, 12) and r.rhs == Fraction(5, 3) - Fraction(3, 2) + 0 + Fraction(1, 4)
    with pytest.raises(ValueError, match="empty"):
        rotated_cost_functional(motivating_example(), -1, [], Fraction(3, 4), MOTIV_STORAGE)
    with pytest.raises(ValueError, match="no value for state 1"):
        rotated_cost_functional(motivating_example(), -1, [0], Fraction(3, 4), {-1: 0, 0: 0})


def test_rotated_cost_functional_stays_exact_with_integer_storage():
    """Integer storage values: (1/N) sum lambda is a Fraction, not a float (``state=`` and an Orbit as l* work)."""
    r = rotated_cost_functional(motivating_example(), state=-1, inputs=[-1, 0, 1], l_star=MOTIV_ORBIT,
                                storage={-1: 0, 0: 0, 1: 1})
    assert r.holds and r.rhs == Fraction(-1, 6) and isinstance(r.rhs, Fraction) and r.difference == 0


@SETTINGS
@given(SYSTEMS)
def test_dynamic_programming_principle_holds_exactly(ex):
    sol = solve(ex.system, H)
    r = dynamic_programming_principle(sol)
    assert r.holds and r.difference == 0, shown(ex)
    assert r.checked >= H * ex.system.n_states
    # V_N agrees with the cost of the first-listed open loop (dp.cost is an independent sum)
    for x in ex.system.states:
        _, inputs = sol.open_loop(x, H)
        assert cost(ex.system, x, inputs, "linear") == sol.value(x, H)


def test_dynamic_programming_principle_detects_a_wrong_value_function():
    sol = solve(motivating_example(), 6)
    good = sol.values

    def bad(n):
        v = good(n).copy()
        if n == 4:
            v[1] += Fraction(1, 100)
        return v

    sol.values = bad
    r = dynamic_programming_principle(sol)
    assert not r.holds and r.horizon in (4, 5) and abs(r.difference) > 0
    with pytest.raises(ValueError, match="linear discount"):
        dynamic_programming_principle(solve(motivating_example(), 3, "undiscounted"))


@settings(max_examples=10, deadline=None)
@given(dissipative_systems(max_states=4, ties=True))
def test_statements_over_every_optimal_move_with_ties(ex):
    """With ties (ties=True), the 'all optimal moves' variants: DPP equality at every optimal first input, the
    weak-turnpike bound on every optimal trajectory, the invariance over every selection of mu_N."""
    sol = solve(ex.system, 10)
    assert dynamic_programming_principle(sol, ties="all").holds
    assert dynamic_programming_principle(sol, ties="first").holds
    assert weak_turnpike_bound(sol, ex.orbit, ex.storage, 0.5, ties="all").holds
    rf_all = recursive_feasibility(sol, ex.orbit, ex.storage, ties="all")
    rf_first = recursive_feasibility(sol, ex.orbit, ex.storage)
    assert rf_all.least_N0 is not None and rf_first.least_N0 is not None
    assert rf_first.least_N0 <= rf_all.least_N0  # invariant under every selection => under the first-listed one
    ps_all = practical_stability(sol, ex.orbit, ex.storage, ties="all")
    ps_first = practical_stability(sol, ex.orbit, ex.storage)
    assert all(a >= b for a, b in zip(ps_all.delta_1.values, ps_first.delta_1.values))  # a max over more moves
    worst = average_performance(sol, ex.orbit, ties="all")
    first = average_performance(sol, ex.orbit)
    assert all(a >= b for a, b in zip(worst.values, first.values))
