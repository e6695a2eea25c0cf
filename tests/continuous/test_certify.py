"""Tests of the certified global solver: solve_ocp(solver="global"), the certificate and its exact checker."""

import dataclasses
import itertools
import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from finite_empc.continuous import closed_loop, optimal_periodic_orbit, oscillator_model, solve_ocp
from finite_empc.continuous._cuts import CutSet
from finite_empc.continuous._envelope import cut_is_valid, exact_cut
from finite_empc.continuous.certificate import Leaf, Split, check_certificate, plan_value, reach_hull
from finite_empc.continuous.examples import growth_model
from finite_empc.arithmetic import Arithmetic
from finite_empc.discount import as_discount
from finite_empc.errors import CertificateError, InfeasibleError


def weights(discount, N):
    d = as_discount(discount)
    return [d.weight(N, k, Arithmetic(exact=True)) for k in range(N)]


@pytest.fixture(scope="module")
def osc():
    return oscillator_model()


@pytest.fixture(scope="module")
def plan8(osc):
    return solve_ocp(osc, "x0^1", 8, "undiscounted", solver="global", time_limit=60)


# ------------------------------------------------------------------ envelope cuts
@given(st.floats(-1, 1), st.floats(0, 2), st.floats(0, 1))
@example(-5e-324, 1.0, 0.0)  # a subnormal lo: -lo/2 is no float, the secant starts just below lo
@example(-5e-324, 5e-324, 0.0)
@settings(max_examples=200, deadline=None)
def test_every_generated_cut_is_below_the_cube(lo, width, where):
    hi = min(1.0, lo + width)
    if hi <= lo:
        return
    L, H = Fraction(lo), Fraction(hi)
    cs = CutSet.for_node(np.array([lo]), np.array([hi]))  # the node's own cuts and a round's tangent at x
    cs.add_tangents(np.array([lo + (hi - lo) * where]), np.array([True]))
    for cut in cs.used(np.arange(len(cs)), np.array([0]))[0]:
        assert cut_is_valid(cut, L, H)
        a, b = exact_cut(cut)
        x = L + (H - L) * Fraction(where)  # exactly: the cut is below x^3 at a point of the interval
        assert a + b * x <= x ** 3


def test_invalid_cuts_are_rejected():
    lo, hi = Fraction(-1), Fraction(1)
    assert not cut_is_valid(("tangent", 0.25), lo, hi)  # x^3 - tangent < 0 for x < -2 t = -0.5
    assert cut_is_valid(("tangent", 0.5), lo, hi)
    assert not cut_is_valid(("secant", -1.0, 0.6), lo, hi)  # not tangent at -lo/2 = 0.5
    assert cut_is_valid(("secant", -1.0, 0.5), lo, hi)
    assert not cut_is_valid(("secant", -0.9, 0.45), lo, hi)  # must start at or below lo
    assert cut_is_valid(("secant", -1.0, 0.5), Fraction(-0.75), Fraction(0.875))  # valid on sub-intervals
    assert not cut_is_valid(("secant", -1.0, -0.75), Fraction(-1), Fraction(-0.5))  # beyond q: above the cube
    assert not cut_is_valid(("chord", -1.0, 0.5), lo, hi)


def test_reach_hull_contains_random_trajectories(osc):
    s = osc.structure
    x0 = osc.initial_states["x0^1"]
    hull = reach_hull(s.A, s.B, x0, osc.input_lo, osc.input_hi, 0, 6)
    rng = np.random.default_rng(1)
    for _ in range(50):
        u = rng.uniform(osc.input_lo, osc.input_hi, (6, 2))
        xs = osc.simulate(x0, u)
        for k, (a, b) in enumerate(hull, start=1):
            assert float(a) - 1e-12 <= xs[k, 0] <= float(b) + 1e-12


# ------------------------------------------------------------------ against brute force
def _brute_force(osc, x0, N, discount, points=13):
    """The least cost over a grid of each input's box (vectorised), with the box constraints on the states."""
    s = osc.structure
    w = np.array([float(v) for v in weights(discount, N)])
    grid = np.linspace(-0.1, 0.1, points)
    U = np.array(list(itertools.product(grid, repeat=2 * N))).reshape(-1, N, 2)
    x = np.tile(np.asarray(x0, dtype=float), (len(U), 1))
    cost, ok = np.zeros(len(U)), np.ones(len(U), dtype=bool)
    for k in range(N):
        cost += w[k] * x[:, 0] ** 3
        x = x @ s.A.T + U[:, k] @ s.B.T
        ok &= np.all(np.abs(x) <= 1, axis=1)
    return cost[ok].min()


@pytest.mark.parametrize("N, discount", [(1, "linear"), (2, "linear"), (2, "undiscounted"), (3, "linear")])
def test_tiny_problems_agree_with_brute_force(osc, N, discount):
    for x0 in ("x0^1", "x0^2", [0.3, -0.9]):
        plan = solve_ocp(osc, x0, N, discount, solver="global", time_limit=30)
        brute = _brute_force(osc, osc.initial_states[x0] if isinstance(x0, str) else x0, N, discount,
                             points=13 if N < 3 else 7)
        assert plan.certified and plan.gap <= 1e-9
        assert plan.bound <= brute + 1e-15  # the bound is below every plan, in particular the grid's best
        assert plan.value <= brute + 1e-12  # and the plan is at least as good as the brute force on its grid
        assert plan.bound <= plan.value


