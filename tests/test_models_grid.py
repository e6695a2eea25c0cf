"""Coarse-grid versions of the paper's gridded examples (seconds; the fine ones are in benchmarks/bench_grid.py)."""

import math

import numpy as np
import pytest

from finite_empc.continuous.refine import axis_points, refine_orbit
from finite_empc.dp import solve
from finite_empc.models import (
    GROWTH_STEADY_STATE,
    economic_growth,
    harmonic_oscillator,
    oscillator_initial_states,
    oscillator_matrices,
)
from finite_empc.mpc import closed_loop, horizon_sweep
from finite_empc.orbits import optimal_orbit

#: The paper's numbers (Fig. 'optimal_period_length', Fig. 'ss', Fig. 'conv_speed').
PAPER_LSTAR = -0.205615697834115
PAPER_ORBIT = np.array([[-1.0, -0.52221738], [-0.01279363, -0.99668827], [0.72631472, -0.47447089],
                        [0.72631472, 0.47447089], [-0.01279363, 0.99668827], [-1.0, 0.52221738]])
COARSE = 0.04


@pytest.fixture(scope="module")
def osc():
    s = harmonic_oscillator(spacing=COARSE, orbit_points=False)
    return s, optimal_orbit(s)


@pytest.fixture(scope="module")
def osc_aligned(osc):
    s, orbit = osc
    ref = refine_orbit(s, orbit)
    t = harmonic_oscillator(spacing=COARSE, orbit_points=False, extra=axis_points(ref))
    return t, optimal_orbit(t)


def test_matrices_are_the_exact_discretisation():
    A, B = oscillator_matrices()
    w = 2 * math.pi / 6
    # closed forms of expm([[0,-w],[w,0]]) and int_0^1 expm(A s) ds
    assert np.allclose(A, [[math.cos(w), -math.sin(w)], [math.sin(w), math.cos(w)]])
    Ac = np.array([[0, -w], [w, 0]])
    assert np.allclose(Ac @ B, A - np.eye(2))  # B = Ac^{-1}(A - I) for the continuous B = I


def test_coarse_grid_orbit_period_and_upper_bound(osc):
    s, orbit = osc
    assert orbit.period == 6
    assert orbit.l_star >= PAPER_LSTAR  # the inner rule's guarantee
    assert orbit.l_star <= 0.85 * PAPER_LSTAR  # within 15 % on this coarse grid
    x = s.points[list(orbit.states[:6])]
    step = max(s.spacing)
    for p in PAPER_ORBIT:  # every paper orbit point has a grid orbit point within one spacing
        assert np.abs(x - p).max(axis=1).min() <= step


def test_refinement_recovers_paper_lstar(osc):
    s, orbit = osc
    ref = refine_orbit(s, orbit)
    assert ref.success and ref.max_violation < 1e-9
    assert ref.minimal_period == 6
    assert abs(ref.l_star - PAPER_LSTAR) < 1e-6
    assert ref.gap == pytest.approx(orbit.l_star - ref.l_star)
    assert ref.gap > 0
    for p in PAPER_ORBIT:
        assert np.abs(ref.states - p).max(axis=1).min() < 1e-6


def test_aligned_grid_contains_the_refined_orbit(osc_aligned):
    s, orbit = osc_aligned
    assert orbit.period == 6
    assert abs(orbit.l_star - PAPER_LSTAR) < 1e-6
    assert np.abs(s.input_values()).max() <= 0.1 + 1e-9


def test_undiscounted_mpc_stays_at_x01_for_n_mod_6_equal_3(osc):
    s, orbit = osc
    x01 = s.locate(oscillator_initial_states()["x0^1"])
    sol = solve(s, 27, "undiscounted")
    for N in (15, 21, 27):
        cl = closed_loop(s, x01, horizon=N, discount="undiscounted", steps=30, solution=sol, l_star=orbit)
        assert set(cl.states) == {x01}, N
        assert cl.excess_average_cost == pytest.approx(s.state_costs[x01] - orbit.l_star)
    for N in (16, 18, 24):  # it leaves x0^1 and reaches the optimal grid orbit
        cl = closed_loop(s, x01, horizon=N, discount="undiscounted", steps=30, solution=sol, l_star=orbit)
        assert cl.excess_average_cost == pytest.approx(0, abs=1e-12), N


