"""Tests of finite_empc.continuous.model, _ops and examples: one model, two backends, the paper's formulas."""

import math
import sys

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from finite_empc.continuous import _ops
from finite_empc.continuous._ops import CASADI_OPS, NUMPY_OPS
from finite_empc.continuous.examples import growth_model, oscillator_model
from finite_empc.continuous.model import ContinuousModel
from finite_empc.models import GROWTH_STEADY_STATE, economic_growth, oscillator_initial_states, oscillator_matrices


def casadi_eval(model, x, u):
    """``(f, l, admissible)`` at one point, from the model's CasADi expressions."""
    xs, us = ca.SX.sym("x", model.state_dim), ca.SX.sym("u", model.input_dim)
    outs = [model.f(xs, us, CASADI_OPS), model.cost(xs, us, CASADI_OPS)]
    if model.admissible is not None:
        outs.append(model.admissible(xs, us, CASADI_OPS))
    vals = ca.Function("F", [xs, us], outs)(x, u)
    return [np.array(v, dtype=float).ravel() for v in vals]


def shift_model(**kw):
    return ContinuousModel("shift", lambda x, u, ops: ops.vertcat(u[0]),
                           lambda x, u, ops: (x[0] - 0.3) ** 2 + u[0] ** 2,
                           **{**dict(state_lo=[0.0], state_hi=[1.0], input_lo=[0.0], input_hi=[1.0]), **kw})