def test_certified_plan_and_checker(osc, plan8):
    assert plan8.certified and plan8.gap <= 1e-9 and plan8.solver == "global"
    assert plan8.max_violation == 0.0  # exactly feasible: checked in exact arithmetic
    s = osc.structure
    w = weights("undiscounted", 8)
    value, viol = plan_value(s, osc.initial_states["x0^1"], plan8.inputs, w,
                             (osc.state_lo, osc.state_hi, osc.input_lo, osc.input_hi))
    assert viol <= 0 and abs(float(value) - plan8.value) <= 1e-15
    bound = check_certificate(plan8.certificate)
    assert float(bound) >= plan8.bound and value - bound <= Fraction(1, 10 ** 9)
    local = solve_ocp(osc, "x0^1", 8, "undiscounted")  # IPOPT from the default seed: a worse local optimum
    assert plan8.value <= local.value + 1e-12 and plan8.bound <= local.value


def _tamper(cert, index, **changes):
    nodes = list(cert.nodes)
    nodes[index] = dataclasses.replace(nodes[index], **changes)
    return dataclasses.replace(cert, nodes=tuple(nodes))


def test_checker_gives_the_same_exact_bound_with_fractions(plan8, monkeypatch):
    """The check's rationals (gmpy2's mpq where installed) give the very same Fraction as Python's Fraction, and the
    same rejection of a tampered certificate."""
    from finite_empc.continuous import _envelope, certificate

    pytest.importorskip("gmpy2")
    lap = optimal_periodic_orbit(oscillator_model(), 4, solver="global")
    certs = [plan8.certificate, lap.certificate]
    fast = [check_certificate(c) for c in certs]
    bad = dataclasses.replace(plan8.certificate, bound=float(fast[0]) + 1e-6)
    with pytest.raises(CertificateError) as fast_error:
        check_certificate(bad)
    monkeypatch.setattr(certificate, "_Q", Fraction)
    monkeypatch.setattr(_envelope, "_Q", Fraction)
    slow = [check_certificate(c) for c in certs]
    assert all(type(b) is Fraction for b in fast + slow) and fast == slow
    with pytest.raises(CertificateError) as slow_error:
        check_certificate(bad)
    assert str(fast_error.value) == str(slow_error.value)


def test_checker_rejects_tampered_certificates(plan8):
    cert = plan8.certificate
    leaf_i = next(i for i, n in enumerate(cert.nodes) if isinstance(n, Leaf))
    split_i = next((i for i, n in enumerate(cert.nodes) if isinstance(n, Split)), None)
    leaf = cert.nodes[leaf_i]
    k = next(k for k in sorted(leaf.cuts) if leaf.cuts[k])
    bad_cuts = {**leaf.cuts, k: [("tangent", -0.9)] + list(leaf.cuts[k])[1:]}
    with pytest.raises(CertificateError, match="not below x"):
        check_certificate(_tamper(cert, leaf_i, cuts=bad_cuts))
    with pytest.raises(CertificateError, match="claimed bound"):
        check_certificate(dataclasses.replace(cert, bound=plan8.bound + 1e-6))
    with pytest.raises(CertificateError, match="reachable hull"):
        check_certificate(dataclasses.replace(cert, root_lo=(cert.root_lo[0] + 0.01,) + cert.root_lo[1:]))
    with pytest.raises(CertificateError, match="one finite multiplier per cut"):
        check_certificate(_tamper(cert, leaf_i, nu=np.asarray(leaf.nu)[:-1]))
    with pytest.raises(CertificateError, match="weights"):
        check_certificate(dataclasses.replace(cert, weights=(Fraction(-1),) + cert.weights[1:]))
    if split_i is not None:
        with pytest.raises(CertificateError, match="outside its interval"):
            check_certificate(_tamper(cert, split_i, point=5.0))
        with pytest.raises(CertificateError, match="missing or used twice|not below"):
            check_certificate(_tamper(cert, split_i, right=cert.nodes[split_i].left))
    # duals scaled up: still a valid inequality, but a weaker bound than claimed
    with pytest.raises(CertificateError, match="claimed bound"):
        check_certificate(_tamper(cert, leaf_i, lam=np.asarray(leaf.lam) * 3 + 1))


@given(st.floats(-1, 1), st.floats(-1, 1), st.integers(3, 6))
@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_certified_plan_never_worse_than_a_local_plan(x1, x2, N):
    osc = oscillator_model()
    try:
        local = solve_ocp(osc, [x1, x2], N, "linear")
    except InfeasibleError:  # e.g. from a corner of X: the global solver finds no plan either
        with pytest.raises(InfeasibleError):
            solve_ocp(osc, [x1, x2], N, "linear", solver="global", time_limit=30)
        return
    plan = solve_ocp(osc, [x1, x2], N, "linear", solver="global", time_limit=30,
                     seeds=[(local.states, local.inputs)])
    assert plan.bound <= local.value + 1e-12 and plan.value <= local.value + 1e-12
    if plan.certified:
        assert plan.gap <= max(1e-9, 1e-9 * abs(plan.value))


