"""The continuous optimal control problems behind :mod:`finite_empc.continuous.refine` (private).

SLSQP (scipy, the ``refine`` extra) on the periodic problem of one orbit
period (:func:`_solve_cycle`) and the multiple-shooting form of the
horizon-``N`` problem of eq. (costfct) (:class:`_ContinuousOCP`); central
differences (:data:`FD_STEP`) for cost gradients and for the Jacobian of a
nonlinear ``f``; the exact constant Jacobian of linear dynamics. The model is
a :class:`finite_empc.grid.GridModel` (``f``, ``cost``, the boxes,
``admissible``, ``A``, ``B``). The seeds come from grid answers: a grid
orbit's period (:func:`_cycle_from`), the grid's optimal open loops
(:func:`_grid_plan`, :func:`_seeds`); the lowest local optimum wins, ties
within :data:`SEED_TIE` going to the earlier seed (:func:`_lowest`).
"""

from __future__ import annotations

import contextlib

import numpy as np

from ..arithmetic import Arithmetic
from ..dp import Solution
from ..grid import GriddedSystem, GridModel
from ..orbits import optimal_orbit

__all__ = ["FD_STEP", "VIOLATION_LIMIT", "SEED_TIE"]

#: Relative step of the central differences used for cost gradients (and for
#: the Jacobian of ``f`` when the model is not linear): ``eps**(1/3)``, so the
#: gradient error is about ``1e-11`` relative for smooth costs.
FD_STEP = float(np.finfo(float).eps ** (1 / 3))

#: A chosen open-loop solution may violate the constraints by at most this much.
VIOLATION_LIMIT = 1e-6
#: Two local optima whose costs differ by at most this (absolute) count as the
#: same when seeds are compared; the first seed (the grid's) wins such ties.
SEED_TIE = 1e-10
#: The number mode of the continuous results and the discount weights (float64, default tie tolerance).
_FLOAT = Arithmetic(exact=False)


def _check_gridded(system):
    """The ``system`` argument of the refinements: a GriddedSystem, else TypeError."""
    if not isinstance(system, GriddedSystem):
        raise TypeError(f"system: expected a GriddedSystem (from finite_empc.grid or finite_empc.models), "
                        f"got {type(system).__name__}")


def _minimize():
    try:
        from scipy.optimize import minimize
    except ImportError:  # pragma: no cover - scipy is installed in CI
        raise ImportError("the refinement needs scipy: pip install finite_empc[refine]") from None
    return minimize


def _one_blas_thread():
    """Context limiting BLAS to one thread during the local solves.

    SLSQP's subproblems are small dense solves; a multi-threaded OpenBLAS
    makes them slower, much slower when the other cores are busy
    (``benchmarks/bench_refine.py``: 1.7x idle, 5.2x with the second core
    busy). threadpoolctl (in the ``refine`` extra) sets the limit at run time;
    without it the solves run unchanged.
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl comes with the refine and test extras
        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


def _box_bounds(model: GridModel, n: int):
    """SLSQP bounds of ``z = (n states, n inputs)`` from the model's boxes, and the same as ``lo``, ``hi`` arrays."""
    lo = np.concatenate([np.tile(model.state_lo, n), np.tile(model.input_lo, n)]).astype(float)
    hi = np.concatenate([np.tile(model.state_hi, n), np.tile(model.input_hi, n)]).astype(float)
    return list(zip(lo, hi)), lo, hi


def _box_violation(v, lo, hi) -> float:
    return float(max(np.max(lo - v, initial=0.0), np.max(v - hi, initial=0.0)))


def _row_jacobian(fun, x, u):
    """Central-difference derivatives of a row-vectorised ``fun(x, u)`` with respect to each row's ``x`` and ``u``.

    ``fun`` maps ``(m, d), (m, d_u)`` to ``(m,)`` or ``(m, r)``; returns arrays of
    shape ``(m, r, d)`` and ``(m, r, d_u)``.
    """
    def diff(v, other, first):
        out = []
        for j in range(v.shape[1]):
            h = FD_STEP * np.maximum(1.0, np.abs(v[:, j]))
            hi, lo = v.copy(), v.copy()
            hi[:, j] += h
            lo[:, j] -= h
            fh = fun(hi, other) if first else fun(other, hi)
            fl = fun(lo, other) if first else fun(other, lo)
            d = (np.asarray(fh, float).reshape(len(v), -1) - np.asarray(fl, float).reshape(len(v), -1))
            out.append(d / (2 * h)[:, None])
        return np.stack(out, axis=2)

    return diff(x, u, True), diff(u, x, False)


