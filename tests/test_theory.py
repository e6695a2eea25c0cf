"""Tests of :mod:`finite_empc.theory`: the paper's statements on systems built to satisfy its assumptions.

Property tests run over :func:`finite_empc.strategies.dissipative_systems`
(a planted minimal optimal orbit, storage and margin), exact arithmetic. The
turnpike counts and the weak-turnpike bound over *all* optimal trajectories
are compared with brute-force enumeration of every input sequence
(``brute_force.py``, independent of the library). Statements that are only
asymptotic (``delta in L``) are tested for what a finite horizon range
decides; each test's docstring says what that is.
"""

import math
import os
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from brute_force import BruteForce, linear
from finite_empc import FiniteSystem, cost, solve
from finite_empc.models import motivating_example
from finite_empc.orbits import optimal_orbit
from finite_empc.strategies import PlantedOrbit, dissipative_systems
from finite_empc.theory import (
    almost_optimal_candidate,
    average_performance,
    dynamic_programming_principle,
    orbit_pair_distance,
    practical_stability,
    recursive_feasibility,
    rotated_cost_functional,
    rotated_costs,
    steps_to_orbit,
    strong_turnpike_constant,
    turnpike_count,
    uniform_bound,
    weak_turnpike_bound,
)

# THEORY_EXAMPLES=200 for a longer run (default keeps the file well under 60 s)
SETTINGS = settings(max_examples=int(os.environ.get("THEORY_EXAMPLES", 15)), deadline=None, suppress_health_check=[HealthCheck.too_slow])
SYSTEMS = dissipative_systems(max_states=5, max_out_degree=3)
H = 16  # horizons 1..H in the property tests

# The motivating example: Pi* = ((0, 1), (1, 0)), l* = 3/4; lambda = (0, 0, -3/4) makes l~ >= 0 (margin 1/4).
MOTIV_ORBIT = PlantedOrbit((0, 1), (1, 0), (2, 3), Fraction(3, 4), 2, True)
MOTIV_STORAGE = {-1: 0, 0: 0, 1: Fraction(-3, 4)}

# Horizons at which delta(N) of LDE-MPC first reached 0 (and stayed) in the property test; see its docstring.
ZERO_FROM = []


def _shown(ex):
    return f"system transitions: {ex.system.transitions!r}, orbit: {ex.orbit!r}"


def _cyclic_equal(a, b):
    return len(a) == len(b) and any(tuple(a[k:] + a[:k]) == tuple(b) for k in range(len(a)))


# ----------------------------------------------------------------- orbit, identities
@SETTINGS
@given(SYSTEMS)
def test_planted_orbit_is_the_optimal_orbit(ex):
    orbit = optimal_orbit(ex.system)
    assert orbit.l_star == ex.l_star, _shown(ex)
    assert orbit.period == ex.orbit.period
    pairs = list(zip(ex.orbit.states, ex.orbit.inputs))
    assert _cyclic_equal(list(zip(orbit.states, orbit.inputs)), pairs), _shown(ex)
    assert orbit.unique


@SETTINGS
@given(SYSTEMS)
def test_storage_certificate_has_a_positive_margin(ex):
    """The certificate of finite_empc.dissipativity: margin > 0, and (largest margin) at least the planted one."""
    from finite_empc.dissipativity import reachability, storage_function

    orbit = optimal_orbit(ex.system)
    cert = storage_function(ex.system, orbit)
    assert cert.margin > 0 and cert.strictly_dissipative, _shown(ex)
    assert cert.margin >= ex.margin
    on = set(orbit.positions)
    assert all(cert.rotated_cost[p] == 0 for p in on)
    # the certificate is a storage for the theory module too: same statements hold with it
    sol = solve(ex.system, 8)
    assert uniform_bound(sol, orbit, cert).holds
    assert weak_turnpike_bound(sol, orbit, cert, 0.5).holds
    reach = reachability(ex.system, orbit)
    assert recursive_feasibility(sol, orbit, cert).M_prime == reach.local_steps
    assert {x: (m if m is not None else math.inf) for x, m in uniform_bound(sol, orbit, cert).steps.items()} \
        == reach.steps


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
    assert r.holds and r.difference == 0, _shown(ex)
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


@SETTINGS
@given(SYSTEMS)
def test_dynamic_programming_principle_holds_exactly(ex):
    sol = solve(ex.system, H)
    r = dynamic_programming_principle(sol)
    assert r.holds and r.difference == 0, _shown(ex)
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


