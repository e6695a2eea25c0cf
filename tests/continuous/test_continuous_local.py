"""Tests of finite_empc.continuous.local, periodic and loop: IPOPT against brute force, the exact grid DP, the paper."""

import csv
import importlib.resources

import numpy as np
import pytest

from finite_empc.continuous.examples import growth_model, oscillator_model
from finite_empc.continuous.local import Plan, solve_ocp
from finite_empc.continuous.loop import ContinuousClosedLoop, closed_loop
from finite_empc.continuous.model import ContinuousModel
from finite_empc.continuous.periodic import optimal_periodic_orbit
from finite_empc.discount import exponential, weights
from finite_empc.dp import solve
from finite_empc.errors import InfeasibleError
from finite_empc.models import GROWTH_STEADY_STATE, OSCILLATOR_REFINED_ORBIT, harmonic_oscillator, oscillator_matrices

scipy_optimize = pytest.importorskip("scipy.optimize")

XS = GROWTH_STEADY_STATE
L_STAR_GROWTH = -np.log(5 * XS ** 0.34 - XS)
#: The paper's l* of Example 'Harmonic oscillator' and Fig. 'tp' (LDE-MPC, J^tr at N = 15 and 24).
PAPER_LSTAR = -0.2056157
PAPER_TP_LINEAR = {15: 1.49581327774835, 24: 1.484611546324930}


def state_points(system) -> np.ndarray:
    """Coordinates of a gridded system's states (``system.points``; ``coordinates`` in older versions)."""
    return np.asarray(system.coordinates if hasattr(system, "coordinates") else system.points)


def paper_conv_speed(series: str, N: int) -> float:
    """The paper's J_av - l* of Fig. 'conv_speed' (finite_empc/paper_data/conv_speed.csv)."""
    text = (importlib.resources.files("finite_empc") / "paper_data" / "conv_speed.csv").read_text()
    rows = csv.DictReader(line for line in text.splitlines() if not line.startswith("#"))
    return next(float(r["value"]) for r in rows if r["series"] == series and int(r["N"]) == N)


@pytest.fixture(scope="module")
def osc():
    return oscillator_model()


@pytest.fixture(scope="module")
def growth():
    return growth_model()


def discounted(model, plan, w):
    return float(np.dot(w, model.stage_cost(plan.states[:-1], plan.inputs)))


# ------------------------------------------------------------------ brute force
def test_growth_horizon_one_goes_to_the_lower_bound(growth):
    plan = solve_ocp(growth, [1.0], 1)
    assert plan.inputs.tolist() == [[0.1]]
    assert plan.value == pytest.approx(-np.log(5 - 0.1), rel=1e-15)


@pytest.mark.parametrize("x0", [0.3, 1.0, 4.0])
@pytest.mark.parametrize("discount, w", [("linear", [1.0, 0.5]), ("undiscounted", [1.0, 1.0])])
def test_growth_horizon_two_against_dense_multistart(growth, x0, discount, w):
    def J(u):
        g0, g1 = 5 * x0 ** 0.34 - u[0], 5 * u[0] ** 0.34 - u[1]
        return 1e6 if min(g0, g1) <= 0 else -w[0] * np.log(g0) - w[1] * np.log(g1)  # a wall outside the domain

    best = np.inf
    for u0 in np.linspace(0.1, min(10, 5 * x0 ** 0.34) - 1e-3, 7):  # many starts, dense SLSQP
        r = scipy_optimize.minimize(J, [u0, 0.1], method="L-BFGS-B", bounds=[(0.1, 10)] * 2,
                                    options=dict(ftol=1e-15, gtol=1e-12))
        best = min(best, r.fun)
    plan = solve_ocp(growth, [x0], 2, discount)
    assert plan.value <= best + 1e-12
    assert plan.value == pytest.approx(best, abs=1e-10)


def test_oscillator_horizon_two_against_enumeration(osc):
    # J = x0_1^3 + (1/2) (A x0 + B u)_1^3: cubic of a linear function of u, minimised over a fine u-grid
    A, B = oscillator_matrices()
    x0 = np.array([-0.9, 0.4])
    g = np.linspace(-0.1, 0.1, 801)
    U = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    X1 = x0 @ A.T + U @ B.T
    ok = np.all(np.abs(X1) <= 1, axis=1)
    J = x0[0] ** 3 + 0.5 * X1[ok, 0] ** 3
    plan = solve_ocp(osc, x0, 2)
    assert plan.value <= J.min() + 1e-13
    assert plan.value == pytest.approx(J.min(), abs=1e-12)  # the optimum is a corner of U, on the u-grid