def _solve_cycle(minimize, model: GridModel, x0, u0, ftol: float, maxiter: int):
    """The periodic problem of :func:`~finite_empc.continuous.refine.refine_orbit`, started at one period ``x0, u0``.

    Unknowns ``z = (x_0..x_{p-1}, u_0..u_{p-1})``; ``min (1/p) sum_k l(x_k, u_k)``
    subject to ``x_{(k+1) mod p} = f(x_k, u_k)`` and the boxes. Returns
    ``(x, u, mean cost, result, violation)``; the violation is infinite if
    ``admissible`` rejects a pair.
    """
    p, d = x0.shape
    du = u0.shape[1]
    f, cost = model.f, model.cost

    def split(z):
        return z[:p * d].reshape(p, d), z[p * d:].reshape(p, du)

    def objective(z):
        x, u = split(z)
        return float(np.mean(cost(x, u)))

    def dynamics(z):
        x, u = split(z)
        return (np.roll(x, -1, axis=0) - f(x, u)).ravel()

    bounds, lo, hi = _box_bounds(model, p)
    z0 = np.concatenate([x0.ravel(), np.clip(u0, model.input_lo, model.input_hi).ravel()])
    res = minimize(objective, z0, method="SLSQP", bounds=bounds, constraints=[{"type": "eq", "fun": dynamics}],
                   options=dict(ftol=ftol, maxiter=maxiter))
    x, u = split(res.x)
    viol = max(float(np.max(np.abs(dynamics(res.x)))) if p * d else 0.0, _box_violation(res.x, lo, hi))
    if model.admissible is not None and not np.all(model.admissible(x, u)):
        viol = np.inf
    return x, u, objective(res.x), res, viol


class _ContinuousOCP:
    """The horizon-``N`` problem of eq. (costfct) from a continuous state, multiple shooting.

    Unknowns ``z = (x_1..x_N, u_0..u_{N-1})``; equality constraints
    ``x_{k+1} = f(x_k, u_k)`` (``x_0`` fixed); bounds: the state and input boxes.
    """

    def __init__(self, model: GridModel, horizon: int, weights: np.ndarray):
        self.f, self.cost, self.admissible = model.f, model.cost, model.admissible
        self.N, self.w = horizon, weights
        self.d = model.state_dim
        self.du = model.input_dim
        self.linear = (model.A, model.B) if model.linear else None
        self.bounds, self.lo, self.hi = _box_bounds(model, horizon)
        self._J = None

    def split(self, z):
        N, d = self.N, self.d
        return z[:N * d].reshape(N, d), z[N * d:].reshape(N, self.du)

    def rows(self, x0, z):
        xs, us = self.split(z)
        return np.vstack([x0[None, :], xs[:-1]]), us, xs

    def objective(self, x0, z):
        xk, uk, _ = self.rows(x0, z)
        return float(np.dot(self.w, np.asarray(self.cost(xk, uk), float).reshape(self.N)))

    def gradient(self, x0, z):
        xk, uk, _ = self.rows(x0, z)
        gx, gu = _row_jacobian(self.cost, xk, uk)
        gx = gx[:, 0, :] * self.w[:, None]
        gu = gu[:, 0, :] * self.w[:, None]
        # row k holds x_k: x_0 is fixed (row 0 dropped), the unknown x_N enters no stage cost
        return np.concatenate([np.vstack([gx[1:], np.zeros((1, self.d))]).ravel(), gu.ravel()])

    def residual(self, x0, z):
        xk, uk, xs = self.rows(x0, z)
        return (xs - np.asarray(self.f(xk, uk), float).reshape(self.N, self.d)).ravel()

    def jacobian(self, x0, z):
        N, d, du = self.N, self.d, self.du
        xk, uk, _ = self.rows(x0, z)
        if self.linear is not None:
            fx, fu = np.broadcast_to(self.linear[0], (N, d, d)), np.broadcast_to(self.linear[1], (N, d, du))
        else:
            fx, fu = _row_jacobian(self.f, xk, uk)
        J = np.zeros((N * d, N * (d + du)))
        for k in range(N):
            J[k * d:(k + 1) * d, k * d:(k + 1) * d] = np.eye(d)
            if k:
                J[k * d:(k + 1) * d, (k - 1) * d:k * d] = -fx[k]
            J[k * d:(k + 1) * d, N * d + k * du:N * d + (k + 1) * du] = -fu[k]
        return J

    def violation(self, x0, z) -> float:
        """Largest violation of the dynamics and the boxes; infinite if ``admissible`` rejects a pair."""
        xk, uk, _ = self.rows(x0, z)
        if self.admissible is not None and not np.all(self.admissible(xk, uk)):
            return np.inf
        return max(float(np.max(np.abs(self.residual(x0, z)))), _box_violation(z, self.lo, self.hi))

    def local_solution(self, minimize, x0, name, z0, ftol, maxiter):
        """``(name, result, violation, value)``; ``value`` is infinite above :data:`VIOLATION_LIMIT`."""
        res = self.solve(minimize, x0, z0, ftol, maxiter)
        viol = self.violation(x0, res.x)
        return name, res, viol, (float(res.fun) if viol <= VIOLATION_LIMIT else np.inf)

    def solve(self, minimize, x0, z0, ftol, maxiter):
        z0 = np.clip(z0, self.lo, self.hi)
        if self.linear is not None:  # constant Jacobian: built once per problem
            if self._J is None:
                self._J = self.jacobian(x0, z0)
            J = self._J
            jac = lambda z: J  # noqa: E731
        else:
            jac = lambda z: self.jacobian(x0, z)  # noqa: E731
        return minimize(lambda z: self.objective(x0, z), z0, jac=lambda z: self.gradient(x0, z), method="SLSQP",
                        bounds=self.bounds, constraints=[dict(type="eq", fun=lambda z: self.residual(x0, z), jac=jac)],
                        options=dict(ftol=ftol, maxiter=maxiter))