@pytest.mark.parametrize("call, exc, match", [
    (lambda m: solve_ocp(growth_model(), [1.0], 3, solver="global"), ValueError, "convex"),
    (lambda m: solve_ocp(m, "x0^1", 3, solver="global", time_limit=0), ValueError, "time_limit=0"),
    (lambda m: solve_ocp(m, "x0^1", 3, solver="global", max_nodes=0), ValueError, "max_nodes=0"),
    (lambda m: solve_ocp(m, "x0^1", 3, solver="global", gap_abs=-1), ValueError, "gap_abs=-1"),
    (lambda m: solve_ocp(m, "x0^1", 3, lambda N, k: k - 1, solver="global"), ValueError, "w_3"),
    (lambda m: solve_ocp(m, "x0^1", 3, solver="exact"), ValueError, "solver='exact'"),
])
def test_bad_input(osc, call, exc, match):
    with pytest.raises(exc, match=match):
        call(osc)


# ------------------------------------------------------------------ tie margins
def _tie_model():
    from finite_empc.continuous.model import ContinuousModel
    from finite_empc.continuous.structure import LinearCubic

    A, B = np.diag([0.5, 0.5]), np.eye(2)
    return ContinuousModel("tie", lambda x, u, ops: ops.mtimes(A, x) + ops.mtimes(B, u), lambda x, u, ops: x[0] ** 3,
                           [-1.0, -1.0], [1.0, 1.0], [-0.1, -0.1], [0.1, 0.1], structure=LinearCubic(A, B, 0, 1.0))


def test_planted_tie_is_found_and_a_clear_choice_is_determined():
    from finite_empc.continuous.certify import first_input_margin

    m = _tie_model()  # x_1(1) = 0.2 + u_1: u_1 = -0.1 is optimal, u_2 does not matter (a planted tie)
    plan = solve_ocp(m, [0.4, 0.3], 2, "undiscounted", solver="global")
    assert plan.certified and plan.inputs[0, 0] == -0.1
    tie = first_input_margin(m, [0.4, 0.3], 2, "undiscounted", plan.inputs[0], 1e-3, value=plan.value)
    assert tie.tie and not tie.certified and tie.margin <= 1e-9  # another first input (u_2 moved) is as good
    ref = [-0.1, 0.0]
    only_u1 = first_input_margin(_tie_model(), [0.4, 0.3], 2, "undiscounted", ref, 1e-3)
    sides = dict(only_u1.bounds)
    assert sides[(0, 1)] - only_u1.value >= 2.9e-5  # u_1 >= -0.099 costs 3 (0.1)^2 1e-3 more, proven
    assert only_u1.tie and not only_u1.certified  # the u_2 half-boxes still hold optimal plans


def test_first_input_cost_tells_a_tied_input_from_a_worse_one():
    """The plans that start with a fixed input: tied with the optimum (u_2 does not matter), or proven worse (u_1 5e-4
    above the optimal -0.1 costs 0.1005^3 - 0.1^3 = 1.5e-5 more); bad inputs are named."""
    from finite_empc.continuous.certify import first_input_cost

    m, x0 = _tie_model(), [0.4, 0.3]
    plan = solve_ocp(m, x0, 2, "undiscounted", solver="global")
    tied = first_input_cost(m, x0, 2, "undiscounted", [-0.1, 0.07], value=plan.value, warm=plan)
    assert tied.optimal and not tied.worse and tied.value <= plan.value + 1e-6
    assert tied.inputs[0].tolist() == [-0.1, 0.07] and tied.bound <= tied.value
    worse = first_input_cost(m, x0, 2, "undiscounted", [-0.0995, 0.0], value=plan.value)
    assert worse.worse and not worse.optimal and worse.bound >= plan.value + 1e-6
    assert worse.value == pytest.approx(0.4 ** 3 + 0.1005 ** 3, abs=1e-15)  # x_1(0)^3 + x_1(1)^3
    block = first_input_cost(m, x0, 2, "undiscounted", [[-0.1, 0.0], [0.05, -0.1]], value=plan.value)
    assert block.optimal  # the second input enters no stage cost of N = 2
    with pytest.raises(ValueError, match="first: expected shape"):
        first_input_cost(m, x0, 2, "undiscounted", [0.0], value=plan.value)
    with pytest.raises(ValueError, match=r"first=\[0.2, 0.0\]: expected inside U"):
        first_input_cost(m, x0, 2, "undiscounted", [0.2, 0.0], value=plan.value)


def _free_last_model():
    from finite_empc.continuous.model import ContinuousModel
    from finite_empc.continuous.structure import LinearCubic

    A, B = np.diag([0.5, 0.5]), np.array([[1.0], [0.0]])
    return ContinuousModel("free_last", lambda x, u, ops: ops.mtimes(A, x) + ops.mtimes(B, u),
                           lambda x, u, ops: x[0] ** 3, [-1.0, -1.0], [1.0, 1.0], [-0.1], [0.1],
                           structure=LinearCubic(A, B, 0, 1.0))