# ------------------------------------------------------------------ the exact grid DP
@pytest.fixture(scope="module")
def grid():
    s = harmonic_oscillator(spacing=0.05, orbit_points=False)
    return s, solve(s, 10, "linear")


@pytest.mark.parametrize("key", ["x0^1", "x0^2", "x0^3"])
@pytest.mark.parametrize("N", [3, 6, 10])
def test_oscillator_against_exact_grid_dp(osc, grid, key, N):
    # Inner rule: every grid path is a feasible continuous path (inputs relaxed by tol = 1e-9), so the
    # continuous optimum is at most the grid's value up to that relaxation; seeded with the grid's optimal
    # open loop, the local solve starts in the grid's (globally optimal on the grid) basin.
    s, sol = grid
    x0 = osc.initial_states[key]
    i = s.locate(x0)
    np.testing.assert_allclose(state_points(s)[i], x0, atol=1e-12)
    states, _ = sol.open_loop(s.states[i], N)
    seed = (state_points(s)[list(states)], s.path_inputs(states))
    v_grid = float(sol.value(s.states[i], N))
    plan = solve_ocp(osc, x0, N, seeds=[seed])
    assert plan.max_violation == 0.0
    assert plan.value <= v_grid + 1e-8
    assert v_grid - plan.value < 0.02 * N  # the grid's discretisation error (spacing 0.05)


# ------------------------------------------------------------------ the plan
def test_plan_is_the_simulation_of_its_inputs(osc):
    x0 = osc.initial_states["x0^1"]
    plan = solve_ocp(osc, x0, 12)
    assert isinstance(plan, Plan) and plan.solver == "ipopt" and plan.horizon == 12 and plan.discount == "linear"
    assert plan.states.shape == (13, 2) and plan.inputs.shape == (12, 2)
    np.testing.assert_array_equal(plan.states, osc.simulate(x0, plan.inputs))
    assert plan.value == discounted(osc, plan, (12 - np.arange(12)) / 12)
    assert plan.max_violation == 0.0 and np.all(osc.state_violation(plan.states) == 0)
    assert np.all(np.abs(plan.inputs) <= 0.1)
    assert plan.solver_status in ("Solve_Succeeded", "Solved_To_Acceptable_Level") and plan.tolerance == 1e-12


@pytest.mark.parametrize("discount, w", [
    ("undiscounted", np.ones(8)),
    (exponential(0.8), 0.8 ** np.arange(8)),
    ("exponential:4/5", 0.8 ** np.arange(8)),
    (lambda n, k: 1.0 if 2 * k < n else 2 * (n - k) / n, [1, 1, 1, 1, 1, 0.75, 0.5, 0.25]),
    (weights(lambda n, k: (k + 1) / n, name="rising"), (np.arange(8) + 1) / 8),
])
def test_every_discount_form(growth, discount, w):
    plan = solve_ocp(growth, [1.0], 8, discount)
    assert plan.value == pytest.approx(discounted(growth, plan, w), rel=1e-15)
    other = solve_ocp(growth, [1.0], 8, "linear")  # a different discount gives a different optimum
    assert discounted(growth, plan, w) <= discounted(growth, other, w) + 1e-12


def test_lowest_seed_wins_and_is_recorded(osc):
    x0 = np.array([0.1, 0.0])
    N = 9
    a = solve_ocp(osc, x0, N, seeds=[np.full((N, 2), 0.1)])
    b = solve_ocp(osc, x0, N, seeds=[np.full((N, 2), -0.1)])
    both = solve_ocp(osc, x0, N, seeds=[np.full((N, 2), 0.1), np.full((N, 2), -0.1)])
    assert both.value == min(a.value, b.value)
    assert both.seed == (0 if a.value <= b.value + 1e-10 else 1)
    again = solve_ocp(osc, x0, N, seeds=[both, (both.states[1:], both.inputs)])  # Plans and pairs as seeds
    assert again.value <= both.value + 1e-12


