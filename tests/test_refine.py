"""Tests of finite_empc.continuous.refine: local continuous refinement of grid orbits and MPC closed loops."""

import numpy as np
import pytest

from finite_empc.continuous.refine import refine_closed_loop, refine_orbit
from finite_empc.dp import solve
from finite_empc.grid import Grid, inner_linear_system
from finite_empc.models import (
    harmonic_oscillator,
    motivating_example,
    oscillator_initial_states,
)
from finite_empc.orbits import optimal_orbit

pytest.importorskip("scipy")

#: Fig. 'tp', LDE-MPC: J^tr at N = 15 and N = 18 (the same closed loop) and N = 24.
PAPER_TP_LINEAR = {15: 1.49581327774835, 18: 1.49581327769332, 24: 1.484611546324930}


def shift_system(points, cost):
    """``x+ = u`` on a 1-D grid, inputs in ``[points[0], points[-1]]``."""
    return inner_linear_system(Grid.from_axes(points), [[0.0]], [[1.0]], input_lo=points[0], input_hi=points[-1],
                               cost=cost)


# ------------------------------------------------------------------ orbits
def test_refine_steady_state_of_a_shift_system():
    # x+ = u, l = (x - 0.37)^2 + (u - 0.37)^2: the continuous optimum is the steady state 0.37, l* = 0
    s = shift_system(list(np.linspace(0, 1, 6)), cost=lambda x, u: (x[:, 0] - 0.37) ** 2 + (u[:, 0] - 0.37) ** 2)
    i = s.locate([0.4])
    ref = refine_orbit(s, [i])
    assert ref.success
    assert ref.l_star == pytest.approx(0.0, abs=1e-10)
    assert ref.states[0, 0] == pytest.approx(0.37, abs=1e-5)
    assert ref.grid_mean_cost == pytest.approx(2 * 0.03**2)
    assert ref.gap >= 0


@pytest.mark.parametrize("call", [lambda s: refine_orbit(s, [0]),
                                  lambda s: refine_closed_loop(s, [0.0], horizon=2, steps=1)])
def test_refinement_rejects_non_gridded_system(call):
    with pytest.raises(TypeError, match="GriddedSystem"):
        call(motivating_example())


# ------------------------------------------------------------------ closed loops: an exact reference
A_TARGET = 0.33


def lq_closed_loop(x0, N, weights, steps):
    """Independent reference: x+ = u, l = (u - x)^2 + (x - a)^2 without active constraints is a
    least-squares problem in (u_0..u_{N-1}); solve it exactly at each step and apply u_0."""
    xs, x = [x0], x0
    sw = np.sqrt(weights)
    for _ in range(steps):
        rows, rhs = [], []
        for k in range(N):  # term k: w_k [(u_k - x_k)^2 + (x_k - a)^2], x_k = x (k = 0) or u_{k-1}
            r = np.zeros(N)
            r[k] = sw[k]
            if k == 0:
                rows.append(r), rhs.append(sw[k] * x)
            else:
                r[k - 1] = -sw[k]
                rows.append(r), rhs.append(0.0)
                q = np.zeros(N)
                q[k - 1] = sw[k]
                rows.append(q), rhs.append(sw[k] * A_TARGET)
        u = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0]
        x = u[0]
        xs.append(x)
    return np.array(xs)


@pytest.mark.parametrize("discount", ["linear", "undiscounted"])
@pytest.mark.parametrize("N", [1, 3, 5])
def test_closed_loop_matches_least_squares_reference(discount, N):
    s = shift_system(list(np.linspace(0, 1, 11)), cost=lambda x, u: (u[:, 0] - x[:, 0]) ** 2 + (x[:, 0] - A_TARGET) ** 2)
    steps = 12
    cl = refine_closed_loop(s, [0.95], horizon=N, steps=steps, discount=discount)
    w = np.array([(N - k) / N if discount == "linear" else 1.0 for k in range(N)])
    ref = lq_closed_loop(0.95, N, w, steps)
    assert np.abs(cl.states[:, 0] - ref).max() < 1e-6
    # N = 1 is myopic (u = x costs nothing now): it stays; longer horizons move towards a
    assert (cl.states[-1, 0] == pytest.approx(0.95)) == (N == 1)
    assert cl.l_star == pytest.approx(0.0, abs=1e-10) and cl.optimal_period == 1  # refined steady state a
    assert cl.max_violation < 1e-9 and not cl.failures
    costs = (cl.inputs[:, 0] - cl.states[:-1, 0]) ** 2 + (cl.states[:-1, 0] - A_TARGET) ** 2
    assert np.allclose(cl.costs, costs, rtol=0, atol=1e-15)
    assert cl.accumulated_cost(steps) == pytest.approx(costs.sum())
    assert cl.transient_cost(5) == pytest.approx(costs[:5].sum() - 5 * cl.l_star)
    assert cl.transient_performance(3, p=2) == pytest.approx((cl.transient_cost(3) + cl.transient_cost(4)) / 2)