def test_the_margin_of_a_block_of_inputs_sees_ties_after_the_first():
    """p-step MPC applies a block of inputs: a tie in a later one of them (here the last input of an N = 2 plan, which
    no stage cost sees) leaves the step undetermined, though its first input is determined."""
    from dataclasses import replace

    from finite_empc.continuous.certificate import CertificateError, check_certificate
    from finite_empc.continuous.certify import first_input_margin

    m, x0 = _free_last_model(), [0.4, 0.3]
    plan = solve_ocp(m, x0, 2, "undiscounted", solver="global")
    assert plan.certified and plan.inputs[0, 0] == -0.1
    first = first_input_margin(m, x0, 2, "undiscounted", plan.inputs[0], 1e-3, value=plan.value)
    assert first.certified and first.margin >= 3e-5 and [k for k, _ in first.bounds] == [(0, 1)]
    block = first_input_margin(m, x0, 2, "undiscounted", plan.inputs[:2], 1e-3, value=plan.value)
    assert block.tie and not block.certified and abs(block.margin) <= 1e-12
    assert [k for k, _ in block.bounds] == [(0, 0, 1), (1, 0, 1), (1, 0, -1)]  # u_0 <= -0.101 misses U
    with pytest.raises(ValueError, match="reference: expected shape"):
        first_input_margin(m, x0, 2, "undiscounted", np.zeros((3, 1)), 1e-3, value=plan.value)
    pstep = closed_loop(m, x0, 2, "undiscounted", 4, apply=2, solver="global", check_ties=True)
    one = closed_loop(m, x0, 2, "undiscounted", 4, apply=1, solver="global", check_ties=True)
    assert pstep.undetermined == [0, 2] and one.undetermined == []
    # the certificate of a block search restricts u(0..K-1); a block longer than the horizon is rejected
    from finite_empc.continuous._bnb import search

    w = (1.0, 1.0)
    found = search(m, np.array(x0), np.array(w), w, incumbents=[], polish=None, tol_abs=1e-9, tol_rel=1e-9,
                   time_limit=10, max_nodes=1000, first=(np.array([[-0.1], [0.0]]), np.array([[0.1], [0.1]])))
    cert = found.certificate
    assert cert.first_lo.shape == (2, 1) and check_certificate(cert) == found.bound
    with pytest.raises(CertificateError, match="first_lo, first_hi"):
        check_certificate(replace(cert, first_lo=np.zeros((3, 1)), first_hi=np.zeros((3, 1))))


def test_oscillator_wait_at_n9_is_determined(osc):
    from finite_empc.continuous.certify import first_input_margin

    plan = solve_ocp(osc, "x0^1", 9, "undiscounted", solver="global")
    x1 = osc.initial_states["x0^1"]
    assert plan.certified and np.abs(plan.states[1] - x1).max() <= 1e-9  # the optimum waits at x0^1
    tm = first_input_margin(osc, "x0^1", 9, "undiscounted", plan.inputs[0], 1e-3, value=plan.value)
    # every plan that leaves (first input 1e-3 away) is worse, proven; a margin search proves its bound only as far
    # as it needs (above the cutoff, 2 tie tolerances), so the margin reported depends on the tree: 5.7e-4 to 7e-5
    assert tm.certified and not tm.tie and tm.margin >= 1e-5


def test_a_margin_search_isolates_its_best_plan_only_to_the_room_below_its_cutoff(osc):
    """A tie-margin search closes nodes at its cutoff (optimum + 2 tie tolerances), so its best plan needs isolating
    only to within the room between them, not to the gap tolerance 1e-9 (measured: 336 nodes before, 184 after)."""
    from finite_empc.continuous.certify import first_input_margin

    plan = solve_ocp(osc, "x0^1", 12, "undiscounted", solver="global")
    tm = first_input_margin(osc, "x0^1", 12, "undiscounted", plan.inputs[0], 1e-3, value=plan.value)
    assert tm.certified and tm.margin >= 1e-6 and tm.nodes <= 250