# ------------------------------------------------------------------ errors
@pytest.mark.parametrize("call, exc, match", [
    (lambda m: solve_ocp(m, [1.5, 0.0], 3), ValueError, r"x\[0\] = 1\.5 > state_hi\[0\] = 1\.0"),
    (lambda m: solve_ocp(m, [0.0, 0.0], 0), ValueError, "horizon=0"),
    (lambda m: solve_ocp(m, [0.0, 0.0], 2.5), TypeError, "horizon=2.5"),
    (lambda m: solve_ocp(m, [0.0, 0.0], True), TypeError, "horizon=True"),
    (lambda m: solve_ocp(m, [0.0, 0.0], 3, "quadratic"), ValueError, "unknown discount 'quadratic'"),
    (lambda m: solve_ocp(m, [0.0, 0.0], 3, solver="scip"), ValueError, "solver='scip'"),
    (lambda m: solve_ocp(m, [0.0, 0.0], 3, seeds=[np.zeros((2, 2))]), ValueError, r"seeds\[0\]: expected 3 inputs"),
    (lambda m: solve_ocp(m, [0.0, 0.0], 3, seeds=[(np.zeros((7, 2)), np.zeros((3, 2)))]), ValueError, "states"),
    (lambda m: solve_ocp("model", [0.0], 3), TypeError, "ContinuousModel"),
    (lambda m: optimal_periodic_orbit(m, 0), ValueError, "period=0"),
    (lambda m: optimal_periodic_orbit(m, 2, seeds=[np.zeros((3, 2))]), ValueError, r"seeds\[0\]: expected a lap of 2"),
    (lambda m: closed_loop(m, [0.0, 0.0], 3, steps=2, apply=4), ValueError, "apply=4"),
    (lambda m: closed_loop(m, [0.0, 0.0], 3, steps=2, seeds=[1]), TypeError, "callable"),
])
def test_bad_arguments(osc, call, exc, match):
    with pytest.raises(exc, match=match):
        call(osc)


def test_seed_with_undefined_cost_names_seed_and_step(growth):
    # x0 = 1: u0 = 2 is admissible (5 > 2), then x1 = 2 and u1 = 9 > 5 * 2^0.34 = 6.33: log of a negative number
    with pytest.raises(ValueError, match=r"seeds\[1\]: the cost is undefined at step k=1"):
        solve_ocp(growth, [1.0], 3, seeds=[np.full((3, 1), 0.5), [[2.0], [9.0], [1.0]]])
    with pytest.raises(ValueError, match=r"step t=0.*seeds\[0\]: the cost is undefined at step k=0"):
        closed_loop(growth, [1.0], 2, steps=3, seeds=lambda t, x: [np.full((2, 1), 7.0)])
    with pytest.raises(ValueError, match=r"seeds\[0\]: the cost is undefined at k=0"):
        optimal_periodic_orbit(growth, 1, seeds=[([1.0], [7.0])])


def test_infeasible_problem_raises_infeasible_error():
    # x+ = u with U = [2, 3] but X = [0, 1]: no step can stay in X
    m = ContinuousModel("leave", lambda x, u, ops: ops.vertcat(u[0]), lambda x, u, ops: x[0] ** 2, [0.0], [1.0],
                        [2.0], [3.0])
    with pytest.raises(InfeasibleError, match=r"x0=\[0\.5\] \(horizon 2"):
        solve_ocp(m, [0.5], 2)
    with pytest.raises(InfeasibleError, match=r"step t=0, state x=\[0\.5\]"):
        closed_loop(m, [0.5], 2, steps=2)


# ------------------------------------------------------------------ periodic orbits
def test_oscillator_optimal_orbit(osc):
    seeded = optimal_periodic_orbit(osc, 6, seeds=[OSCILLATOR_REFINED_ORBIT])
    assert seeded.l_star == pytest.approx(PAPER_LSTAR, abs=1e-7)  # Definition 'Optimal periodic orbit', p* = 6
    assert seeded.period == seeded.minimal_period == 6 and seeded.max_violation < 1e-12
    shift = int(np.argmin(np.abs(seeded.states - OSCILLATOR_REFINED_ORBIT[0]).sum(axis=1)))  # up to a phase shift
    np.testing.assert_allclose(np.roll(seeded.states, -shift, axis=0), OSCILLATOR_REFINED_ORBIT, atol=1e-6)
    assert seeded.states[:, 0].min() == pytest.approx(-1.0, abs=1e-10)  # the orbit touches the box
    free = optimal_periodic_orbit(osc, 6)  # default multistart seeds
    assert free.l_star == pytest.approx(seeded.l_star, abs=1e-10)
    laps = optimal_periodic_orbit(osc, 12, seeds=[np.vstack([OSCILLATOR_REFINED_ORBIT] * 2)])
    assert laps.minimal_period == 6 and laps.l_star == pytest.approx(seeded.l_star, abs=1e-10)