# ----------------------------------------------------------------- turnpikes against brute force
def _optimal_sequences(ex, x, n, w=linear):
    bf = BruteForce(ex.system.transitions)
    seqs = []
    for inputs, states, costs in bf.sequences(x, n):
        seqs.append((sum(Fraction(w(n, k)) * c for k, c in enumerate(costs)), inputs, states))
    best = min(J for J, _, _ in seqs)
    return [(inputs, states) for J, inputs, states in seqs if J == best]


@settings(max_examples=15, deadline=None)
@given(dissipative_systems(max_states=4, max_out_degree=2, ties=True))
def test_turnpike_count_first_and_worst_against_brute_force(ex):
    """With ties, Q on the first-listed and the worst optimal open loop, against enumeration (N <= 5)."""
    on = set(zip(ex.orbit.states, ex.orbit.inputs))
    sol = solve(ex.system, 5)
    for n in range(1, 6):
        for x in ex.system.states:
            opt = _optimal_sequences(ex, x, n)
            counts = [sum((s, u) in on for s, u in zip(states, inputs)) for inputs, states in opt]
            r = turnpike_count(sol, ex.orbit, x, n, 0.5)
            assert r.count == counts[0], _shown(ex)  # enumeration is in first-listed order
            assert r.worst_count == min(counts), _shown(ex)
            assert r.worst_inputs in [i for i, _ in opt]
            assert sum((s, u) in on for s, u in zip(r.worst_states, r.worst_inputs)) == r.worst_count


@settings(max_examples=15, deadline=None)
@given(dissipative_systems(max_states=4, max_out_degree=2, ties=True))
def test_weak_turnpike_bound_over_all_optimal_trajectories_against_brute_force(ex):
    """Lemma 'Bounded rotated cost => weak turnpikes' on every optimal sequence (enumerated, N <= 5)."""
    on = set(zip(ex.orbit.states, ex.orbit.inputs))
    sol = solve(ex.system, 5)
    r = weak_turnpike_bound(sol, ex.orbit, ex.storage, 0.5, ties="all")
    worst = 0.0
    for n in range(1, 6):
        for x in ex.system.states:
            for inputs, states in _optimal_sequences(ex, x, n):
                out = n - sum((s, u) in on for s, u in zip(states, inputs))
                C = sum(Fraction(n - k, n) * ex.rotated_cost[(s, u)] for k, (s, u) in enumerate(zip(states, inputs)))
                assert out == 0 or out * out * ex.margin <= 2 * n * C, _shown(ex)
                if out:
                    worst = max(worst, out / math.sqrt(2 * n * C / ex.margin))
    assert r.holds and r.margin == ex.margin
    assert r.ratio == pytest.approx(worst)


@SETTINGS
@given(SYSTEMS)
def test_uniform_bound_and_weak_turnpike_bound_hold(ex):
    sol = solve(ex.system, H)
    ub = uniform_bound(sol, ex.orbit, ex.storage)
    assert ub.holds and ub.slack <= 0, _shown(ex)
    assert ub.shifted_mean_cost == ex.l_star - min(c for *_, c in ex.system.transitions)
    assert all(m is not None for m in ub.steps.values())
    wt = weak_turnpike_bound(sol, ex.orbit, ex.storage, 0.5)
    assert wt.holds and wt.ratio <= 1, _shown(ex)
    assert wt.margin == ex.margin
    assert weak_turnpike_bound(sol, ex.orbit, ex.storage, 0.5, ties="all", horizons=range(1, 9)).holds


def test_uniform_bound_needs_the_cost_shift():
    """Without the shift of Remark 'wlog_ell_nn' the bound fails when l* < 0: C(M) with l* p* is too small."""
    s = FiniteSystem.from_transitions([(0, 0, 0, -5)])  # p* = 1, l* = -5, lambda = 0
    orbit = PlantedOrbit((0,), (0,), (0,), -5, 1, True)
    sol = solve(s, 10)
    r = uniform_bound(sol, orbit, {0: 0})
    assert r.holds and r.shifted_mean_cost == 0 and r.bound == 0
    # unshifted C(0) = l* p* = -5 < lhs = V_N - (N+1)/2 l* = 0: the lemma's hypothesis l >= 0 matters
    assert r.lhs == 0 > -5


def test_weak_turnpike_bound_detects_a_violation():
    """A wrong 'margin' (a storage that is no certificate) makes the check fail: the check can fail."""
    s = motivating_example()
    sol = solve(s, 12)
    r = weak_turnpike_bound(sol, MOTIV_ORBIT, {-1: 0, 0: 0, 1: 0}, 0.5)  # l~(1, 0) = 3/4, l~(0, 1) = -3/4
    assert not r.holds