# ------------------------------------------------------------------ the oscillator (coarse aligned grid)
@pytest.fixture(scope="module")
def coarse():
    s = harmonic_oscillator(spacing=0.04)
    x1 = oscillator_initial_states()["x0^1"]
    ref = refine_orbit(s, optimal_orbit(s, reachable_from=s.locate(x1)))
    return s, x1, ref, solve(s, 30, "linear")


def test_lde_mpc_transient_matches_the_paper_where_the_grid_does_not(coarse):
    s, x1, ref, lin = coarse
    cl = refine_closed_loop(s, x1, horizon=15, steps=42, solution=lin, l_star=ref)
    assert abs(cl.transient_performance(25) - PAPER_TP_LINEAR[15]) < 1e-6
    assert cl.optimal_period == 6 and abs(cl.l_star + 0.2056157) < 1e-7
    # the continuous loop settles on a 6-periodic orbit 0.0066 off the optimal one, J_av - l* = 2.35e-5
    # (Fig. 'aap', N = 15: 2.34768645e-5), while the grid loop reaches the optimal orbit exactly
    assert abs(cl.final_average_cost() - cl.l_star - 2.34768645e-5) < 1e-9
    assert abs(cl.distance_to(ref)[-6:].max() - 0.0066234) < 1e-6
    assert cl.max_violation < 1e-9
    from finite_empc.mpc import closed_loop

    grid = closed_loop(s, s.locate(x1), horizon=15, steps=40, solution=lin, l_star=ref.l_star)
    assert float(grid.transient_performance(25, p=6)) - PAPER_TP_LINEAR[15] > 0.1  # the grid's transient error


@pytest.mark.parametrize("N", [18, 24])
def test_spread_seeds_find_the_lower_basin(coarse, N):
    """At N = 18 and 24 the grid's own plan refines to a worse local optimum at the first step; the
    grid's plans of nearby horizons find one lower by about 0.022, and the closed loop the paper's."""
    s, x1, ref, lin = coarse
    one = refine_closed_loop(s, x1, horizon=N, steps=30, solution=lin, l_star=ref)
    many = refine_closed_loop(s, x1, horizon=N, steps=30, solution=lin, l_star=ref, spread=6, spread_steps=1)
    assert not one.reseeded and one.solves == 30
    assert many.reseeded and many.reseeded[0][0] == 0 and many.reseeded[0][2] > 0.02
    assert many.solves > one.solves
    assert abs(many.transient_performance(25) - PAPER_TP_LINEAR[N]) < 1e-6
    assert one.transient_performance(25) - PAPER_TP_LINEAR[N] > 0.03


def test_period_horizon_seeds_recover_the_paper_for_p_step_mpc(coarse):
    """6-step MPC, N = 19: the spread seeds (horizons 13..25) all refine to a first plan 0.0055 worse than
    the one seeded by the grid's horizon-6 plan, which gives Fig. 'tp''s 1.4737065 (as at N = 13)."""
    s, x1, ref, lin = coarse
    und = solve(s, 25, "undiscounted")
    kw = dict(horizon=19, steps=30, discount="undiscounted", apply=6, solution=und, l_star=ref, spread=6)
    plain = refine_closed_loop(s, x1, **kw)
    seeded = refine_closed_loop(s, x1, horizons=(6, 12, 99), **kw)  # 99 > solution.horizon: skipped
    assert abs(seeded.transient_performance(25) - 1.4737065346) < 1e-6
    assert plain.transient_performance(25) - 1.4737065346 > 5e-3
    assert seeded.reseeded[0][:2] == (0, "grid horizon 6") and seeded.reseeded[0][2] > 5e-3
    with pytest.raises(ValueError, match="horizons item"):
        refine_closed_loop(s, x1, horizons=(0,), **kw)