def test_optimal_periodic_orbit_from_a_grid_orbit():
    from finite_empc.models import harmonic_oscillator
    from finite_empc.orbits import optimal_orbit

    osc = oscillator_model()
    grid = harmonic_oscillator(spacing=0.1, orbit_points=False)
    orbit = optimal_orbit(grid)
    assert orbit.period == 6 and float(orbit.l_star) > PAPER_LSTAR + 1e-3  # the grid's orbit is coarse ...
    found = optimal_periodic_orbit(osc, 6, grid=grid)  # ... its lap seeds the continuous problem
    assert found.l_star == pytest.approx(PAPER_LSTAR, abs=1e-7) and found.seed == 0
    twice = optimal_periodic_orbit(osc, 12, grid=grid, orbit=orbit)  # two laps of it
    assert twice.minimal_period == 6 and twice.l_star == pytest.approx(found.l_star, abs=1e-10)
    with pytest.raises(ValueError, match="period=4: the grid orbit has 6 states"):
        optimal_periodic_orbit(osc, 4, grid=grid)
    with pytest.raises(ValueError, match="needs its grid"):
        optimal_periodic_orbit(osc, 6, orbit=orbit)
    with pytest.raises(ValueError, match="another model"):
        optimal_periodic_orbit(growth_model(), 1, grid=grid)


def test_growth_optimal_orbit_is_the_steady_state(growth):
    orbit = optimal_periodic_orbit(growth, 1)
    assert orbit.states[0, 0] == pytest.approx(XS, rel=1e-8)
    assert orbit.l_star == pytest.approx(L_STAR_GROWTH, abs=1e-13)
    two = optimal_periodic_orbit(growth, 2, seeds=[([1.0, 3.0], [3.0, 1.0])])
    assert two.minimal_period == 1 and two.l_star == pytest.approx(L_STAR_GROWTH, abs=1e-12)


# ------------------------------------------------------------------ closed loops
@pytest.mark.parametrize("discount, N", [("linear", 2), ("linear", 5), ("linear", 10),
                                         ("undiscounted", 2), ("undiscounted", 5), ("undiscounted", 10)])
def test_growth_closed_loop_against_fig_conv_speed(growth, discount, N):
    # Example 'Economic growth': the closed loop settles at the fixed point of the MPC map; J_av - l*
    cl = closed_loop(growth, [1.0], N, discount, steps=45)
    assert abs(cl.states[-1, 0] - cl.states[-2, 0]) < 1e-13  # stationary
    paper = paper_conv_speed(discount, N)
    assert (cl.average_cost() - L_STAR_GROWTH) / paper == pytest.approx(1.0, abs=1e-5)
    assert cl.max_violation == 0.0


def test_oscillator_lde_closed_loop_against_fig_tp(osc):
    orbit = optimal_periodic_orbit(osc, 6, seeds=[OSCILLATOR_REFINED_ORBIT])
    cl = closed_loop(osc, osc.initial_states["x0^1"], 15, steps=31, l_star=orbit)
    assert isinstance(cl, ContinuousClosedLoop) and cl.steps == 31 and cl.period == 6
    assert cl.transient_performance(25) == pytest.approx(PAPER_TP_LINEAR[15], abs=1e-6)
    manual = sum(cl.costs[:T].sum() - T * orbit.l_star for T in range(25, 31)) / 6  # J^tr as defined
    assert cl.transient_performance(25, 6, l_star=orbit.l_star) == pytest.approx(manual, abs=1e-13)
    assert cl.accumulated_cost(10) == pytest.approx(cl.costs[:10].sum(), abs=1e-15)
    assert np.all(osc.state_violation(cl.states) == 0.0) and cl.max_violation == 0.0
    np.testing.assert_array_equal(cl.costs, cl.states[:-1, 0] ** 3)
    assert [r.seed for r in cl.records] == ["default"] + ["shifted"] * 30
    with pytest.raises(ValueError, match="T=40"):
        cl.accumulated_cost(40)


