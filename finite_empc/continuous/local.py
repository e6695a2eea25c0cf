"""Local open-loop solves: the horizon-``N`` problem as a sparse NLP, exact derivatives, IPOPT.

For a :class:`~finite_empc.continuous.model.ContinuousModel`,
:func:`solve_ocp` solves the horizon-``N`` optimal control problem of eq.
(costfct)/(valuefct), ``min_u sum_{k<N} w_N(k) l(x_u(k, x0), u(k))`` subject
to ``x_u(k, x0) in X`` (``k = 1..N``), ``u(k) in U`` and ``admissible > 0``,
with the weights ``w_N`` of any discount :func:`finite_empc.dp.solve` accepts
(``beta_N`` of eq. (beta) for ``"linear"``). Its neighbours:
:func:`~finite_empc.continuous.periodic.optimal_periodic_orbit` (a best
``p``-periodic orbit) and :func:`~finite_empc.continuous.loop.closed_loop`
(the MPC closed loop, one :func:`solve_ocp` problem per MPC step).

The NLP is built once per ``(model, horizon)`` (the initial state and the
discount's weights are parameters, so one solver serves every step of a
closed loop and every discount) with CasADi from the model's one definition,
and solved by IPOPT with exact first and second derivatives (see
:mod:`finite_empc.continuous._nlp`). :func:`clear_cache` drops the cached solvers.

**A local answer.** IPOPT finds a local optimum from each seed; the lowest one
(by the cost of the *simulated* inputs) is returned and the result records
which seed won. Newton steps are drawn to the flat points of a cubic cost,
where a plan can be stationary without being a minimum (the oscillator's
``x_1(k) = 0``); from a plan with such a *flat stage* IPOPT is run again on
both sides of it, and a lower plan found there wins
(:data:`~finite_empc.continuous._nlp.FLAT_STAGE`). Nothing here is
certified globally; for Example 'Economic growth' the problem is convex
(see :func:`~finite_empc.continuous.examples.growth_model`), so there a
local optimum is the optimum.

**Polish.** IPOPT's iterate satisfies the dynamics only to its tolerance
``tol`` (the NLP's state box is shrunk by ``tol``, relative, to make room for
that). Every returned trajectory is therefore the numpy simulation of the returned
inputs from ``x0``: each input is clipped into ``U`` and, if the next state
leaves ``X``, moved by the least-norm correction that puts it back
(:meth:`~finite_empc.continuous.model.ContinuousModel.project_input`);
``max_violation`` reports what remains. An interior-point solution keeps
active bounds at about its barrier parameter from the bound (``~1e-11`` at
``tol = 1e-12``, costing ``~1e-11`` per active bound); inputs that close to a
bound of ``U`` are put on it when that lowers the cost, state bounds are not:
pass ``tol=1e-14`` for ``~1e-13``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._args import check_horizon
from ..discount import as_discount
from ._nlp import (
    CACHE,
    SEED_TIE,
    VIOLATION_LIMIT,
    check_model,
    check_solver,
    default_seed,
    initial_state,
    solve_local,
)
from ._nlp import weights as _weights
from .certify import DEFAULT_MAX_NODES, DEFAULT_TIME_LIMIT, TOL, solve_global
from .model import ContinuousModel

__all__ = ["Plan", "solve_ocp", "clear_cache", "SEED_TIE", "VIOLATION_LIMIT"]


def clear_cache(model: ContinuousModel | None = None) -> None:
    """Drop the cached CasADi functions and IPOPT solvers (of one model, or of all)."""
    if model is None:
        CACHE.clear()
    else:
        CACHE.pop(model, None)


@dataclass(frozen=True)
class Plan:
    """A local solution of the horizon-``N`` problem of eq. (costfct); see :func:`solve_ocp`.

    Attributes
    ----------
    value : float
        ``J_N^w(x0, u) = sum_{k<N} w_N(k) l(x_u(k, x0), u(k))`` of the returned
        inputs, on the numpy simulation ``states``.
    states, inputs : ndarray, shape (N + 1, n), (N, m)
        The simulated trajectory (``states[0] = x0``) and its inputs.
    max_violation : float
        Largest box / admissibility violation of the simulated trajectory (0 if none).
    solver, solver_status : str
        ``"ipopt"`` and IPOPT's return status of the winning seed.
    tolerance : float
        IPOPT's ``tol``.
    seed : int
        Index of the winning seed in the list solved (0 or 1 for the default seeds).
    horizon : int
    discount : str
        Name of the discount.
    projection : float
        Largest input change made by the polish (beyond clipping into ``U``).
    bound, gap : float or None
        ``solver="global"``: the lower bound proven by the certificate
        (rounded down) and ``value - bound`` (rounded up); None for local plans.
    certified : bool
        ``solver="global"``: the gap is within the requested tolerance
        (``gap <= max(gap_abs, gap_rel |value|)``). Always False for local plans.
    certificate : Certificate or None
        The proof (:func:`finite_empc.continuous.certificate.check_certificate`).
    found_by : str
        Which search found the plan (``"IPOPT"``, ``"LP relaxation"``,
        ``"LP relaxation + IPOPT"``).
    nodes : int
        Branch-and-bound nodes (``solver="global"``; 0 otherwise).
    """

    value: float
    states: np.ndarray = field(repr=False)
    inputs: np.ndarray = field(repr=False)
    max_violation: float
    solver: str
    solver_status: str
    tolerance: float
    seed: int
    horizon: int
    discount: str
    projection: float = 0.0
    bound: float | None = None
    gap: float | None = None
    certified: bool = False
    certificate: object = field(default=None, repr=False)
    found_by: str = "IPOPT"
    nodes: int = 0


def solve_ocp(model: ContinuousModel, x0, horizon: int, discount="linear", *, solver: str = "local", seeds=None,
              tol: float = 1e-12, max_iter: int = 3000, gap_abs: float = TOL, gap_rel: float = TOL,
              time_limit: float = DEFAULT_TIME_LIMIT, max_nodes: int = DEFAULT_MAX_NODES) -> Plan:
    """Solve the continuous horizon-``N`` problem locally (multiple shooting, IPOPT, exact derivatives).

    ``min_u J_N^w(x0, u) = sum_{k=0}^{N-1} w_N(k) l(x_u(k, x0), u(k))`` (eq.
    (costfct) with ``T = N``, eq. (valuefct)) subject to ``x_u(k, x0) in X``
    for ``k = 1..N``, ``u(k) in U`` and ``admissible(x_u(k), u(k)) >= 0``.
    Unknowns are ``x_1..x_N`` and ``u_0..u_{N-1}``; ``x0`` and the weights are
    parameters of an NLP built once per ``(model, N)`` and cached. Each seed
    is solved; the lowest simulated cost wins (:data:`SEED_TIE` ties go to
    the earlier seed).

    Parameters
    ----------
    model : ContinuousModel
    x0 : array_like, shape (n,), or str
        Initial state, in ``X``; or the name of one of ``model.initial_states``
        (e.g. ``"x0^1"``).
    horizon : int
        ``N >= 1``.
    discount : str, Discount or callable
        As for :func:`finite_empc.dp.solve` (default ``"linear"``: ``beta_N``).
    solver : str
        ``"local"`` (IPOPT: a local optimum) or ``"global"`` (a certified
        global optimum, :mod:`finite_empc.continuous.certify`; needs a model
        with a :class:`~finite_empc.continuous.structure.LinearCubic`
        structure, nonnegative weights and scipy).
    seeds : list, optional
        Initial guesses: input sequences of shape ``(N, m)``, ``(states,
        inputs)`` pairs (``N`` or ``N + 1`` states) or :class:`Plan` s. Default:
        zero inputs clipped into ``U`` and the centre of ``U`` (a default seed
        whose cost is undefined is skipped).
    tol : float
        IPOPT's ``tol`` and ``constr_viol_tol``.
    max_iter : int
        IPOPT's iteration limit per seed.
    gap_abs, gap_rel, time_limit, max_nodes : float, float, float, int
        ``solver="global"``: the plan is ``certified`` when its proven gap is
        at most ``max(gap_abs, gap_rel |value|)`` (default 1e-9 each); the
        search stops there, after ``time_limit`` seconds (default 60) or
        ``max_nodes`` nodes, and reports the gap it reached.

    Returns
    -------
    Plan

    Raises
    ------
    TypeError
        A model that is not a ContinuousModel, a non-int horizon.
    ValueError
        ``x0`` outside ``X`` (naming the point and the bound) or an unknown
        name, ``horizon < 1``, an unknown discount or solver, a malformed
        seed, or a seed whose cost is undefined (naming the seed and the step).
    InfeasibleError
        If no seed reaches a solution within :data:`VIOLATION_LIMIT` of the constraints.
    ImportError
        Without CasADi (``pip install 'finite_empc[refine]'``).

    Examples
    --------
    >>> from finite_empc.continuous.examples import growth_model
    >>> plan = solve_ocp(growth_model(), [1.0], 1)
    >>> plan.inputs.tolist(), plan.solver_status  # mu_1 drives x to the lower bound 0.1
    ([[0.1]], 'Solve_Succeeded')
    """
    check_model(model)
    check_solver(solver)
    N = check_horizon(horizon)
    d = as_discount(discount)
    x = initial_state(model, x0)
    if seeds is None:
        entries = [("default seed", s, True) for s in default_seed(model, N)]
    else:
        entries = [(f"seeds[{i}]", s, False) for i, s in enumerate(seeds)]
        if not entries:
            raise ValueError("seeds: expected at least one seed (or None for the default seed)")
    if solver == "global":
        if not (isinstance(max_nodes, int) and max_nodes >= 1):
            raise ValueError(f"max_nodes={max_nodes!r}: expected an int >= 1")
        inputs, states, value, bound, gap, certified, cert, found, projection, status = solve_global(
            model, x, N, d, entries, tol=tol, max_iter=max_iter, gap_abs=gap_abs, gap_rel=gap_rel,
            time_limit=time_limit, max_nodes=max_nodes)
        return Plan(value=value, states=states, inputs=inputs, max_violation=model.trajectory_violation(states, inputs),
                    solver="global", solver_status="certified" if certified else
                    ("gap above tolerance" if found.complete else "limit reached"),
                    tolerance=tol, seed=-1, horizon=N, discount=d.name, projection=projection, bound=bound, gap=gap,
                    certified=certified, certificate=cert, found_by=found.found_by, nodes=found.nodes)
    r = solve_local(model, x, N, _weights(d, N), entries, tol, max_iter)
    return Plan(value=r.value, states=r.states, inputs=r.inputs, max_violation=r.violation, solver="ipopt",
                solver_status=r.status, tolerance=tol, seed=r.seed, horizon=N, discount=d.name,
                projection=r.projection)