def test_node_lps_that_fail_fall_back_to_valid_leaves(osc, monkeypatch):
    """HiGHS once failed ("Not Set") on an elastic LP deep in a margin search at N = 27, which ended the run. Now a
    failed LP is retried on a fresh model, an elastic one with HiGHS's default tolerances, and a node whose LPs all
    fail becomes a leaf with the box's own bound (zero duals), split further: still a proof, never a crash."""
    import finite_empc.continuous._bnb as bnb
    import finite_empc.continuous._relaxation as rel

    exact = solve_ocp(osc, "x0^2", 9, "undiscounted", solver="global")
    orig, calls = rel.Relaxation.solve, {"n": 0, "elastic": 0, "fresh": 0, "box": 0}
    box = bnb._box_leaf

    def flaky(self, lo_k, hi_k, cuts, elastic=False, fresh=False, loose=False, start=None, added=None):
        calls["n"] += 1
        calls["elastic"] += elastic and loose
        calls["fresh"] += fresh
        res, *rest = orig(self, lo_k, hi_k, cuts, elastic, fresh, loose, start, added)
        # the tight elastic LPs, every third LP on the persistent model and every other fresh retry fail
        if (elastic and not loose) or (not elastic and (calls["n"] % 3 == 0 if not fresh else calls["n"] % 2 == 0)):
            return rel.Result(4, None, "forced failure"), None, None
        return (res, *rest)

    def counted(*args):
        calls["box"] += 1
        return box(*args)

    monkeypatch.setattr(rel.Relaxation, "solve", flaky)
    monkeypatch.setattr(bnb, "_box_leaf", counted)
    plan = solve_ocp(osc, "x0^2", 9, "undiscounted", solver="global")
    proven = check_certificate(plan.certificate)
    assert calls["elastic"] > 0 and calls["fresh"] > 0 and calls["box"] > 0  # every fallback was taken
    assert float(proven) <= plan.value and float(proven) <= exact.value + 1e-12
    assert plan.certified and abs(plan.value - exact.value) <= 2e-9


# ------------------------------------------------------------------ certified closed loops
def test_certified_closed_loop(osc):
    from finite_empc.continuous import closed_loop

    cl = closed_loop(osc, "x0^2", 4, "linear", steps=12, solver="global", check_ties=True, stop_periodic=1e-10)
    assert all(r.certified for r in cl.records) and cl.worst_gap <= 1e-9
    assert all(r.margin is not None for r in cl.records) and cl.undetermined == [r.step for r in cl.records
                                                                                 if not r.determined]
    assert cl.states.shape == (13, 2) and np.all(np.abs(cl.states) <= 1)  # every start inside X
    local = closed_loop(osc, "x0^2", 4, "linear", steps=1)
    assert cl.records[0].value <= local.records[0].value + 1e-12  # the certified first step is at least as good
    with pytest.raises(ValueError, match="check_ties"):
        closed_loop(osc, "x0^2", 4, steps=2, check_ties=True)


def test_a_certified_loop_s_node_limit_reaches_every_search(osc):
    from finite_empc.continuous import closed_loop

    # undiscounted N = 8 from x0^1 needs 69 nodes (docs/continuous.md): one node leaves the step open
    few = closed_loop(osc, "x0^1", 8, "undiscounted", steps=1, solver="global", check_ties=True, max_nodes=1)
    assert not few.records[0].certified and few.records[0].gap > 1e-9 and few.records[0].candidates == 1
    assert not few.records[0].determined  # the margin search got one node too
    enough = closed_loop(osc, "x0^1", 8, "undiscounted", steps=1, solver="global", check_ties=True)
    assert enough.records[0].certified and enough.records[0].determined
    for bad in (0, 2.5, True):
        with pytest.raises((ValueError, TypeError), match="max_nodes"):
            closed_loop(osc, "x0^1", 8, "undiscounted", steps=1, solver="global", max_nodes=bad)


#: A certified plan (undiscounted N = 14 closed loop, tie branch step 22) whose float states leave X by 5e-17:
#: 24 of its 28 inputs are on a bound of U, and four states on x_1 = -1.
_AT_BOUNDS_X = ["0x1.737fa7551247cp-1", "0x1.edf01a6a486a2p-2"]
_AT_BOUNDS_U = [("a", "a"), ("-0x1.79913280c47bdp-4", "a"), ("-0x1.cfb5a296b9cf9p-11", "a"), ("a", "a"), ("-a", "a"),
                ("-0x1.cfb5a296bc0f2p-11", "a"), ("a", "a"), ("-a", "a"), ("-0x1.cfb5a296ba3eap-11", "a"), ("a", "a"),
                ("-a", "a"), ("-a", "a"), ("-a", "a"), ("-a", "-a")]


def test_exact_plan_moves_inputs_on_bounds_inwards(osc):
    """The nudge may move an input off its bound of U (inwards): the exactly feasible plan is 1e-15 away, not an
    LP projection 2e-10 inside X (measured before: 1.5e-10 in the inputs, 2.2e-9 in the cost, which left that
    step's certified gap at 2.4e-9, above its tolerance)."""
    from finite_empc.continuous.certify import exact_plan

    a = "0x1.999999999999ap-4"  # 0.1, the bound of U
    x = np.array([float.fromhex(v) for v in _AT_BOUNDS_X])
    u = np.array([[float.fromhex(v.replace("a", a) if v in ("a", "-a") else v) for v in row] for row in _AT_BOUNDS_U])
    w = weights("undiscounted", 14)
    boxes = (osc.state_lo, osc.state_hi, osc.input_lo, osc.input_hi)
    value0, viol0 = plan_value(osc.structure, x, u, w, boxes)
    assert viol0 > 0  # the float plan itself is not exactly feasible
    inputs, value, projection = exact_plan(osc, x, u, w)
    assert 0 < projection <= 1e-14
    assert plan_value(osc.structure, x, inputs, w, boxes)[1] <= 0 and value == plan_value(
        osc.structure, x, inputs, w, boxes)[0]
    assert abs(float(value - value0)) <= 1e-13
    assert ((inputs >= osc.input_lo) & (inputs <= osc.input_hi)).all()


