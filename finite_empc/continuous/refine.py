"""Local continuous refinement of grid answers: orbits and MPC closed loops.

The grid (:mod:`finite_empc.grid`) solves a continuous problem exactly *on the
grid*: globally, but with a discretisation error. This module starts a local
nonlinear-programming solve (scipy's SLSQP, the ``refine`` extra) from the
grid's answer, so that the grid picks the basin and the local solve adds the
digits:

* :func:`refine_orbit`: the optimal periodic orbit of the continuous system
  (Definition 'optimal periodic orbit'; its mean cost is the continuous
  ``l*``), started at the grid's optimal orbit;
* :func:`refine_closed_loop`: the MPC closed loop of the continuous system
  (``mu_N^beta`` of eq. (MPC), undiscounted MPC, or p-step MPC ``nu_N``): at each
  step the continuous optimal control problem (eq. (costfct) with the
  constraints ``x_u(k, x) in X`` for ``k = 0..N`` and ``u(k) in U``) is solved
  locally, started at the grid's optimal open loop from the nearest grid
  state (and optionally at further seeds), and the best local solution's
  first input(s) are applied to the continuous state.

A local solve finds *a* local optimum; which one depends on the seed. The
grid seed is the global optimum of a nearby problem, which is what a
continuous solver warm-started from its previous solution lacks (see the
paper's remark on local optima in Example 'Harmonic oscillator'). Grid errors
can still make a different basin the continuous optimum when two basins are
close in cost; ``spread`` adds seeds from the grid's optimal open loops of
nearby horizons, ``shift`` the previous step's solution, and the lowest local
optimum is kept. Every result records the solver's failures and the largest
constraint violation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import _performance
from .._args import check_count, check_horizon, resolve_l_star
from ..discount import as_discount
from ..dp import Solution
from ..grid import GriddedSystem
from ..mpc._feedback import _resolve_solution
from ..orbits import optimal_orbit
from ._slsqp import (
    _FLOAT,
    FD_STEP,
    SEED_TIE,
    VIOLATION_LIMIT,
    _box_violation,
    _check_gridded,
    _ContinuousOCP,
    _cycle_from,
    _lowest,
    _minimize,
    _one_blas_thread,
    _plan_vector,
    _seeds,
    _solve_cycle,
    _weights,
)

__all__ = ["Refinement", "refine_orbit", "axis_points", "RefinedOpenLoop", "refine_open_loop", "RefinedClosedLoop",
           "refine_closed_loop", "FD_STEP", "SEED_TIE", "VIOLATION_LIMIT"]


@dataclass(frozen=True)
class Refinement:
    """A locally refined periodic orbit of the continuous system; see :func:`refine_orbit`.

    Attributes
    ----------
    states, inputs : ndarray, shape (p, d), (p, d_u)
        One period of the refined orbit (``x_{k+1} = f(x_k, u_k)``, cyclic).
    l_star : float
        Its mean stage cost: the continuous ``l*`` if the grid found the right basin.
    grid_mean_cost : float
        The starting grid orbit's mean cost ``l*_grid``.
    gap : float
        ``grid_mean_cost - l_star`` (>= 0 up to solver accuracy under the inner rule).
    period : int
    success : bool
        The solver's success flag.
    message : str
    max_violation : float
        Largest violation of the dynamics, box and ``admissible`` constraints.
    minimal_period : int
        Least ``q`` dividing ``period`` with ``states`` ``q``-periodic (to
        ``1e-6``): a grid orbit of two laps refines to one orbit of half the length.
    """

    states: np.ndarray = field(repr=False)
    inputs: np.ndarray = field(repr=False)
    l_star: float
    grid_mean_cost: float
    gap: float
    period: int
    success: bool
    message: str
    max_violation: float
    minimal_period: int


def refine_orbit(system: GriddedSystem, orbit=None, *, ftol: float = 1e-15, maxiter: int = 500) -> Refinement:
    """Refine a grid orbit into a periodic orbit of the continuous system (local, SLSQP).

    Unknowns are the ``p`` states and ``p`` inputs of one period; the problem
    is ``min (1/p) sum_k l(x_k, u_k)`` subject to ``x_{(k+1) mod p} = f(x_k, u_k)``,
    the state and input boxes and ``admissible(x_k, u_k)`` (used as a
    constraint only through the final violation check). Started at the grid's
    optimal orbit, the grid has found the global basin and the local solve adds
    the digits. Needs scipy (``pip install finite_empc[refine]``).

    Parameters
    ----------
    system : GriddedSystem
    orbit : Orbit or sequence of state labels, optional
        One period (an ``Orbit`` from :func:`finite_empc.orbits.optimal_orbit`,
        or labels ``x_0..x_{p-1}``). Default: the optimal grid orbit.
    ftol, maxiter : float, int
        SLSQP settings.

    Returns
    -------
    Refinement

    Raises
    ------
    ImportError
        If scipy is missing.
    ValueError
        An unknown state or an empty orbit.
    """
    minimize = _minimize()
    _check_gridded(system)
    x0, u0, grid_cost = _cycle_from(system, orbit)
    p = len(x0)
    with _one_blas_thread():
        x, u, mean, res, viol = _solve_cycle(minimize, system.model, x0, u0, ftol, maxiter)
    q = next(q for q in range(1, p + 1) if p % q == 0 and np.allclose(np.roll(x, -q, axis=0), x, rtol=0, atol=1e-6))
    return Refinement(states=x, inputs=u, l_star=mean, grid_mean_cost=grid_cost, gap=grid_cost - mean,
                      period=p, success=bool(res.success), message=str(res.message), max_violation=viol,
                      minimal_period=q)


def axis_points(refinement: Refinement) -> tuple:
    """Per axis, the sorted distinct coordinates of a refined orbit's states.

    Pass them as extra axis points (e.g. ``harmonic_oscillator(extra=...)``)
    to put that continuous orbit on the grid: its transitions then pass the
    inner rule up to the tolerance, and ``l*_grid`` equals its mean cost.
    """
    x = np.asarray(refinement.states, dtype=float)
    return tuple(np.unique(x[:, j]) for j in range(x.shape[1]))


@dataclass(frozen=True)
class RefinedClosedLoop:
    """An MPC closed loop of the continuous system; see :func:`refine_closed_loop`.

    A finite simulation (``steps`` steps), not an exact limit cycle: the
    accumulated cost is known for ``T <= steps`` only.

    Attributes
    ----------
    horizon, apply : int
        ``N`` and the number of inputs applied per solve (1, or ``p`` for p-step MPC).
    discount : str
        Name of the discount.
    states : ndarray, shape (steps + 1, d)
        Closed-loop states ``x(0) = x0, ..., x(steps)`` (continuous coordinates).
    inputs : ndarray, shape (steps, d_u)
        Applied inputs.
    costs : ndarray, shape (steps,)
        Stage costs ``l(x(t), u(t))``.
    l_star : float or None
        Reference ``l*`` for the transient performance.
    optimal_period : int or None
        ``p*`` of the reference orbit (None when ``l*`` was given as a number).
    solves, iterations : int
        Local solves run (one per seed and MPC step) and their SLSQP iterations.
    failures : tuple of (int, str)
        ``(t, message)`` where the chosen local solve did not report success
        (typically an iteration limit or a line search stopped at the optimum).
    reseeded : tuple of (int, str, float)
        ``(t, seed, gain)`` where a seed other than the grid's optimal open loop
        of horizon ``N`` gave the lowest local optimum, lower by ``gain``.
    max_violation : float
        Largest violation of the dynamics and box constraints over the chosen
        open-loop solutions and the closed-loop states.
    """

    horizon: int
    discount: str
    apply: int
    states: np.ndarray = field(repr=False)
    inputs: np.ndarray = field(repr=False)
    costs: np.ndarray = field(repr=False)
    l_star: float | None
    optimal_period: int | None
    solves: int
    iterations: int
    failures: tuple
    reseeded: tuple
    max_violation: float

    @property
    def steps(self) -> int:
        return len(self.inputs)

    def accumulated_cost(self, T: int) -> float:
        """``J_T(x0, mu) = sum_{t<T} l(x(t), u(t))`` for ``0 <= T <= steps``.

        Raises
        ------
        TypeError
            If ``T`` is not an int.
        ValueError
            If ``T`` is negative or beyond the simulated ``steps``.
        """
        T = check_count(T, "T")
        if T > self.steps:
            raise ValueError(f"T={T}: expected at most steps={self.steps} (a refined closed loop is a finite "
                             "simulation; pass a larger steps= to refine_closed_loop)")
        return _performance.accumulated_cost(_FLOAT, self.costs, 0, 0, T)

    def transient_cost(self, T: int) -> float:
        """``J_T(x0, mu) - T l*`` (Example 'Harmonic oscillator', point (iii))."""
        return self.accumulated_cost(T) - T * self._known_l_star()

    def transient_performance(self, T0: int = 25, p: int | None = None) -> float:
        """``J^tr = (1/p) sum_{T=T0}^{T0+p-1} (J_T - T l*)`` (needs ``steps >= T0 + p - 1``)."""
        return _performance.transient_performance(_FLOAT, self.accumulated_cost, self._known_l_star(), T0,
                                                  self._period(p))

    def final_average_cost(self, p: int | None = None) -> float:
        """Mean stage cost of the last ``p`` steps (default ``p*``): an estimate of ``J_inf^av``.

        Unlike :attr:`ClosedLoop.average_cost` this is not exact: a continuous
        closed loop need not become periodic in finitely many steps. Compare
        successive windows (``costs``) to see whether it has settled.
        """
        p = self._period(p)
        if p > self.steps:
            raise ValueError(f"p={p}: expected at most steps={self.steps}")
        return _performance.average_cost(_FLOAT, self.costs[-p:])

    def _known_l_star(self) -> float:
        if self.l_star is None:
            raise ValueError("l* is unknown for this closed loop; pass l_star= to refine_closed_loop")
        return self.l_star

    def _period(self, p) -> int:
        if p is None:
            if self.optimal_period is None:
                raise ValueError("p is unknown: pass p= or give refine_closed_loop a Refinement or Orbit as l_star")
            p = self.optimal_period
        return check_horizon(p, "p")

    def distance_to(self, states) -> np.ndarray:
        """Per closed-loop state, the Euclidean distance to the nearest of ``states`` (e.g. a refined orbit's)."""
        ref = np.asarray(getattr(states, "states", states), dtype=float)
        return np.sqrt(((self.states[:, None, :] - ref[None, :, :]) ** 2).sum(axis=2)).min(axis=1)


@dataclass(frozen=True)
class RefinedOpenLoop:
    """A local optimum of the continuous horizon-``N`` problem; see :func:`refine_open_loop`.

    Attributes
    ----------
    value : float
        ``J_N^w(x0, u)`` of the local optimum (eq. (costfct) with the discount's weights).
    seed_value : float
        The same cost of the seed (the grid plan moved to start at ``x0``, not
        necessarily feasible).
    states, inputs : ndarray, shape (N + 1, d), (N, d_u)
    success : bool
    message : str
    max_violation : float
    """

    value: float
    seed_value: float
    states: np.ndarray = field(repr=False)
    inputs: np.ndarray = field(repr=False)
    success: bool
    message: str
    max_violation: float


def refine_open_loop(system: GriddedSystem, x0, plan, *, discount="linear", inputs=None, ftol: float = 1e-13,
                     maxiter: int = 500) -> RefinedOpenLoop:
    """Solve the continuous horizon-``N`` problem locally from a grid plan (SLSQP).

    The problem is the one of :func:`refine_closed_loop` (``N = len(plan) - 1``),
    from the continuous state ``x0``, seeded with the grid state path ``plan``.
    Use it to compare basins: e.g. the grid's best plan that waits and its best
    plan that leaves.

    Parameters
    ----------
    system : GriddedSystem
    x0 : array_like, shape (d,)
    plan : sequence of state labels
        ``N + 1`` grid states (the first is replaced by ``x0``).
    discount : str or Discount
    inputs : sequence of input labels, optional
        Needed for input-grid systems (``N`` labels).
    ftol, maxiter : float, int
        SLSQP settings.

    Returns
    -------
    RefinedOpenLoop

    Raises
    ------
    TypeError, ValueError, ImportError
        As :func:`refine_closed_loop`; a plan of fewer than two states.
    """
    minimize = _minimize()
    _check_gridded(system)
    plan = list(plan)
    if len(plan) < 2:
        raise ValueError(f"plan: expected at least two states (horizon >= 1), got {len(plan)}")
    x = np.asarray(x0, dtype=float).ravel()
    if x.shape != (system.grid.dim,) or not np.all(np.isfinite(x)):
        raise ValueError(f"x0={x0!r}: expected {system.grid.dim} finite coordinates")
    N = len(plan) - 1
    ocp = _ContinuousOCP(system.model, N, _weights(as_discount(discount), N))
    z0 = np.clip(_plan_vector(system, plan, inputs), ocp.lo, ocp.hi)
    with _one_blas_thread():
        _, res, viol, _ = ocp.local_solution(minimize, x, "plan", z0, ftol, maxiter)
    xs, us = ocp.split(res.x)
    return RefinedOpenLoop(value=float(res.fun), seed_value=ocp.objective(x, z0), states=np.vstack([x[None], xs]),
                           inputs=us.copy(), success=bool(res.success), message=str(res.message), max_violation=viol)


def _reference(system, x0, l_star):
    """``(l*, p*)`` from a number, a Refinement, an Orbit, or the refined optimal orbit reachable from ``x0``."""
    if l_star is None:
        l_star = refine_orbit(system, optimal_orbit(system, reachable_from=system.locate(x0)))
    if isinstance(l_star, Refinement):  # its own period may be two laps: use the minimal one
        return float(l_star.l_star), int(l_star.minimal_period)
    l_star, p_star = resolve_l_star(system.arithmetic, l_star)  # an Orbit or a number, checked there
    return float(l_star), p_star


def refine_closed_loop(system: GriddedSystem, x0, *, horizon: int, steps: int, discount="linear", apply: int = 1,
                       solution: Solution | None = None, l_star=None, spread: int = 0, horizons=(),
                       spread_steps: int | None = None, shift: bool = False, ftol: float = 1e-13, maxiter: int = 500) -> RefinedClosedLoop:
    """The MPC closed loop of the continuous system, each step solved locally from grid seeds.

    At each MPC step ``t`` (every ``apply`` steps) from the continuous state
    ``x(t)``, the continuous problem ``min sum_{k<N} w_N(k) l(x_k, u_k)``
    subject to ``x_{k+1} = f(x_k, u_k)``, ``x_k`` in the state box
    (``k = 1..N``) and ``u_k`` in the input box (eq. (costfct) and the
    constraints of Section 'Setup'; ``w_N = beta_N`` for ``discount="linear"``,
    i.e. ``mu_N^beta`` of eq. (MPC)) is solved by SLSQP from each seed:

    * the grid's optimal open loop of horizon ``N`` from the grid state nearest
      to ``x(t)`` (:meth:`GriddedSystem.locate`; ``x_0 = x(t)`` is not moved to
      the grid, the solver absorbs the offset);
    * with ``spread = s > 0``, also the grid's optimal open loops of horizons
      ``N - s .. N + s`` (cut to ``N`` steps, or continued by the optimal open
      loop of the remaining length), and of the further ``horizons`` (e.g. the
      multiples of ``p*``), duplicates dropped; at every MPC step, or at the
      first ``spread_steps`` MPC steps only (where the closed loop picks its
      basin; each seed costs one more local solve);
    * with ``shift=True``, also the previous step's solution shifted by
      ``apply`` steps (its last input repeated): what a warm-started
      continuous MPC solver would use.

    The lowest local optimum wins (ties within :data:`SEED_TIE` go to the
    earlier seed); its first ``apply`` inputs are applied to the continuous
    dynamics. Cost gradients are central differences (:data:`FD_STEP`); the
    dynamics' Jacobian is exact for the inner rule (``A``, ``B``).

    Parameters
    ----------
    system : GriddedSystem
        A gridded system (its ``model`` holds ``f``, the cost and the boxes).
    x0 : array_like, shape (d,)
        Initial state (continuous coordinates; need not be a grid point).
    horizon : int
        ``N``.
    steps : int
        Closed-loop steps to simulate.
    discount : str or Discount
        Discount of the MPC cost (default ``"linear"``); p-step MPC ``nu_N`` is
        ``discount="undiscounted", apply=p``.
    apply : int
        Inputs applied per solve, ``1 <= apply <= horizon``.
    solution : Solution, optional
        The grid's DP solution for this discount (horizon at least ``N``, and
        at least ``N + spread`` for all ``spread`` seeds); solved if omitted.
    l_star : float, Refinement or Orbit, optional
        Reference ``l*`` (and ``p*``) for the transient performance; default:
        :func:`refine_orbit` of the optimal grid orbit reachable from ``x0``.
    spread : int
        Extra grid seeds from the horizons ``N +- spread`` (default 0);
        horizons above ``solution.horizon`` are skipped.
    horizons : iterable of int
        Further grid horizons whose optimal open loops seed the solves
        (default none); horizons above ``solution.horizon`` are skipped.
    spread_steps : int, optional
        Use the ``spread`` and ``horizons`` seeds at the first
        ``spread_steps`` MPC steps only (default: at every step).
    shift : bool
        Also seed with the shifted previous solution (default False).
    ftol, maxiter : float, int
        SLSQP settings per solve.

    Returns
    -------
    RefinedClosedLoop

    Raises
    ------
    ImportError
        If scipy is missing.
    TypeError
        If ``system`` is not a GriddedSystem or ``solution`` not a Solution.
    ValueError
        Bad ``horizon``, ``steps``, ``apply``, ``spread``, ``horizons``, ``x0`` or
        ``solution``; or if no seed gives a solution within
        :data:`VIOLATION_LIMIT` of the constraints (the message names the step
        and the state).

    Examples
    --------
    >>> from finite_empc.models import harmonic_oscillator, oscillator_initial_states
    >>> s = harmonic_oscillator(spacing=0.04, orbit_points=True)
    >>> cl = refine_closed_loop(s, oscillator_initial_states()["x0^1"], horizon=15, steps=30)
    >>> round(cl.transient_performance(25), 4)  # the paper's Fig. 'tp' value at N = 15: 1.4958
    1.4958
    """
    minimize = _minimize()
    _check_gridded(system)
    N = check_horizon(horizon)
    steps = check_horizon(steps, "steps")
    apply = check_horizon(apply, "apply")
    if apply > N:
        raise ValueError(f"apply={apply}: expected at most horizon={N}")
    spread = check_count(spread, "spread")
    if spread_steps is not None:
        spread_steps = check_count(spread_steps, "spread_steps")
    d = as_discount(discount)
    extra = sorted({check_horizon(n, "horizons item") for n in horizons})
    # without a given solution, solve far enough for every seed; a given one must reach N
    solution = _resolve_solution(system, N if solution is not None else max([N + spread] + extra), d, solution)
    x = np.asarray(x0, dtype=float).ravel()
    if x.shape != (system.grid.dim,) or not np.all(np.isfinite(x)):
        raise ValueError(f"x0={x0!r}: expected {system.grid.dim} finite coordinates")
    l_star, p_star = _reference(system, x, l_star)
    ocp = _ContinuousOCP(system.model, N, _weights(d, N))
    m = system.model
    spread_horizons = [n for n in sorted(set(range(max(1, N - spread), N + spread + 1)) | set(extra))
                       if n != N and n <= solution.horizon]
    states, inputs = [x.copy()], []
    solves = iterations = 0
    failures, reseeded = [], []
    worst = _box_violation(x, m.state_lo, m.state_hi)
    prev = None
    with _one_blas_thread():
        while len(inputs) < steps:
            t = len(inputs)
            wide = spread_steps is None or t // apply < spread_steps
            seeds = _seeds(system, solution, ocp, system.locate(x), [N] + (spread_horizons if wide else []),
                           prev if shift else None, apply)
            results = [ocp.local_solution(minimize, x, name, z0, ftol, maxiter) for name, z0 in seeds]
            solves += len(results)
            iterations += sum(int(r[1].nit) for r in results)
            name, res, viol, value = best = _lowest(results)
            if not np.isfinite(value):
                raise ValueError(f"step t={t}, state x={x.tolist()}: no seed gave a solution within {VIOLATION_LIMIT} of "
                                 f"the constraints (horizon {N}); the continuous problem may be infeasible there")
            if best is not results[0]:
                reseeded.append((t, name, float(results[0][3] - value)))
            if not res.success:
                failures.append((t, str(res.message)))
            worst = max(worst, viol)
            prev = res.x
            for u in ocp.split(res.x)[1][:min(apply, steps - t)]:
                u = np.clip(u, m.input_lo, m.input_hi)
                inputs.append(u)
                x = np.asarray(m.f(x[None, :], u[None, :]), float).reshape(-1)
                worst = max(worst, _box_violation(x, m.state_lo, m.state_hi))
                states.append(x.copy())
    X = np.array(states)
    U = np.array(inputs).reshape(len(inputs), m.input_dim)
    costs = np.asarray(m.cost(X[:-1], U), float).reshape(len(U))
    return RefinedClosedLoop(horizon=N, discount=d.name, apply=apply, states=X, inputs=U, costs=costs,
                             l_star=l_star, optimal_period=p_star, solves=solves, iterations=iterations,
                             failures=tuple(failures), reseeded=tuple(reseeded), max_violation=worst)