@SETTINGS
@given(SYSTEMS)
def test_strong_turnpike_constant_is_consistent(ex):
    """A finite range cannot decide boundedness of max_x (N - Q): a state whose stage cost is small but not
    l* can stay put for every N up to a threshold (e.g. 14) and leave only beyond it, so N - Q grows linearly
    up to there. What is decidable: the table is max_x (N - Q) of turnpike_count, and without ties the worst
    over all optimal trajectories is the first-listed one."""
    sol = solve(ex.system, H)
    r = strong_turnpike_constant(sol, ex.orbit, 0.5)
    assert len(r.per_horizon) == H and r.constant == max(r.per_horizon)
    for N in (1, H // 2, H):
        assert r.per_horizon[N - 1] == max(N - turnpike_count(sol, ex.orbit, x, N, 0.5).count
                                           for x in ex.system.states)
    ra = strong_turnpike_constant(sol, ex.orbit, 0.5, ties="all")
    assert ra.per_horizon == r.per_horizon  # ties=False: the optimal open loop is unique


def test_strong_turnpike_long_transient():
    """The example behind the docstring above (found by the property tests): N - Q = N up to N = 14."""
    t = [(0, 0, 0, Fraction(1976, 997)), (0, 1, 0, 0), (1, 0, 0, Fraction(3560, 997)), (1, 1, 0, Fraction(3647, 997)),
         (1, 2, 0, Fraction(3546, 997)), (2, 0, 0, Fraction(2154, 997)), (3, 0, 0, Fraction(2115, 997)),
         (4, 0, 4, Fraction(1084, 997)), (4, 1, 1, Fraction(4843, 997))]
    s = FiniteSystem.from_transitions(t, states=[0, 1, 2, 3, 4])
    orbit = PlantedOrbit((0,), (1,), (1,), 0, 1, True)
    r = strong_turnpike_constant(solve(s, 20), orbit, 0.5)
    assert r.per_horizon == tuple(range(1, 15)) + (2,) * 6
    assert r.constant == 14 and r.state == 4 and r.last_increase == 14


# ----------------------------------------------------------------- feasibility, performance, stability
@SETTINGS
@given(SYSTEMS)
def test_recursive_feasibility_within_the_range(ex):
    """Corollary 'Recursive feasibility' on horizons 1..H: with C_0 = C(M'' + M') the set X_pi(C_0, N0)
    contains every state (Lemma 'Uniform bound from reachability') and is invariant for some N0 <= H."""
    sol = solve(ex.system, H)
    r = recursive_feasibility(sol, ex.orbit, ex.storage)
    l_max = max(c for *_, c in ex.system.transitions)
    # C(M'' + M') > C(M') needs l_max > l* (the paper's proof: "As M'' >= 1"); equal when every cost is l*
    assert r.premise == (l_max > ex.l_star)
    assert r.least_N0 is not None, _shown(ex)
    assert r.initial_contained and set(r.members) == set(ex.system.states)
    # every state is a member for every N0, so invariance is trivial here; a smaller C makes it non-trivial
    small = recursive_feasibility(sol, ex.orbit, ex.storage, C=r.C_M_prime + Fraction(1, 10**6))
    assert small.least_N0 is not None, _shown(ex)
    assert small.premise
    if small.least_N0 is not None:
        mem = set(small.members)
        for N in range(small.least_N0, H + 1):
            pol = sol.policy(N)
            for x in mem:
                assert ex.system.states[ex.system.heads[pol[ex.system.index(x)]]] in mem


@SETTINGS
@given(SYSTEMS)
def test_lde_mpc_average_performance_reaches_l_star_exactly(ex):
    """Theorem 'Asymptotic average performance' on horizons 1..H.

    Finite part: every closed-loop cycle other than Pi* has mean cost >= l* + gap (gap > 0, finitely many
    cycles), so once delta(N) < gap the exact J_av is l*: the tabled max_x J_av - l* must be 0 from some
    N on. The horizon is recorded in ZERO_FROM. A state whose cost is just above l* can make waiting
    optimal up to a threshold horizon (see test_strong_turnpike_long_transient), so if it is not reached
    within 1..H the range is extended to 4 H; only if it is not reached there either does the test fail,
    printing the system (a candidate for examples/search_counterexamples.py, question (b)).
    """
    sol = solve(ex.system, H)
    r = average_performance(sol, ex.orbit)
    assert all(v >= 0 for v in r.values)  # no feedback beats l* (Pi* optimal)
    if r.zero_from is None or r.zero_from > H - ex.orbit.period:
        r = average_performance(solve(ex.system, 4 * H), ex.orbit)
        assert r.zero_from is not None and r.zero_from <= 4 * H - ex.orbit.period, \
            f"J_av - l* not 0 by N = {4 * H}: {r.values}; {_shown(ex)}"
    ZERO_FROM.append(r.zero_from)
    d = almost_optimal_candidate(sol, ex.l_star, horizons=range(1, H))
    # the candidate-solution delta of eq. (V_N_diff) only -> 0; finite part: it is bounded by
    # (l_max - l_min) and its last value is no larger than the largest early one
    spread = max(c for *_, c in ex.system.transitions) - min(c for *_, c in ex.system.transitions)
    assert all(v <= spread for v in d.values)
    assert d.values[-1] <= max(d.values[: H // 2])


@SETTINGS
@given(SYSTEMS)
def test_practical_stability_for_minimal_orbits(ex):
    """Theorem 'Practical asymptotic stability' on horizons 1..H: the closed loop is stable (discrete distance)
    from some N on, and delta_1(N) of eq. (prac_lyap_decr2) on the last horizons is small against the
    margin (delta_1 in L is asymptotic; here: delta_1 at the last horizon < margin, which is what the
    stability needs). The theorem only says "for N large enough": a cheap self-loop with an expensive
    exit keeps LDE-MPC off the orbit up to a threshold horizon (e.g. self-loop cost 1015/997, exit
    7333/997 + 1424/997: stable only from N = 17), so if stability is not reached within 1..H the
    range is extended to 4 H, as in test_lde_mpc_average_performance_reaches_l_star_exactly."""
    sol = solve(ex.system, H)
    r = practical_stability(sol, ex.orbit, ex.storage)
    if r.stable_from is None:
        r = practical_stability(solve(ex.system, 4 * H), ex.orbit, ex.storage)
    assert r.stable_from is not None, f"{r.failures[-1]}; {_shown(ex)}"
    assert r.delta_1.values[-1] < ex.margin, _shown(ex)
    assert all(isinstance(v, Fraction) for v in r.delta_1.values)  # exact


def test_zero_from_horizons_were_recorded():
    """Runs after the property test above (file order): reports the horizons at which J_av reached l*."""
    if ZERO_FROM:
        assert max(ZERO_FROM) <= 4 * H
        print(f"LDE-MPC J_av = l* from N = {sorted(set(ZERO_FROM))} (max {max(ZERO_FROM)})")


# ----------------------------------------------------------------- the motivating example
def test_motivating_example_linear_discount_goes_to_the_orbit_at_once_for_every_N():
    """Example 'Motivating example': u^1 (go to the orbit) is never worse than u^2 (wait one step) under the
    linear discount, strictly for N >= 2 (N = 1 is a tie); undiscounted, u^1 is strictly better only for
    even N (and strictly worse for odd N >= 3). Exact costs, N = 1..50."""
    s = motivating_example()
    for N in range(1, 51):
        u1 = [0] + [1, 0] * N
        u2 = [-1, 0] + [1, 0] * N
        lin = cost(s, -1, u1[:N], "linear") - cost(s, -1, u2[:N], "linear")
        und = cost(s, -1, u1[:N], "undiscounted") - cost(s, -1, u2[:N], "undiscounted")
        assert lin < 0 if N >= 2 else lin == 0
        if N % 2 == 0:
            assert und < 0
        elif N >= 3:
            assert und > 0
    lin, und = solve(s, 50), solve(s, 50, "undiscounted")
    for N in range(2, 51):
        assert lin.first_inputs(-1, N) == {0}
        assert und.first_inputs(-1, N) == ({0} if N % 2 == 0 else {-1})


def test_motivating_example_statements():
    s = motivating_example()
    lin, und = solve(s, 30), solve(s, 30, "undiscounted")
    # turnpike counts from x = -1: linear leaves at once (Q = N - 1); undiscounted odd N waits (Q = N - 2)
    for N in range(2, 31):
        assert turnpike_count(lin, MOTIV_ORBIT, -1, N, 0.5).count == N - 1
        assert turnpike_count(und, MOTIV_ORBIT, -1, N, 0.5).count == (N - 1 if N % 2 == 0 else N - 2)
    assert turnpike_count(lin, MOTIV_ORBIT, -1, 1, 0.5).worst_count == 0  # the N = 1 tie
    assert strong_turnpike_constant(lin, MOTIV_ORBIT, 0.5).constant == 1
    assert weak_turnpike_bound(lin, MOTIV_ORBIT, MOTIV_STORAGE, 0.5, ties="all").holds
    assert uniform_bound(lin, MOTIV_ORBIT, MOTIV_STORAGE).holds
    assert dynamic_programming_principle(lin).holds
    perf_lin = average_performance(lin, MOTIV_ORBIT)
    perf_und = average_performance(und, MOTIV_ORBIT, horizons=range(1, 30))
    assert perf_lin.zero_from == 2 and perf_lin[1] == Fraction(1, 4)  # N = 1: the tie, first-listed waits
    assert perf_und.zero_from is None  # odd N: waits at -1 forever
    assert average_performance(und, MOTIV_ORBIT).zero_from == 30  # ... but the table ends at an even N
    assert [perf_und[N] for N in range(1, 7)] == [Fraction(1, 4), 0] * 3
    # the candidate delta decays like 1/N without reaching 0 (p* = 2)
    d = almost_optimal_candidate(lin, Fraction(3, 4), horizons=range(1, 29))  # ends at an even N
    assert d.zero_from is None and d[20] == Fraction(1, 28) and d[2] == Fraction(1, 4)
    st_ = practical_stability(lin, MOTIV_ORBIT, MOTIV_STORAGE)
    assert st_.stable_from == 2 and st_.failures[0][:2] == (1, -1)
    rf = recursive_feasibility(lin, MOTIV_ORBIT, MOTIV_STORAGE)
    assert rf.least_N0 == 1 and rf.M_second == 1 and rf.M_prime == 2


# ----------------------------------------------------------------- helpers and bad input
def test_helpers_and_errors():
    s = motivating_example()
    assert orbit_pair_distance(s, MOTIV_ORBIT).tolist() == [1.0, 1.0, 0.0, 0.0]
    assert steps_to_orbit(s, MOTIV_ORBIT).tolist() == [1, 0, 0]
    assert list(rotated_costs(s, Fraction(3, 4), MOTIV_STORAGE)) == [Fraction(1, 4), Fraction(1, 4), 0, 0]
    sol = solve(s, 4)
    with pytest.raises(ValueError, match="eps"):
        turnpike_count(sol, MOTIV_ORBIT, -1, 2, 0)
    with pytest.raises(ValueError, match="exceeds"):
        turnpike_count(sol, MOTIV_ORBIT, -1, 5, 0.5)
    with pytest.raises(ValueError, match="unknown state"):
        turnpike_count(sol, MOTIV_ORBIT, 7, 2, 0.5)
    with pytest.raises(ValueError, match="not to the orbit's next state"):
        turnpike_count(sol, PlantedOrbit((-1,), (0,), (1,), 0, 1, True), -1, 2, 0.5)
    with pytest.raises(TypeError, match="storage"):
        uniform_bound(sol, MOTIV_ORBIT, [0, 0, 0])
    with pytest.raises(ValueError, match="ties"):
        weak_turnpike_bound(sol, MOTIV_ORBIT, MOTIV_STORAGE, 0.5, ties="some")
    with pytest.raises(TypeError, match="Solution"):
        uniform_bound(s, MOTIV_ORBIT, MOTIV_STORAGE)
    with pytest.raises(ValueError, match="exceeds"):
        almost_optimal_candidate(sol, Fraction(3, 4), horizons=[4])
    with pytest.raises(ValueError, match="M_prime"):
        recursive_feasibility(sol, MOTIV_ORBIT, MOTIV_STORAGE, M_prime=0)


def test_float_mode_agrees_with_exact_mode():
    exact = motivating_example()
    flt = motivating_example(0.5)
    orbit_f = PlantedOrbit((0, 1), (1, 0), (2, 3), 0.75, 2, True)
    storage_f = {-1: 0.0, 0: 0.0, 1: -0.75}
    for sys_, orb, sto in ((exact, MOTIV_ORBIT, MOTIV_STORAGE), (flt, orbit_f, storage_f)):
        sol = solve(sys_, 12)
        assert uniform_bound(sol, orb, sto).holds
        assert weak_turnpike_bound(sol, orb, sto, 0.5).holds
        assert dynamic_programming_principle(sol).holds
        assert practical_stability(sol, orb, sto).stable_from == 2
    a = uniform_bound(solve(exact, 12), MOTIV_ORBIT, MOTIV_STORAGE)
    b = uniform_bound(solve(flt, 12), orbit_f, storage_f)
    assert float(a.slack) == pytest.approx(b.slack)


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


def test_gridded_distance_and_turnpike_count():
    """On a system with coordinates the distance is Euclidean (state and numeric input labels), so eps matters."""
    from finite_empc.dissipativity import orbit_distance

    src, dst = [], []
    for i in range(5):
        for j in (i - 1, i, i + 1):
            if 0 <= j < 5:
                src.append(i)
                dst.append(j)
    costs = np.array([abs(j - 2) + abs(i - j) for i, j in zip(src, dst)], dtype=float)
    s = FiniteSystem.from_arrays(np.array(src), np.array(dst), costs, points=np.arange(5.0).reshape(-1, 1))
    orbit = optimal_orbit(s)
    assert orbit.states == (2,) and orbit.l_star == 0
    planted = PlantedOrbit(orbit.states, orbit.inputs, orbit.positions, 0.0, 1, True)
    d = orbit_pair_distance(s, planted)
    assert np.allclose(d, orbit_distance(s, orbit))
    assert np.allclose(orbit_pair_distance(s, orbit), d)
    assert d[s.position_of(1, 2)] == pytest.approx(1.0)  # |x - 2| = 1, |u - 2| = 0
    assert d[s.position_of(0, 1)] == pytest.approx(math.sqrt(4 + 1))
    sol = solve(s, 6)
    assert turnpike_count(sol, planted, 0, 6, 0.5).count == 4  # 0 -> 1 -> 2: two steps off the orbit
    assert turnpike_count(sol, planted, 0, 6, 1.5).count == 5  # (1, 2) is within 1.5
    storage = {x: 0.0 for x in s.states}
    wt = weak_turnpike_bound(sol, planted, storage, 1.5)
    assert wt.holds and wt.margin == 2.0  # least rotated cost (= cost, l* = 0, lambda = 0) at distance > 1.5


def test_lde_mpc_needs_about_twice_the_horizon_to_leave_a_cheap_trap():
    """Question (b) of examples/search_counterexamples.py, answered by hand: a trap (self-loop of cost 1 > l* = 0)
    left at cost 15/2. Undiscounted MPC leaves once N > 15/2, LDE-MPC only once (N + 1)/2 > 15/2 (the linear
    weights sum to (N + 1)/2): J_av = l* from N = 8 versus N = 15. Theorem 'Asymptotic average performance'
    is not contradicted (it is asymptotic), but the horizon needed roughly doubles."""
    s = FiniteSystem.from_transitions([(0, 0, 0, 0), (1, 0, 1, 1), (1, 1, 0, Fraction(15, 2))])
    orbit = optimal_orbit(s)
    lin = average_performance(solve(s, 30), orbit)
    und = average_performance(solve(s, 30, "undiscounted"), orbit)
    assert (lin.zero_from, und.zero_from) == (15, 8)
    assert lin[14] == 1 and und[7] == 1
    # the strong turnpike constant over 1..30 is 14 for LDE-MPC, 7 undiscounted: N - Q = N while waiting
    assert strong_turnpike_constant(solve(s, 30), orbit, 0.5).constant == 14
    assert strong_turnpike_constant(solve(s, 30, "undiscounted"), orbit, 0.5).constant == 7


def test_practical_stability_needs_a_long_enough_horizon():
    """Found by the property test above (random profile): a cheap self-loop at 3 (cost 1015/997) whose
    only exit costs 7333/997 + 1424/997 keeps LDE-MPC at 3 for N <= 16; from N = 17 on the closed loop
    converges to the orbit (0,), as Theorem 'Practical asymptotic stability' allows ("N large enough")."""
    from finite_empc.orbits import optimal_orbit

    F = Fraction
    system = FiniteSystem.from_transitions([
        (0, 0, 0, F(0)), (1, 0, 0, F(1424, 997)), (2, 0, 0, F(1972, 997)), (3, 0, 3, F(1488, 997)),
        (3, 1, 3, F(1015, 997)), (3, 2, 1, F(7333, 997)), (4, 0, 0, F(1525, 997))])
    storage = {0: F(539, 997), 1: F(840, 997), 2: F(487, 997), 3: F(-2933, 997), 4: F(976, 997)}
    r = practical_stability(solve(system, 40), optimal_orbit(system), storage)
    assert r.stable_from == 17
    assert r.delta_1.values[-1] < F(1015, 997)  # below the margin