def test_infeasible_start_is_proven_infeasible(osc):
    with pytest.raises(InfeasibleError, match="proven infeasible"):
        solve_ocp(osc, [1.0, 1.0], 3, "linear", solver="global")


def test_scipy_fallback_gives_the_same_certified_value(osc, plan8, monkeypatch):
    monkeypatch.setattr("finite_empc.continuous._relaxation.node_lp", lambda *args: None)  # as without highspy
    plan = solve_ocp(osc, "x0^1", 8, "undiscounted", solver="global")
    assert plan.certified and abs(plan.value - plan8.value) <= 1e-9 and plan.bound <= plan8.value


# ------------------------------------------------------------------ certified periodic orbits
def test_certified_periodic_orbits_match_the_paper(osc):
    from finite_empc.continuous import optimal_periodic_orbit
    from finite_empc.models import OSCILLATOR_REFINED_ORBIT

    paper = {1: -0.000871, 2: -0.001742, 3: -0.002177, 6: -0.205616}  # Fig. 'optimal_period_length'
    for p, value in paper.items():
        seeds = [OSCILLATOR_REFINED_ORBIT] if p == 6 else None
        o = optimal_periodic_orbit(osc, p, solver="global", seeds=seeds)
        assert o.certified and o.gap <= 1e-9 and o.bound <= o.l_star
        assert abs(o.l_star - value) <= 1e-6 and o.minimal_period == p and o.max_violation <= 1e-9
        assert float(check_certificate(o.certificate)) >= o.bound
    cert = o.certificate
    assert cert.periodic and len(cert.root_lo) == 6
    with pytest.raises(CertificateError, match="reachable hull"):  # a lap's states are free in X: [-1, 1]
        check_certificate(dataclasses.replace(cert, root_hi=(0.9,) + cert.root_hi[1:]))


@pytest.mark.parametrize("fix", [True, False])
def test_a_lap_with_its_phase_fixed_gives_the_same_certified_value(osc, monkeypatch, fix):
    """Certificate.phase_fixed: the bound over the laps whose x_1(0) is least is one on l^p (every orbit has
    such a phase); the search with the phase rows proves the same l^p in fewer nodes."""
    import finite_empc.continuous._relaxation as rel
    from finite_empc.continuous import optimal_periodic_orbit

    monkeypatch.setattr(rel, "PHASE_FIX", fix)
    o = optimal_periodic_orbit(osc, 5, solver="global")
    assert o.certified and o.gap <= 1e-9
    assert o.l_star == pytest.approx(-0.0215435296, abs=1e-9)  # REPORT.md, Fig. 'optimal_period_length'
    cert = o.certificate
    assert cert.phase_fixed is fix
    leaves = [i for i, n in enumerate(cert.nodes) if isinstance(n, Leaf)]
    assert all((cert.nodes[i].sigma is not None) is fix for i in leaves)
    if not fix:
        return
    # the phase rows carry part of the proof: without their multipliers the bound drops
    weak = dataclasses.replace(cert, nodes=tuple(dataclasses.replace(n, sigma=None) if isinstance(n, Leaf) else n
                                                 for n in cert.nodes), bound=-math.inf)
    assert check_certificate(weak) < check_certificate(cert) - 1e-6
    i = max(leaves, key=lambda i: -float(np.min(cert.nodes[i].sigma)))  # the leaf leaning most on them
    with pytest.raises(CertificateError, match="not phase_fixed"):
        check_certificate(dataclasses.replace(cert, phase_fixed=False))
    with pytest.raises(CertificateError, match="one finite multiplier per phase row"):
        check_certificate(_tamper(cert, i, sigma=np.asarray(cert.nodes[i].sigma)[:-1]))
    with pytest.raises(CertificateError, match="periodic orbit only"):
        check_certificate(dataclasses.replace(cert, periodic=False))


def test_tie_branches_are_followed(osc):
    from finite_empc.continuous import closed_loop

    cl = closed_loop(osc, "x0^1", 4, "linear", 31, solver="global", check_ties=True, stop_periodic=1e-10,
                     l_star=-0.2056156787, follow_ties=1)
    assert cl.undetermined and len(cl.branches) == 1  # LDE N = 4 has near-ties: one is followed
    branch = cl.branches[0]
    t = cl.undetermined[0]
    np.testing.assert_array_equal(branch.states[:t + 1], cl.states[:t + 1])  # the same loop up to the tie ...
    assert np.abs(branch.inputs[t] - cl.inputs[t]).max() >= 1e-3 - 1e-12  # ... then the other first input
    lo, hi = cl.transient_range(25, 6)
    assert lo <= cl.transient_performance(25, 6) <= hi and lo <= branch.transient_performance(25, 6) <= hi


