"""Tests of finite_empc.continuous.loop with grid seeds: the IPOPT closed loop against refine_closed_loop (SLSQP)."""

import numpy as np
import pytest

from finite_empc.continuous.examples import growth_model, oscillator_model
from finite_empc.continuous.local import solve_ocp
from finite_empc.continuous.loop import GridSeeds, closed_loop, grid_seeds
from finite_empc.continuous.periodic import optimal_periodic_orbit
from finite_empc.continuous.refine import refine_closed_loop, refine_open_loop
from finite_empc.dp import solve
from finite_empc.models import OSCILLATOR_REFINED_ORBIT, economic_growth, harmonic_oscillator

#: The paper run's seeds (finite_empc.paper: REFINE_SPREAD, REFINE_HORIZONS), for horizons up to 30.
SPREAD, HORIZONS = 6, range(6, 31, 6)
STEPS = 31  # J^tr needs T = 25..30


@pytest.fixture(scope="module")
def osc():
    return oscillator_model()


@pytest.fixture(scope="module")
def grid():
    s = harmonic_oscillator(spacing=0.05)
    return s, {d: solve(s, 30, d) for d in ("linear", "undiscounted")}


@pytest.fixture(scope="module")
def orbit(osc):
    return optimal_periodic_orbit(osc, 6, seeds=[OSCILLATOR_REFINED_ORBIT])


def jtr(costs, l_star):
    return sum(float(np.sum(costs[:T])) - T * l_star for T in range(25, 31)) / 6


# ------------------------------------------------------------------ against refine_closed_loop
@pytest.mark.parametrize("N", [10, 15])
def test_grid_seeded_lde_loop_reproduces_refine(osc, grid, orbit, N):
    # Example 'Harmonic oscillator', LDE-MPC from x0^1: same seeds (the grid's optimal open loop of horizon N
    # from the nearest grid state), IPOPT with exact derivatives instead of SLSQP with finite differences
    s, sols = grid
    ref = refine_closed_loop(s, osc.initial_states["x0^1"], horizon=N, steps=STEPS, solution=sols["linear"],
                             l_star=orbit.l_star)
    cl = closed_loop(osc, "x0^1", N, steps=STEPS, grid=s, solution=sols["linear"], shift=False, l_star=orbit)
    assert cl.transient_performance(25) == pytest.approx(ref.transient_performance(25, 6), abs=1e-8)
    assert cl.transient_performance(25) == pytest.approx(jtr(cl.costs, orbit.l_star), abs=1e-13)
    assert np.all(cl.costs <= ref.costs + 1e-8)  # the same per-step costs, up to the solvers' tolerances
    np.testing.assert_allclose(cl.states, ref.states, rtol=0, atol=1e-8)
    assert cl.max_violation == 0.0 and {r.seed for r in cl.records} == {f"grid horizon {N}"}
    if N == 10:  # each MPC value is no worse than SLSQP's local optimum from the same seed at the same state
        seeds = grid_seeds(s, sols["linear"], N)
        for r in cl.records:
            plan = seeds.path(s.locate(r.state), N)[0]
            assert r.value <= refine_open_loop(s, r.state, plan).value + 1e-9


def test_p_step_loop_with_the_paper_seeds_reproduces_refine(osc, grid, orbit):
    # p*-step MPC (apply = 6), seeded at every solve with the grid plans of N-6..N+6 and 6, 12, ..., 30
    s, sols = grid
    sol = sols["undiscounted"]
    kw = dict(solution=sol, spread=SPREAD, horizons=HORIZONS)
    ref = refine_closed_loop(s, osc.initial_states["x0^1"], horizon=12, steps=STEPS, discount="undiscounted",
                             apply=6, l_star=orbit.l_star, **kw)
    cl = closed_loop(osc, "x0^1", 12, "undiscounted", STEPS, apply=6, grid=s, shift=False, l_star=orbit, **kw)
    assert [r.step for r in cl.records] == [0, 6, 12, 18, 24, 30] and cl.apply == 6
    assert cl.transient_performance(25) == pytest.approx(ref.transient_performance(25, 6), abs=1e-8)
    assert np.all(cl.costs <= ref.costs + 1e-8)
    assert cl.solves == ref.solves  # the same seeds, duplicates dropped alike
    assert cl.records[0].candidates > 1