def test_shift_seed_and_p_step(coarse):
    s, x1, ref, lin = coarse
    cl = refine_closed_loop(s, x1, horizon=15, steps=30, solution=lin, l_star=ref, shift=True)
    assert cl.solves == 2 * 30 - 1  # the shifted seed from the second step on
    assert abs(cl.transient_performance(25) - PAPER_TP_LINEAR[15]) < 1e-6
    und = solve(s, 13, "undiscounted")
    p = refine_closed_loop(s, x1, horizon=13, steps=30, discount="undiscounted", apply=6, solution=und,
                           l_star=ref)
    assert p.solves == 5 and p.apply == 6 and len(p.inputs) == 30


def test_bad_arguments_are_named(coarse):
    s, x1, ref, lin = coarse
    with pytest.raises(ValueError, match="apply=16"):
        refine_closed_loop(s, x1, horizon=15, steps=3, apply=16, solution=lin)
    with pytest.raises(ValueError, match="spread=-1"):
        refine_closed_loop(s, x1, horizon=15, steps=3, spread=-1, solution=lin)
    with pytest.raises(ValueError, match="x0"):
        refine_closed_loop(s, [0.0, 0.0, 0.0], horizon=15, steps=3, solution=lin, l_star=ref)
    with pytest.raises(ValueError, match="discount"):
        refine_closed_loop(s, x1, horizon=15, steps=3, discount="undiscounted", solution=lin, l_star=ref)
    with pytest.raises(ValueError, match="horizon 30 < horizon=40"):
        refine_closed_loop(s, x1, horizon=40, steps=3, solution=lin, l_star=ref)
    cl = refine_closed_loop(s, x1, horizon=3, steps=4, solution=lin, l_star=ref)
    with pytest.raises(ValueError, match="T=5"):
        cl.accumulated_cost(5)
    with pytest.raises(ValueError, match="l_star"):
        refine_closed_loop(s, x1, horizon=3, steps=4, solution=lin, l_star=float("nan"))
    assert refine_closed_loop(s, x1, horizon=3, steps=4, solution=lin, l_star=-0.2).optimal_period is None


# ------------------------------------------------------------------ open loops
def test_open_loop_matches_least_squares_and_checks_its_plan():
    from finite_empc.continuous.refine import refine_open_loop

    s = shift_system(list(np.linspace(0, 1, 11)), cost=lambda x, u: (u[:, 0] - x[:, 0]) ** 2 + (x[:, 0] - A_TARGET) ** 2)
    N = 4
    plan = [s.locate([v]) for v in (0.9, 0.7, 0.5, 0.4, 0.3)]
    ol = refine_open_loop(s, [0.95], plan, discount="linear")
    w = np.array([(N - k) / N for k in range(N)])
    ref = lq_closed_loop(0.95, N, w, 1)  # its first step is the open loop's first input
    assert ol.success and ol.max_violation < 1e-9
    assert ol.states[0, 0] == 0.95 and ol.states[1, 0] == pytest.approx(ref[1], abs=1e-7)
    x = ol.states[:, 0]
    u = ol.inputs[:, 0]
    assert ol.value == pytest.approx(float(np.dot(w, (u - x[:-1]) ** 2 + (x[:-1] - A_TARGET) ** 2)), abs=1e-12)
    assert ol.value <= ol.seed_value
    with pytest.raises(ValueError, match="at least two states"):
        refine_open_loop(s, [0.95], plan[:1])


def test_growth_model_loop_gives_the_papers_average_cost():
    """Economic growth, LDE-MPC N = 5 from x0 = 1: the refined loop settles at a steady state whose cost
    exceeds l* by Fig. 'conv_speed''s 2.0984331e-2 (a coarse grid alone is several % off)."""
    import math

    from finite_empc.models import GROWTH_STEADY_STATE, economic_growth

    s = economic_growth(1e-6, 1.2)
    xs = GROWTH_STEADY_STATE
    lstar = -math.log(5 * xs**0.34 - xs)
    cl = refine_closed_loop(s, [1.0], horizon=5, steps=40, l_star=lstar)
    assert cl.optimal_period is None
    assert cl.final_average_cost(1) - lstar == pytest.approx(0.0209843310438171, rel=1e-6)  # the paper
    assert abs(cl.costs[-1] - cl.costs[-2]) < 1e-9
    assert np.all(5 * cl.states[:-1, 0] ** 0.34 - cl.inputs[:, 0] > 0)  # admissible pairs only