def test_a_tie_branch_that_cannot_be_followed_leaves_the_tree_incomplete(monkeypatch):
    """A branch whose state admits no exactly feasible plan (measured once, 6e-17 outside X) is counted as
    unfollowed: the loop itself stands, its tie tree is not complete."""
    import finite_empc.continuous.loop as loop
    from finite_empc.errors import InfeasibleError

    def fail(*args, **kwargs):
        raise InfeasibleError("no exactly feasible plan")

    m, x0 = _free_last_model(), [0.4, 0.3]
    full = closed_loop(m, x0, 2, "undiscounted", 4, apply=2, solver="global", check_ties=True, follow_ties=4)
    assert full.branches and full.tie_tree_complete
    monkeypatch.setattr(loop, "_branch", fail)
    cut = closed_loop(m, x0, 2, "undiscounted", 4, apply=2, solver="global", check_ties=True, follow_ties=4)
    assert not cut.branches and not cut.tie_tree_complete and cut.unfollowed == len(cut.undetermined) == 2
    np.testing.assert_array_equal(cut.states, full.states)


def test_a_near_tie_plan_on_the_box_edge_is_followed_from_an_exact_plan(osc):
    """p*-step MPC at N = 7 from x0^1 (the paper run's settings): its near-tie plans ride x_1 = -1, where the optimal
    orbit touches X. Applied as the search found them, one branch reached a state 6e-17 outside what X allows one
    step later, and the tie tree stayed incomplete (sessions 13-16); the margin's alternative is now made exactly
    feasible first (as the optimum's plan is), and the whole tree is followed."""
    from finite_empc.continuous import closed_loop
    from finite_empc.continuous.certificate import plan_value
    from finite_empc.continuous.certify import first_input_margin

    cl = closed_loop(osc, "x0^1", 7, "undiscounted", 36, apply=6, solver="global", check_ties=True, tie_distance=1e-3,
                     tie_tolerance=1e-6, stop_periodic=1e-10, l_star=-0.2056156787, shift=True, follow_ties=128)
    assert cl.undetermined == [12, 18, 24] and cl.tie_tree_complete and len(cl.branches) == 4
    values = sorted({round(b.transient_performance(25, 6), 6) for b in (cl, *cl.branches)})
    assert values == [1.50231, 1.502835, 1.50299, 1.503444]  # the paper's 1.503916 is 3.1e-4 (relative) from the last
    t = cl.undetermined[1]
    tm = first_input_margin(osc, cl.states[t], 7, "undiscounted", cl.inputs[t:t + 6], 1e-3)
    boxes = (osc.state_lo, osc.state_hi, osc.input_lo, osc.input_hi)
    assert tm.tie and plan_value(osc.structure, cl.states[t], tm.alternative, [1] * 7, boxes)[1] == 0  # undiscounted


def test_the_tie_tree_forks_again_until_complete(osc):
    """LDE N = 4 from x0^1: the near-tie branches have near-ties of their own; a budget of 32 follows them all."""
    from finite_empc.continuous import closed_loop

    kw = dict(solver="global", check_ties=True, stop_periodic=1e-10, l_star=-0.2056156787)
    small = closed_loop(osc, "x0^1", 4, "linear", 36, follow_ties=2, **kw)
    full = closed_loop(osc, "x0^1", 4, "linear", 36, follow_ties=32, **kw)
    assert len(small.branches) == 2 and small.unfollowed > 0 and not small.tie_tree_complete
    assert full.tie_tree_complete and full.unfollowed == 0 and len(full.branches) > 2
    np.testing.assert_array_equal(full.states, small.states)  # the MPC's own loop is the same
    lo, hi = full.transient_range(25, 6)
    slo, shi = small.transient_range(25, 6)
    assert lo <= slo <= shi <= hi
    for b in full.branches:  # every branch is a whole loop from x0 that leaves the main one at a near-tie
        assert len(b.states) == len(full.states) and np.array_equal(b.states[0], full.states[0])
        assert all(r.certified for r in b.records)
    # the paper's J^tr at N = 4 (5.6305, staying at x0^1) is outside the complete range
    assert hi < 5.6


def test_a_tie_inside_the_repeated_cycle_forks_at_every_lap(osc, monkeypatch):
    """A loop stopped once periodic repeats its cycle without solving: a near-tie in it recurs at every lap."""
    import finite_empc.continuous.loop as loop

    x1 = np.array(osc.initial_states["x0^1"])
    real = loop._solve

    def tie_at_x1(model, x, *args):
        plan, extra = real(model, x, *args)
        if np.abs(x - x1).max() < 1e-12:  # x0^1: pretend a near-tie with the input (0, 0)
            extra.update(determined=False, alternative=np.zeros((1, 2)))
        return plan, extra

    monkeypatch.setattr(loop, "_solve", tie_at_x1)
    cl = loop.closed_loop(osc, "x0^1", 2, "linear", 5, solver="global", check_ties=True, stop_periodic=1e-10,
                          l_star=-0.2056156787, follow_ties=64)
    assert cl.periodic_from == 1 and len(cl.records) == 1  # N = 2 stays at x0^1: solved once, then repeated
    first_moves = sorted({int(np.flatnonzero(np.abs(b.inputs - cl.inputs).max(axis=1) > 0)[0]) for b in cl.branches})
    assert first_moves == [0, 1, 2, 3, 4]  # a branch leaves at every lap, not only at the one solved step
    assert cl.tie_tree_complete


