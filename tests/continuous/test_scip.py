"""Tests of finite_empc.continuous._scip: SCIP as a plan finder for Example 'Harmonic oscillator'.

SCIP's claims are not tested as certificates (issue 13 shows they can be
wrong); what is tested is that the returned plan is a real plan (inside the
boxes, its ``simulated_value`` the numpy cost of its inputs) and, on tiny
horizons, as good as a brute-force grid search.
"""

import itertools
import sys

import numpy as np
import pytest

pytest.importorskip("pyscipopt")

from finite_empc.continuous import growth_model, oscillator_model  # noqa: E402
from finite_empc.continuous._nlp import weights  # noqa: E402
from finite_empc.continuous._scip import EPIGRAPHS, SETTINGS, ScipResult, scip_plan  # noqa: E402
from finite_empc.discount import as_discount  # noqa: E402

M = oscillator_model()


def w_of(discount, N):
    return weights(as_discount(discount), N)


def grid_inputs(points):
    """A grid of ``U`` with ``points`` values per component (its vertices included), shape (points^m, m)."""
    axes = [np.linspace(lo, hi, points) for lo, hi in zip(M.input_lo, M.input_hi)]
    return np.array(list(itertools.product(*axes)))


def brute_force(x0, N, w, points=21):
    """Least cost of a grid search over ``u_0..u_{N-1}`` on a grid of ``U``, with every ``x_k`` in ``X``."""
    U = grid_inputs(points)
    xs = np.array(x0, dtype=float)[None, :]
    cost = np.full(1, w[0] * M.stage_cost(np.array(x0, dtype=float), U[0]))
    for k in range(N):
        nxt = (xs[:, None, :] @ M.structure.A.T + (U @ M.structure.B.T)[None, :, :]).reshape(-1, 2)
        cost = np.repeat(cost, len(U))
        ok = M.state_violation(nxt) == 0
        xs, cost = nxt[ok], cost[ok]
        if k + 1 < N:
            cost = cost + w[k + 1] * M.stage_cost(xs, np.zeros((len(xs), 2)))
    return float(cost.min())


@pytest.mark.parametrize("bad, match", [
    (dict(horizon=0), "horizon"), (dict(horizon=1.5), "horizon"), (dict(w=[1.0, 1.0, 1.0]), "w"),
    (dict(w=[1.0, -0.5]), "w"), (dict(time_limit=0), "time_limit"), (dict(time_limit=-1.0), "time_limit"),
    (dict(settings="fast"), "settings"), (dict(seed=-1), "seed"), (dict(fix_first=[0.5, 0.0]), "fix_first"),
    (dict(fix_first=[0.0]), "fix_first"), (dict(x0=[2.0, 0.0]), "x0"), (dict(epigraph="none"), "epigraph"),
])
def test_bad_input(bad, match):
    args = dict(model=M, x0="x0^1", horizon=2, w=[1.0, 1.0])
    args.update(bad)
    model, x0, horizon, w = (args.pop(k) for k in ("model", "x0", "horizon", "w"))
    with pytest.raises(ValueError, match=match):
        scip_plan(model, x0, horizon, w, **args)


def test_model_without_structure():
    with pytest.raises(ValueError, match="model: .*structure"):
        scip_plan(growth_model(), [1.0], 2, [1.0, 1.0])


def test_missing_pyscipopt(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyscipopt", None)
    with pytest.raises(ImportError, match="pip install pyscipopt"):
        scip_plan(M, "x0^1", 1, [1.0])


@pytest.mark.parametrize("epigraph", EPIGRAPHS)
@pytest.mark.parametrize("name", ["x0^1", "x0^2"])
@pytest.mark.parametrize("N, discount", [(1, "undiscounted"), (2, "undiscounted"), (2, "linear")])
def test_brute_force(name, N, discount, epigraph):
    """On N = 1, 2 the optimum is at a vertex of U (cost linear in u_0 through the monotone cube)."""
    x0 = M.initial_states[name]
    w = w_of(discount, N)
    r = scip_plan(M, name, N, w, time_limit=5.0, epigraph=epigraph)
    assert isinstance(r, ScipResult) and r.settings == "default" and r.epigraph == epigraph
    assert r.inputs.shape == (N, 2) and r.states.shape == (N + 1, 2) and r.violation == 0.0
    assert np.all(M.input_violation(r.inputs) == 0) and np.all(M.state_violation(r.states) == 0)
    np.testing.assert_allclose(r.states, M.simulate(x0, r.inputs), rtol=0, atol=0)
    assert r.simulated_value == pytest.approx(float(np.dot(w, M.stage_cost(r.states[:N], r.inputs))), abs=1e-15)
    assert abs(r.simulated_value - brute_force(x0, N, w)) <= 1e-6


def test_not_worse_than_grid_n3():
    x0 = M.initial_states["x0^1"]
    w = w_of("undiscounted", 3)
    r = scip_plan(M, "x0^1", 3, w, time_limit=5.0)
    assert r.simulated_value <= brute_force(x0, 3, w, points=11) + 1e-6


@pytest.mark.parametrize("settings", SETTINGS)
def test_settings_and_fix_first(settings):
    w = w_of("undiscounted", 4)
    r = scip_plan(M, "x0^2", 4, w, time_limit=5.0, settings=settings, fix_first=[-0.1, 0.1])
    assert r.settings == settings and r.nodes >= 0 and r.time > 0
    assert r.inputs[0].tolist() == [-0.1, 0.1]
    assert r.claimed_bound <= r.claimed_value + 1e-9
    assert abs(r.claimed_value - r.simulated_value) <= 1e-5


def test_scip_error_is_reported_not_raised():
    """N = 25 from a state an undiscounted closed loop visits: SCIP 10 stops with "error in LP solver!" here."""
    x, N = (-9.720833297130471e-07, -0.8005692270251343), 25
    r = scip_plan(M, x, N, w_of("undiscounted", N), time_limit=5.0)
    assert r.status in ("optimal", "error", "timelimit")  # a loaded machine may reach the limit first
    if r.status == "error":
        assert r.claimed_bound == -np.inf and "LP" in r.message
    if r.inputs is not None:
        assert r.violation == 0.0 and np.isfinite(r.simulated_value)
