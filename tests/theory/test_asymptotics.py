"""Tests of :mod:`finite_empc.theory.asymptotics`: candidate solution, average performance, practical stability.

Statements that are only asymptotic (``delta in L``) are tested for what a
finite horizon range decides; each test's docstring says what that is.
"""

from fractions import Fraction

from hypothesis import given
from theory_cases import MOTIV_ORBIT, MOTIV_STORAGE, SETTINGS, SYSTEMS, H, shown

from finite_empc import FiniteSystem, solve
from finite_empc.models import motivating_example
from finite_empc.orbits import optimal_orbit
from finite_empc.strategies import PlantedOrbit
from finite_empc.theory import (
    almost_optimal_candidate,
    average_performance,
    dynamic_programming_principle,
    practical_stability,
    recursive_feasibility,
    strong_turnpike_constant,
    turnpike_count,
    uniform_bound,
    weak_turnpike_bound,
)

# Horizons at which delta(N) of LDE-MPC first reached 0 (and stayed) in the property test; see its docstring.
ZERO_FROM = []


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
            f"J_av - l* not 0 by N = {4 * H}: {r.values}; {shown(ex)}"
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
    assert r.stable_from is not None, f"{r.failures[-1]}; {shown(ex)}"
    assert r.delta_1.values[-1] < ex.margin, shown(ex)
    assert all(isinstance(v, Fraction) for v in r.delta_1.values)  # exact


def test_zero_from_horizons_were_recorded():
    """Runs after the property test above (file order): reports the horizons at which J_av reached l*."""
    if ZERO_FROM:
        assert max(ZERO_FROM) <= 4 * H
        print(f"LDE-MPC J_av = l* from N = {sorted(set(ZERO_FROM))} (max {max(ZERO_FROM)})")


# ----------------------------------------------------------------- the motivating example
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


def test_float_mode_tables_count_zero_within_the_tolerance():
    """Float mode: ``zero_from`` reads "<= 0" with the system's tie tolerance, as every float comparison does,
    so the float motivating example tables the same horizons as the exact one (the candidate delta of
    horizon 11 is exactly 0, in floats 4.4e-16)."""
    orbit_f = PlantedOrbit((0, 1), (1, 0), (2, 3), 0.75, 2, True)
    storage_f = {-1: 0.0, 0: 0.0, 1: -0.75}
    lin, lin_f = solve(motivating_example(), 12), solve(motivating_example(0.5), 12)
    assert average_performance(lin_f, orbit_f).zero_from == average_performance(lin, MOTIV_ORBIT).zero_from == 2
    assert practical_stability(lin_f, orbit_f, storage_f).delta_1.zero_from == 2
    exact = almost_optimal_candidate(lin, Fraction(3, 4))
    flt = almost_optimal_candidate(lin_f, 0.75)
    assert exact[11] == 0 and abs(flt[11]) < 1e-12
    assert flt.zero_from == exact.zero_from == 11


# ----------------------------------------------------------------- long transients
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
    F = Fraction
    system = FiniteSystem.from_transitions([
        (0, 0, 0, F(0)), (1, 0, 0, F(1424, 997)), (2, 0, 0, F(1972, 997)), (3, 0, 3, F(1488, 997)),
        (3, 1, 3, F(1015, 997)), (3, 2, 1, F(7333, 997)), (4, 0, 0, F(1525, 997))])
    storage = {0: F(539, 997), 1: F(840, 997), 2: F(487, 997), 3: F(-2933, 997), 4: F(976, 997)}
    r = practical_stability(solve(system, 40), optimal_orbit(system), storage)
    assert r.stable_from == 17
    assert r.delta_1.values[-1] < F(1015, 997)  # below the margin