def test_closed_loop_seeds_callable_and_p_step(osc):
    calls = []

    def seeds(t, x):
        calls.append((t, x.tolist()))
        return [np.zeros((12, 2))]

    x0 = osc.initial_states["x0^3"]
    cl = closed_loop(osc, x0, 12, "undiscounted", steps=13, apply=6, seeds=seeds, shift=False)
    assert [t for t, _ in calls] == [0, 6, 12] and calls[0][1] == x0.tolist()
    assert cl.apply == 6 and len(cl.records) == 3 and cl.steps == 13
    assert {r.seed for r in cl.records} == {"seeds[0]"} and all(r.candidates == 1 for r in cl.records)
    first = solve_ocp(osc, x0, 12, "undiscounted", seeds=[np.zeros((12, 2))])
    np.testing.assert_allclose(cl.states[:7], first.states[:7], atol=1e-12)  # p-step MPC applies 6 inputs
    with pytest.raises(ValueError, match="l\\* is unknown"):
        cl.transient_performance(2, 6)


def _cube_model():
    """``x+ = u``, ``l = x^3``, ``X = [-1, 1]``, ``U = [-1, 1/2]``: Newton's stationarity step on ``x^3`` is ``x/2``."""
    return ContinuousModel(name="cube", f=lambda x, u, ops: u, cost=lambda x, u, ops: x[0] ** 3,
                           state_lo=[-1.0], state_hi=[1.0], input_lo=[-1.0], input_hi=[0.5])


@pytest.mark.parametrize("fallback", [True, False])
def test_flat_stage_escape(monkeypatch, fallback):
    """From u = 0.3, exact-Hessian IPOPT stops at the flat point x = 0 of x^3 (stationary, not a minimum);
    looking to both sides of the flat stages (FLAT_STAGE) reaches the minimum x = -1 at both stages."""
    import finite_empc.continuous._nlp as nlp

    if not fallback:
        monkeypatch.setattr(nlp, "FLAT_STAGE", -1.0)  # no stage is flat: no escape
    m = _cube_model()
    plan = solve_ocp(m, [0.2], 3, "undiscounted", seeds=[[[0.3], [0.3], [0.0]]])
    newton = nlp.solve_local(m, np.array([0.2]), 3, np.ones(3), [("seed", np.array([[0.3], [0.3], [0.0]]), False)],
                             1e-12, 3000)
    if fallback:
        assert plan.value == pytest.approx(0.2 ** 3 - 2, abs=1e-9)
        np.testing.assert_allclose(plan.inputs[:2, 0], [-1.0, -1.0], atol=1e-8)
    else:  # the test can fail: without the fallback the plan sits on the flat point
        assert plan.value > 0.2 ** 3 - 1e-6
        np.testing.assert_allclose(newton.states[1:3, 0], 0.0, atol=1e-4)  # both stages on the flat point


def test_flat_stages():
    from finite_empc.continuous._nlp import flat_stages

    m = _cube_model()
    states, inputs = np.array([[0.2], [0.0], [1e-5], [0.5]]), np.array([[0.0], [1e-5], [0.5]])
    assert flat_stages(m, states, inputs).tolist() == [1, 2]  # gradients 0 and 3e-10; stage 0 is fixed
    assert flat_stages(m, np.array([[0.0], [0.5], [1e-3], [0.5]]), inputs).tolist() == []  # gradient 3e-6 at k = 2


@pytest.mark.parametrize("branches", [2, 0])
def test_flat_stage_escape_of_an_orbit(monkeypatch, branches):
    """The 1-periodic orbit x = u of the cube model: from x = 0.3 IPOPT stops at the flat point 0 (mean cost 0);
    the escape finds x = -1 (mean cost -1). With no flat stage looked at (branches 0) it stays at 0."""
    import finite_empc.continuous._nlp as nlp

    monkeypatch.setattr(nlp, "FLAT_BRANCHES", branches)
    orbit = optimal_periodic_orbit(_cube_model(), 1, seeds=[(np.array([[0.3]]), np.array([[0.3]]))])
    assert orbit.l_star == pytest.approx(-1.0 if branches else 0.0, abs=1e-6)