# ------------------------------------------------------------------ seeds from grid answers
def _cycle_from(system: GriddedSystem, orbit):
    """``(x, u, mean cost)`` of one period of a grid orbit (default: the optimal one), inputs from the rule."""
    if orbit is None:
        orbit = optimal_orbit(system)
    states = list(getattr(orbit, "states", orbit))
    if len(states) >= 2 and states[0] == states[-1] and getattr(orbit, "period", len(states)) == len(states) - 1:
        states = states[:-1]
    idx = np.array([system.index(s) for s in states], dtype=np.intp)
    if len(idx) == 0:
        raise ValueError("orbit: expected at least one state")
    inputs = getattr(orbit, "inputs", None)
    if system.rule == "input grid" and inputs is None:
        raise ValueError("orbit: an input-grid system needs the orbit's inputs (an Orbit with .inputs)")
    x = system.points[idx]
    u = system.path_inputs(states + states[:1], None if inputs is None else list(inputs)[:len(idx)])
    return x, u, float(np.mean(system.model.cost(x, u)))


def _plan_vector(system: GriddedSystem, states, inputs=None) -> np.ndarray:
    """``z = (x_1..x_N, u_0..u_{N-1})`` of a grid state path (labels), inputs from the rule."""
    x = system.points[[system.index(s) for s in states[1:]]]
    return np.concatenate([x.ravel(), system.path_inputs(states, inputs).ravel()])


def _grid_plan(system: GriddedSystem, solution: Solution, i: int, n: int, N: int) -> np.ndarray:
    """The grid's optimal open loop of horizon ``n`` from state ``i``, cut or continued to ``N`` steps, as ``z``."""
    states, inputs = solution.open_loop(system.states[i], n)
    states, inputs = list(states), list(inputs)
    while len(inputs) < N:  # continue with the optimal open loop of the remaining length from the end state
        more_s, more_u = solution.open_loop(states[-1], min(N - len(inputs), solution.horizon))
        states += list(more_s[1:])
        inputs += list(more_u)
    return _plan_vector(system, states[:N + 1], inputs[:N])


def _weights(discount, N: int) -> np.ndarray:
    """The discount's weights ``w_N(0..N-1)`` as floats (``discount`` already normalised by ``as_discount``)."""
    return np.array([float(discount.weight(N, k, _FLOAT)) for k in range(N)])


def _seeds(system, solution, ocp, i, horizons, prev, apply) -> list:
    """``(name, z0)``: the grid's plans of ``horizons`` (the first is ``N``) from state index ``i``, duplicates
    dropped, then, if ``prev`` is given, the previous solution shifted by ``apply`` steps (last entries repeated)."""
    seeds = []
    for n in horizons:
        z0 = _grid_plan(system, solution, i, n, ocp.N)
        if not any(np.array_equal(z0, z) for _, z in seeds):
            seeds.append((f"grid horizon {n}", z0))
    if prev is not None:
        xs, us = (np.vstack([v[apply:], np.repeat(v[-1:], apply, axis=0)]) for v in ocp.split(prev))
        seeds.append(("shifted previous solution", np.concatenate([xs.ravel(), us.ravel()])))
    return seeds


def _lowest(results):
    """The result of least value; a later seed must beat an earlier one by more than :data:`SEED_TIE`."""
    best = results[0]
    for r in results[1:]:
        if r[3] < best[3] - SEED_TIE:
            best = r
    return best