def test_lde_loop_with_spread_at_the_first_solve(osc, grid, orbit):
    # the paper run's LDE setting: the spread seeds at the first MPC solve only (spread_steps=1)
    s, sols = grid
    kw = dict(solution=sols["linear"], spread=SPREAD, horizons=HORIZONS, spread_steps=1)
    ref = refine_closed_loop(s, osc.initial_states["x0^1"], horizon=14, steps=STEPS, l_star=orbit.l_star, **kw)
    cl = closed_loop(osc, "x0^1", 14, steps=STEPS, grid=s, shift=False, l_star=orbit, **kw)
    assert cl.transient_performance(25) == pytest.approx(ref.transient_performance(25, 6), abs=1e-8)
    assert cl.records[0].candidates > 1 and all(r.candidates == 1 for r in cl.records[1:])
    assert cl.solves == ref.solves


def test_shifted_seed_when_apply_equals_the_horizon(osc, grid):
    # p-step MPC with N = p: the shifted plan is the last state and input repeated
    s, sols = grid
    cl = closed_loop(osc, "x0^1", 6, "undiscounted", 13, apply=6, grid=s, solution=sols["undiscounted"])
    assert [r.step for r in cl.records] == [0, 6, 12] and cl.records[1].candidates == 2
    plain = closed_loop(osc, "x0^1", 6, "undiscounted", 13, apply=6)  # the default seed, then shifted plans
    assert [r.seed for r in plain.records] == ["default", "shifted", "shifted"] and plain.steps == 13


def test_grid_solved_when_no_solution_is_given(osc, grid):
    s, sols = grid
    given = closed_loop(osc, "x0^2", 6, steps=4, grid=s, solution=sols["linear"], spread=2)
    solved = closed_loop(osc, "x0^2", 6, steps=4, grid=s, spread=2)  # DP on the grid to N + spread = 8
    np.testing.assert_array_equal(given.states, solved.states)
    assert given.records[0].seed.startswith("grid horizon")


def test_growth_loop_with_grid_seeds_matches_the_default_seeds():
    # Example 'Economic growth' is convex: the grid seeds lead to the same optimum as the default seed
    m = growth_model()
    s = economic_growth(first_step=1e-2, ratio=1.5)
    seeded = closed_loop(m, "x0", 5, "undiscounted", 30, grid=s)
    plain = closed_loop(m, "x0", 5, "undiscounted", 30)
    assert seeded.average_cost() == pytest.approx(plain.average_cost(), abs=1e-10)
    assert seeded.records[0].seed == "grid horizon 5"


# ------------------------------------------------------------------ the seed source
def test_grid_seeds_are_the_grids_optimal_open_loops(osc, grid):
    s, sols = grid
    sol = sols["linear"]
    x = osc.initial_states["x0^3"] + 0.01  # off the grid: the nearest grid state's plans
    seeds = grid_seeds(s, sol, 8, spread=2, horizons=[12, 8, 40], spread_steps=1, model=osc)
    assert isinstance(seeds, GridSeeds) and seeds.horizons == (8, 6, 7, 9, 10, 12)  # N first; 40 > 30 skipped
    i = s.locate(x)
    states, inputs = sol.open_loop(s.states[i], 8)
    named = seeds.named(0, x)
    assert named[0][0] == "grid horizon 8"
    np.testing.assert_array_equal(named[0][1][0], s.points[[s.index(v) for v in states]])
    np.testing.assert_array_equal(named[0][1][1], s.path_inputs(states, inputs))
    paths = [seeds.path(i, n) for n in seeds.horizons]
    assert len(named) == len(set(paths))  # duplicates dropped
    assert all(len(p[0]) == 9 and len(p[1]) == 8 for p in paths)  # cut or continued to N steps
    assert len(seeds(1, x)) == 1  # after spread_steps solves: the horizon-N plan only
    assert solve_ocp(osc, x, 8, seeds=seeds(0, x)).seed < len(named)  # a seed source serves solve_ocp too


def test_named_initial_states(osc):
    a = closed_loop(osc, "x0^2", 3, steps=2)
    b = closed_loop(osc, osc.initial_states["x0^2"], 3, steps=2)
    np.testing.assert_array_equal(a.states, b.states)
    assert solve_ocp(osc, "x0^1", 2).value == solve_ocp(osc, osc.initial_states["x0^1"], 2).value
    with pytest.raises(ValueError, match=r"x0='x0\^9': not a named initial state of model oscillator.*'x0\^1'"):
        closed_loop(osc, "x0^9", 3)


# ------------------------------------------------------------------ errors
@pytest.fixture(scope="module")
def growth_grid():
    return economic_growth(first_step=1e-2, ratio=1.5)