# ------------------------------------------------------------------ two backends, same numbers
@pytest.mark.parametrize("make", [oscillator_model, growth_model])
def test_numpy_and_casadi_backends_agree_at_random_points(make):
    m = make()
    rng = np.random.default_rng(1)
    X = rng.uniform(m.state_lo, m.state_hi, (40, m.state_dim))
    U = rng.uniform(m.input_lo, m.input_hi, (40, m.input_dim))
    if m.admissible is not None:  # keep the growth cost defined: u below 5 x^0.34
        U = np.minimum(U, 0.9 * 5 * X ** 0.34)
    F, L, A = m.step(X, U), m.stage_cost(X, U), m.admissibility(X, U)
    assert F.shape == X.shape and L.shape == (40,)
    for i in range(len(X)):
        vals = casadi_eval(m, X[i], U[i])
        np.testing.assert_allclose(vals[0], F[i], rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(vals[1], L[i], rtol=1e-14, atol=1e-15)
        if A is not None:
            np.testing.assert_allclose(vals[2], A[i], rtol=1e-14, atol=1e-15)
        # one point at a time gives the same numbers as the vectorised call
        np.testing.assert_allclose(m.step(X[i], U[i]), F[i], rtol=0, atol=1e-15)
        assert m.stage_cost(X[i], U[i]) == pytest.approx(L[i], rel=1e-15, abs=1e-16)


@settings(max_examples=30)
@given(st.floats(0.1, 10.0), st.floats(0.01, 0.99))
def test_growth_backends_agree_hypothesis(x, frac):
    m = growth_model()
    u = max(0.1, frac * 5 * x ** 0.34)
    _, l, a = casadi_eval(m, [x], [u])
    assert l[0] == pytest.approx(m.stage_cost([x], [u]), rel=1e-14)
    assert a[0] == pytest.approx(m.admissibility([x], [u]), rel=1e-14, abs=1e-14 * 5 * x ** 0.34)


def test_oscillator_matches_models_formulas():
    m = oscillator_model()
    A, B = oscillator_matrices()
    rng = np.random.default_rng(2)
    X, U = rng.uniform(-1, 1, (10, 2)), rng.uniform(-0.1, 0.1, (10, 2))
    np.testing.assert_allclose(m.step(X, U), X @ A.T + U @ B.T, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(m.stage_cost(X, U), X[:, 0] ** 3)
    for key, x in oscillator_initial_states().items():
        np.testing.assert_array_equal(m.initial_states[key], x)
    assert m.state_hi.tolist() == [1.0, 1.0] and m.input_lo.tolist() == [-0.1, -0.1]
    m2 = oscillator_model(w0=1.0, h=0.5, x_max=2.0, u_max=0.3)
    A2, B2 = oscillator_matrices(1.0, 0.5)
    np.testing.assert_allclose(m2.step([0.5, -0.2], [0.1, 0.3]), A2 @ [0.5, -0.2] + B2 @ [0.1, 0.3], atol=1e-15)


def test_growth_matches_gridded_model():
    m = growth_model()
    g = economic_growth(first_step=1e-2, ratio=1.5).model
    for name in ("state_lo", "state_hi", "input_lo", "input_hi"):
        np.testing.assert_array_equal(getattr(m, name), getattr(g, name))
    X, U = np.array([[0.5], [2.0], [9.0]]), np.array([[0.3], [2.2], [5.0]])
    np.testing.assert_allclose(m.stage_cost(X, U), g.cost(X, U), rtol=1e-15)
    np.testing.assert_array_equal(m.admissibility(X, U) > 0, g.admissible(X, U))
    # the optimal steady state: l(x, x) is least at x_s
    xs = GROWTH_STEADY_STATE
    assert m.stage_cost([xs], [xs]) < min(m.stage_cost([xs * (1 + e)], [xs * (1 + e)]) for e in (-1e-4, 1e-4))


# ------------------------------------------------------------------ the model object
def test_shapes_and_broadcasting():
    m = oscillator_model()
    assert m.step([0.1, 0.2], [0.0, 0.0]).shape == (2,)
    assert m.step(np.zeros((5, 2)), [0.0, 0.1]).shape == (5, 2)
    assert m.stage_cost(np.zeros((3, 2)), np.zeros((3, 2))).shape == (3,)
    assert isinstance(m.stage_cost([0.5, 0.0], [0.0, 0.0]), float)
    assert m.admissibility([0.0, 0.0], [0.0, 0.0]) is None
    with pytest.raises(ValueError, match="expected shape"):
        m.step([0.1], [0.0, 0.0])
    with pytest.raises(ValueError, match="3 points but u has 2"):
        m.step(np.zeros((3, 2)), np.zeros((2, 2)))
    states = m.simulate([0.1, 0.0], np.zeros((6, 2)))
    np.testing.assert_allclose(states[-1], [0.1, 0.0], atol=1e-15)  # the free oscillation has period 6
    assert repr(m) == "ContinuousModel('oscillator', state_dim=2, input_dim=2)"
    assert hash(m) != hash(oscillator_model()) or m is not oscillator_model()  # identity semantics
    assert m != oscillator_model()


def test_check_point_names_point_and_bound():
    m = oscillator_model()
    np.testing.assert_array_equal(m.check_point((0.5, -1.0)), [0.5, -1.0])
    with pytest.raises(ValueError, match=r"x0=\[1\.5, 0\.0\].*x\[0\] = 1\.5 > state_hi\[0\] = 1\.0"):
        m.check_point([1.5, 0.0])
    with pytest.raises(ValueError, match=r"x\[1\] = -2\.0 < state_lo\[1\] = -1\.0"):
        m.check_point([0.0, -2.0])
    with pytest.raises(ValueError, match="expected 2 coordinates"):
        m.check_point([0.0])
    with pytest.raises(ValueError, match="finite"):
        m.check_point([np.nan, 0.0])
    m.check_point([1.0 + 1e-13, 0.0], tol=1e-12)


@pytest.mark.parametrize("kw, match", [
    (dict(state_lo=[1.0], state_hi=[0.0]), r"state_lo\[0\] = 1\.0 > state_hi\[0\] = 0\.0"),
    (dict(input_lo=[0.0, 0.0]), "input_lo has 2 components but input_hi has 1"),
    (dict(state_hi=[np.inf]), "finite"),
    (dict(state_lo=[]), "at least one"),
    (dict(initial_states={"a": [2.0]}), "initial state 'a'"),
])
def test_bad_boxes_raise(kw, match):
    with pytest.raises(ValueError, match=match):
        shift_model(**kw)


def test_bad_callables_raise():
    with pytest.raises(TypeError, match="f: expected a callable"):
        ContinuousModel("x", 1.0, lambda x, u, ops: x[0], [0], [1], [0], [1])
    with pytest.raises(TypeError, match="admissible"):
        ContinuousModel("x", lambda x, u, ops: u, lambda x, u, ops: x[0], [0], [1], [0], [1], admissible=3)


def test_trajectory_violation():
    m = growth_model()
    assert m.trajectory_violation([[1.0], [0.5]], [[0.5]]) == 0.0
    assert m.trajectory_violation([[9.0], [10.5]], [[10.5]]) == pytest.approx(0.5)  # 5 * 9^0.34 > 10.5
    assert m.trajectory_violation([[1.0], [6.0]], [[6.0]]) == pytest.approx(1.0)  # 5 * 1^0.34 - 6 = -1


def test_project_input_pushes_the_next_state_inside():
    m = oscillator_model()
    A, B = oscillator_matrices()
    x = np.array([-1.0, -0.5])
    u = np.array([0.1, 0.0])
    u[1] = (-1.0 - 1e-9 - (A @ x)[1] - B[1, 0] * u[0]) / B[1, 1]  # lands 1e-9 below x_2 = -1
    assert m.input_violation(u)[0] == 0 and m.state_violation(m.step(x, u))[0] == pytest.approx(1e-9, rel=1e-5)
    u2, y, change, viol = m.project_input(x, u)
    assert viol == 0.0 and m.state_violation(y)[0] == 0.0
    assert 0 < change < 1e-8 and y[1] >= -1.0
    np.testing.assert_array_equal(y, m.step(x, u2))
    # a corner where no input in U can help: the violation is reported, not hidden
    u_max = np.array([0.1, 0.1])
    y_max = m.step(x, u_max)
    x_bad = x - np.linalg.solve(A, np.array([0.0, y_max[1] + 1.0 + 1e-9]))  # f(x_bad, u_max)_2 = -1 - 1e-9
    _, _, _, viol = m.project_input(x_bad, u_max)
    assert viol == pytest.approx(1e-9, rel=1e-3)


def test_rollout_clips_into_the_input_box():
    m = growth_model()
    states, inputs, change, viol = m.rollout([1.0], [[20.0], [0.0]])
    assert inputs.ravel().tolist() == [10.0, 0.1] and states.ravel().tolist() == [1.0, 10.0, 0.1]
    assert change == 0.0 and viol == 0.0


# ------------------------------------------------------------------ backends
def test_ops_namespaces():
    assert NUMPY_OPS.name == "numpy" and CASADI_OPS.name == "casadi" and repr(CASADI_OPS) == "CASADI_OPS"
    np.testing.assert_array_equal(NUMPY_OPS.vertcat(np.ones(3), 2.0), [[1, 1, 1], [2, 2, 2]])
    assert NUMPY_OPS.mtimes(np.eye(2), np.array([1.0, 2.0])).tolist() == [1.0, 2.0]
    for name in ("log", "exp", "cos", "sin", "sqrt", "fabs", "power", "mtimes", "vertcat"):
        assert callable(getattr(NUMPY_OPS, name)) and callable(getattr(CASADI_OPS, name))
    assert float(CASADI_OPS.power(ca.DM(2.0), 0.5)) == pytest.approx(math.sqrt(2))


def test_missing_casadi_gives_install_hint(monkeypatch):
    monkeypatch.setitem(sys.modules, "casadi", None)
    with pytest.raises(ImportError, match=r"pip install 'finite_empc\[refine\]'"):
        _ops.require_casadi()