def test_a_proof_just_above_the_tolerance_is_searched_again(osc, monkeypatch):
    """The first proof comes out 3e-9 weaker than it is (as dual tolerances and the projection of the plan
    into X can make it): the certified solve searches once more with a quarter of the tolerance and the
    plan is certified. If every proof is that weak, it gives up after one retry, not certified."""
    import finite_empc.continuous._bnb as bnb

    calls = []
    real = bnb.leaf_bounds

    def weak(always):
        def check(cert, *warm):
            calls.append(1)
            proven, bounds = real(cert, *warm)
            return (proven - Fraction(3, 10 ** 9) if always or len(calls) == 1 else proven), bounds
        return check

    monkeypatch.setattr(bnb, "leaf_bounds", weak(False))
    plan = solve_ocp(osc, "x0^1", 4, "linear", solver="global")
    assert len(calls) == 2 and plan.certified and plan.gap <= 1e-9
    calls.clear()
    monkeypatch.setattr(bnb, "leaf_bounds", weak(True))
    plan = solve_ocp(osc, "x0^1", 4, "linear", solver="global")
    assert len(calls) == 2 and not plan.certified and 3e-9 <= plan.gap < 4e-9


def test_a_warm_margin_search_reuses_the_optimum_tree_and_proves_the_same(osc):
    """A tie-margin search warm-started from the optimum's tree (``warm``) solves only the leaves below its cutoff
    again; its certificate, checked from scratch, proves at least what it claims, and it decides the step as the
    cold search does: determined at N = 9 (waiting at x0^1), a near-tie on the planted tie."""
    from finite_empc.continuous.certify import first_input_margin

    plan = solve_ocp(osc, "x0^1", 9, "undiscounted", solver="global")
    cold = first_input_margin(osc, "x0^1", 9, "undiscounted", plan.inputs[0], 1e-3, value=plan.value)
    warm = first_input_margin(osc, "x0^1", 9, "undiscounted", plan.inputs[0], 1e-3, value=plan.value, warm=plan)
    assert cold.certified and warm.certified and not warm.tie
    assert 2e-6 - 1e-12 <= warm.margin <= cold.margin and warm.nodes < cold.nodes / 5
    m = _tie_model()
    tied = solve_ocp(m, [0.4, 0.3], 2, "undiscounted", solver="global")
    tie = first_input_margin(m, [0.4, 0.3], 2, "undiscounted", tied.inputs[0], 1e-3, value=tied.value, warm=tied)
    assert tie.tie and not tie.certified and tie.margin <= 1e-9


def test_a_warm_search_certificate_holds_on_its_own_and_reuse_is_refused_where_unsound(osc):
    from dataclasses import replace

    from finite_empc.continuous._bnb import search
    from finite_empc.continuous.certificate import CertificateError, check_certificate, leaf_bounds
    from finite_empc.continuous.certify import solve_global
    from finite_empc.continuous._nlp import default_seed
    from finite_empc.discount import as_discount

    d, x0, N = as_discount("undiscounted"), osc.initial_states["x0^1"], 8
    entries = [("default", s, True) for s in default_seed(osc, N)]
    opt = solve_global(osc, x0, N, d, entries, tol=1e-12, max_iter=3000)
    found, value = opt[7], opt[2]
    w = np.ones(N)
    lo, hi = osc.input_lo.copy(), osc.input_hi.copy()
    lo[0] = opt[0][0][0] + 1e-3
    kw = dict(incumbents=[], polish=None, tol_abs=1e-9, tol_rel=1e-9, time_limit=60, max_nodes=10_000,
              first=(lo, hi), cutoff=value + 2e-6, stop_below=value + 1e-6)
    warm = search(osc, x0, w, tuple(w), warm=found, **kw)
    cold = search(osc, x0, w, tuple(w), **kw)
    assert warm.complete and cold.complete and warm.nodes < cold.nodes
    assert check_certificate(warm.certificate) >= warm.bound >= Fraction(value) + Fraction(2, 10 ** 6) - Fraction(1, 10**12)
    # the same leaves on the unrestricted problem are not taken over for a certificate whose first box is larger
    both = leaf_bounds(found.certificate, warm.certificate, warm.leaf_bounds)
    assert both[0] == check_certificate(found.certificate)
    # a leaf replaced (tampered) is checked again, not taken over
    old = found.certificate.nodes
    i = next(i for i, n in enumerate(warm.certificate.nodes) if isinstance(n, Leaf) and n is old[i])  # taken over
    leaf = warm.certificate.nodes[i]
    nodes = list(warm.certificate.nodes)
    nodes[i] = replace(leaf, lam=np.asarray(leaf.lam) * 3 + 1)
    bad = replace(warm.certificate, nodes=tuple(nodes))
    with pytest.raises(CertificateError, match="claimed bound"):
        leaf_bounds(bad, found.certificate, found.leaf_bounds)