#: The 0.02 grid's optimal LDE open loop of horizon 20 from x0^1 (its inputs, to 6 digits): from this seed
#: IPOPT alone stops with x_1(7) = 3e-6 at -0.984658673482, 3.59e-5 above the plan the escape finds.
_N20_SEED = [[-0.091354, -0.089744], [0.091397, -0.089769], [0.1, 0.09995], [0.099956, 0.099975],
             [-0.091878, 0.09531], [-0.1, 0.090621], [-0.090393, 0.085074], [-0.034935, 0.088151],
             [0.098646, 0.097555], [0.097205, 0.09995], [-0.093275, 0.09768], [-0.089101, 0.079578], [0.1, 0.1],
             [-0.1, 0.1], [-0.0, 0.1], [0.1, 0.1], [-0.1, 0.1], [0.0, 0.1], [0.094183, 0.099354], [-0.092158, 0.075475]]


@pytest.mark.parametrize("branches", [2, 0])
def test_oscillator_lde_20_leaves_the_flat_point(osc, monkeypatch, branches):
    import finite_empc.continuous._nlp as nlp

    monkeypatch.setattr(nlp, "FLAT_BRANCHES", branches)
    plan = solve_ocp(osc, "x0^1", 20, "linear", seeds=[np.array(_N20_SEED)])
    if branches:
        assert plan.value == pytest.approx(-0.984694573537, abs=1e-9)  # SLSQP's plan: x_1(7) = -0.0385
        assert plan.states[7, 0] == pytest.approx(-0.0385, abs=1e-3)
    else:
        assert plan.value == pytest.approx(-0.984658673482, abs=1e-9)
        assert abs(plan.states[7, 0]) < 1e-4


# the 0.01-grid plan (states and inputs, 6 digits) that seeds undiscounted MPC at N = 14, t = 12 in the paper run
_N14_SEED_STATES = [[-1.0, -0.114592], [-0.300761, -0.907183], [0.66693, -0.592056], [0.862423, 0.40107],
                    [-0.012794, 0.996688], [-1.0, 0.522217], [-1.0, -0.522217], [-0.012794, -0.996688],
                    [0.726315, -0.474471], [0.726315, 0.474471], [-0.012794, 0.996688], [-1.0, 0.522217],
                    [-1.0, -0.522217], [-0.017296, -1.0], [0.735352, -0.487014]]
_N14_SEED_INPUTS = [[0.09914, -0.037724], [0.092598, 0.094063], [0.077293, 0.099899], [-0.061869, 0.095301],
                    [-0.1, 0.1], [0.0, 0.1], [0.1, 0.1], [-0.1, 0.1], [-0.0, 0.1], [0.1, 0.1], [-0.1, 0.1],
                    [0.0, 0.1], [0.094183, 0.099354], [-0.096023, 0.089253]]


@pytest.mark.parametrize("tails", [(8,), ()])
def test_the_tail_check_finds_the_lower_end_of_an_undiscounted_plan(osc, monkeypatch, tails):
    """Lemma 'Dynamic programming principle': IPOPT alone ends this plan at x_1(13) = -0.0071; the
    8-stage tail problem, solved from the plan's own tail, ends it at -0.0189, 1.9e-6 lower."""
    import finite_empc.continuous._nlp as nlp

    monkeypatch.setattr(nlp, "TAIL_LENGTHS", tails)
    seed = (np.array(_N14_SEED_STATES), np.array(_N14_SEED_INPUTS))
    plan = solve_ocp(osc, [-1.0, -0.117323], 14, "undiscounted", seeds=[seed])
    if tails:
        assert plan.value == pytest.approx(-3.360815087317, abs=1e-9)
        assert plan.states[13, 0] == pytest.approx(-0.0189, abs=1e-4)
    else:
        assert plan.value == pytest.approx(-3.360813194543, abs=1e-9)
        assert plan.states[13, 0] == pytest.approx(-0.0071, abs=1e-4)
    w = np.ones(14)
    r = nlp.solve_local(osc, np.array([-1.0, -0.117323]), 14, w, [("seed", seed, False)], 1e-12, 3000)
    assert r.value == pytest.approx(plan.value, abs=1e-12)
    assert r.tails == (2 if tails else 0)  # the tail solve, and the warm re-solve of the whole plan


def test_tail_lengths_are_below_the_horizon(monkeypatch):
    import finite_empc.continuous._nlp as nlp

    assert nlp.tail_lengths(9) == [8] and nlp.tail_lengths(8) == [] and nlp.tail_lengths(1) == []
    monkeypatch.setattr(nlp, "TAIL_LENGTHS", (2, 4, 8))
    assert nlp.tail_lengths(5) == [2, 4]