@pytest.mark.parametrize("kw, exc, match", [
    (dict(x0=[1.5, 0.0]), ValueError, r"x\[0\] = 1\.5 > state_hi\[0\] = 1\.0"),
    (dict(horizon=0), ValueError, "horizon=0"),
    (dict(horizon=2.5), TypeError, "horizon=2.5"),
    (dict(discount="quadratic"), ValueError, "unknown discount 'quadratic'"),
    (dict(grid="grid"), TypeError, "grid: expected a GriddedSystem"),
    (dict(grid="growth"), ValueError, "built from another model than oscillator: its states have 1 coordinates"),
    (dict(model=oscillator_model(u_max=0.2)), ValueError, r"another model.*input_lo is \[-0\.1, -0\.1\] on the grid"),
    (dict(model=oscillator_model(w0=1.0)), ValueError, r"another model.*the model moves to f\(x, u\)"),
    (dict(solution="undiscounted"), ValueError, "solved with discount undiscounted but discount=linear"),
    (dict(solution="short"), ValueError, "horizon 4 < horizon=5"),
    (dict(spread=-1), ValueError, "spread=-1: expected an int >= 0"),
    (dict(horizons=[0]), ValueError, "horizons item=0"),
    (dict(grid=None, spread=2), ValueError, "spread: options of the grid seeds; pass grid="),
    (dict(grid=None, solution="linear"), ValueError, "solution: options of the grid seeds"),
    (dict(grid=None, seeds="seeds6"), ValueError, "grid seeds of horizon 6, but horizon=5"),
])
def test_bad_arguments(osc, grid, growth_grid, kw, exc, match):
    s, sols = grid
    kw = {**dict(model=osc, x0="x0^1", horizon=5, grid=s), **kw}
    kw["grid"] = {"growth": growth_grid}.get(kw["grid"], kw["grid"])
    if "solution" in kw:
        kw["solution"] = solve(s, 4) if kw["solution"] == "short" else sols[kw["solution"]]
    if kw.get("seeds") == "seeds6":
        kw["seeds"] = grid_seeds(s, sols["linear"], 6)
    model, x0, horizon = kw.pop("model"), kw.pop("x0"), kw.pop("horizon")
    with pytest.raises(exc, match=match):
        closed_loop(model, x0, horizon, steps=2, **kw)


def test_grid_seeds_bad_arguments(osc, grid):
    s, sols = grid
    with pytest.raises(TypeError, match="system: expected a GriddedSystem"):
        grid_seeds("grid", sols["linear"], 5)
    with pytest.raises(TypeError, match="solution: expected a finite_empc.dp.Solution"):
        grid_seeds(s, None, 5)
    with pytest.raises(ValueError, match="spread_steps=-1"):
        grid_seeds(s, sols["linear"], 5, spread_steps=-1)
    with pytest.raises(ValueError, match="another model"):
        grid_seeds(s, sols["linear"], 5, model=oscillator_model(u_max=0.2))


def test_finite_simulation_bounds(osc):
    cl = closed_loop(osc, "x0^1", 3, steps=4, l_star=-0.2)
    assert cl.accumulated_cost(4) == pytest.approx(float(np.sum(cl.costs)), abs=1e-15)
    with pytest.raises(ValueError, match="T=5 exceeds the 4 simulated steps"):
        cl.accumulated_cost(5)
    with pytest.raises(ValueError, match="T=-1: expected an int >= 0"):
        cl.accumulated_cost(-1)
    with pytest.raises(ValueError, match="T=5 exceeds"):
        cl.transient_performance(2, 4)
    assert cl.transient_performance(1, 2) == pytest.approx(((cl.costs[0] + 0.2) + (cl.costs[:2].sum() + 0.4)) / 2)


def test_a_p_step_loop_with_p_above_12_is_found_periodic():
    """``stop_periodic`` tests periods up to ``max(12, apply)``: a 13-step loop that settles is periodic at its third
    solve (before, periods were limited to 12 and such a loop never stopped)."""
    from finite_empc.continuous.model import ContinuousModel
    from finite_empc.continuous.structure import LinearCubic

    A, B = np.diag([0.5, 0.5]), np.array([[1.0], [0.0]])
    m = ContinuousModel("settles", lambda x, u, ops: ops.mtimes(A, x) + ops.mtimes(B, u), lambda x, u, ops: x[0] ** 3,
                        [-1.0, -1.0], [1.0, 1.0], [-0.1], [0.1], structure=LinearCubic(A, B, 0, 1.0))
    cl = closed_loop(m, [0.4, 0.3], 14, "undiscounted", 60, apply=13, stop_periodic=1e-3)  # u(13) free, not applied
    assert cl.periodic_from == 26 and len(cl.records) == 2 and len(cl.inputs) == 60
    assert np.allclose(cl.states[26], cl.states[39], atol=1e-12)  # the cycle repeated