def test_lde_mpc_reaches_the_optimal_grid_orbit_for_n_at_least_15(osc_aligned):
    s, orbit = osc_aligned
    x01 = s.locate(oscillator_initial_states()["x0^1"])
    tab = horizon_sweep(s, x01, range(15, 31), schemes=[("linear", "linear", 1)], l_star=orbit)
    assert np.all(tab["status"] == "ok")
    assert np.abs(tab["excess"]).max() < 1e-9
    # J^tr of LDE-MPC (Fig. 'tp': 1.4958 at N = 15, 1.4737 at N = 40..50); this coarse grid's
    # transients are dearer (1.77..1.86): its moves near x0^1 are coarse
    assert np.all((tab["transient"] > 1.4) & (tab["transient"] < 2.0))


# ------------------------------------------------------------------ economic growth
@pytest.fixture(scope="module")
def growth():
    return economic_growth(first_step=1e-8, ratio=1.15)


def test_growth_grid_contains_steady_state(growth):
    s = growth
    xs = GROWTH_STEADY_STATE
    assert xs == pytest.approx(2.2344, abs=1e-4)
    i = s.locate([xs])
    assert s.points[i, 0] == xs
    assert np.all(5 * s.points[s.tails, 0] ** 0.34 - s.points[s.heads, 0] > 0)
    ref = refine_orbit(s, [i])
    assert ref.l_star == pytest.approx(-math.log(5 * xs**0.34 - xs), abs=1e-12)
    assert abs(ref.gap) < 1e-12


def test_growth_n1_and_convergence_orders(growth):
    s = growth
    xs = GROWTH_STEADY_STATE
    lstar = -math.log(5 * xs**0.34 - xs)
    x0 = s.locate([1.0])
    und = solve(s, 9, "undiscounted")
    lin = solve(s, 100, "linear")

    def excess(sol, N, d):
        return closed_loop(s, x0, horizon=N, discount=d, steps=100, solution=sol, l_star=lstar).excess_average_cost

    # N = 1: mu_1 drives x to the lower bound 0.1 (Fig. 'conv_speed': 0.685458831821469 for both)
    assert excess(und, 1, "undiscounted") == pytest.approx(0.685458831821469, rel=1e-6)
    # undiscounted: exponential decay (paper: 2.87e-5 at N = 5, 5.07e-9 at N = 9)
    assert 1e-5 < excess(und, 5, "undiscounted") < 1e-4
    assert 1e-9 < excess(und, 9, "undiscounted") < 1e-8
    # linear discount: ~ 1/N^2 (paper: 4.51e-3 at N = 10, 1.16e-5 at N = ... 184)
    e10, e100 = excess(lin, 10, "linear"), excess(lin, 100, "linear")
    assert 3e-3 < e10 < 6e-3
    assert -2.3 < math.log10(e100 / e10) < -1.7


def test_orbit_points_put_the_continuous_orbit_on_a_coarse_grid():
    """harmonic_oscillator(orbit_points=True): the stored refined orbit is a grid cycle, so even a coarse
    grid has p*_grid = 6 and l*_grid = the refined l* (within the input tolerance)."""
    from finite_empc.models import OSCILLATOR_REFINED_ORBIT

    plain = optimal_orbit(harmonic_oscillator(0.048, orbit_points=False))
    s = harmonic_oscillator(0.048, orbit_points=True)
    orbit = optimal_orbit(s)
    assert orbit.period == 6
    assert abs(float(orbit.l_star) - (-0.20561567868961603)) < 1e-8
    assert float(plain.l_star) > float(orbit.l_star) + 0.03  # the plain coarse grid is far above
    xy = s.points[[s.index(x) for x in orbit.states]]
    # the two x_1 coordinates near -0.0128 differ by 3e-10 and merge into one grid point
    assert max(np.abs(xy - p).max(axis=1).min() for p in OSCILLATOR_REFINED_ORBIT) < 1e-9
    with pytest.raises(ValueError, match="orbit_points"):
        harmonic_oscillator(0.048, orbit_points=True, u_max=0.2)
