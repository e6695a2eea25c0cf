"""The steady state of an MPC closed loop: the fixed point of the MPC map ``mu_N``.

For closed loops that converge to a steady state (Example 'Economic growth':
LDE-MPC and undiscounted MPC settle on ``xbar_N`` near the optimal steady
state ``x_s``), the long-run quantities of the closed loop are those of the
fixed point ``xbar_N = f(xbar_N, mu_N(xbar_N))``: ``J_av(x0, mu_N) =
l(xbar_N, mu_N(xbar_N))`` exactly, for every ``x0`` whose closed loop
converges to it. :func:`mpc_steady_state` computes ``xbar_N`` directly,
without simulating the (slow, for large ``N``) approach to it:

* the map ``x -> f(x, u_0)`` with ``u_0`` the first input of
  :func:`~finite_empc.continuous.local.solve_ocp` (IPOPT, exact derivatives)
  is iterated from ``x0``, each solve warm started with the shifted previous
  plan (the closed loop's own warm start);
* the iteration is Aitken-accelerated: each step is the secant step on
  ``g(x) = f(x, mu_N(x)) - x`` through the last two points, component-wise
  (for the points ``x, mu_N(x)`` this is Aitken's delta-squared step; using
  every solve, it converges with order ~1.6 per solve), and an estimate of
  the slope (``rate``, e.g. from a neighbouring horizon) accelerates the first
  step too; a step that leaves the state box or is more than 100 plain steps
  long is replaced by a plain MPC step (the safeguard);
* it stops when ``|mu_N(x) - x|_inf <= xtol`` and returns the plan solved from
  that ``x``, so ``residual`` is measured, not estimated.

A local answer, like every :func:`solve_ocp`: where the problem is convex (the
growth model) it is ``mu_N``; elsewhere it is the fixed point of the local
solver's map. No Newton polish of the first-order conditions is done here
(``benchmarks/bench_continuous.py`` has one for the growth model as an
independent check: it agrees to ~6e-14).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._args import check_horizon
from ..discount import as_discount
from ..errors import SteadyStateError
from ._nlp import check_model, initial_state
from .local import Plan, solve_ocp
from .model import ContinuousModel

__all__ = ["SteadyState", "SteadyStateError", "mpc_steady_state"]


@dataclass(frozen=True)
class SteadyState:
    """A fixed point ``xbar`` of the MPC map ``x -> f(x, mu_N(x))``; see :func:`mpc_steady_state`.

    Attributes
    ----------
    state : ndarray, shape (n,)
        ``xbar_N``.
    plan : Plan
        The horizon-``N`` plan solved from ``state`` (``plan.inputs[0] = mu_N(xbar)``).
    average_cost : float
        ``l(xbar, mu_N(xbar))`` (``model.stage_cost``): ``J_av`` of every closed loop converging to ``xbar``.
    solves : int
        :func:`solve_ocp` calls made.
    residual : float
        ``|f(xbar, mu_N(xbar)) - xbar|_inf`` of the returned plan.
    solver : str
        ``"ipopt"``.
    tolerance : float
        IPOPT's ``tol``.
    horizon : int
    discount : str
    xtol : float
        The residual asked for.
    rate : ndarray, shape (n,)
        The secant estimate of the diagonal of ``d f(x, mu_N(x)) / dx`` near ``xbar``
        (the closed loop's contraction rate): pass it as ``rate`` of a neighbouring horizon.
    """

    state: np.ndarray = field(repr=False)
    plan: Plan = field(repr=False)
    average_cost: float
    solves: int
    residual: float
    solver: str
    tolerance: float
    horizon: int
    discount: str
    xtol: float
    rate: np.ndarray = field(repr=False, default=None)


def _shifted(x, plan: Plan):
    """The shifted previous plan from ``x``: states ``x, x_2..x_N, x_N``, inputs ``u_1..u_{N-1}, u_{N-1}``."""
    return (np.vstack([x[None, :], plan.states[2:], plan.states[-1:]]),
            np.vstack([plan.inputs[1:], plan.inputs[-1:]]))


def mpc_steady_state(model: ContinuousModel, horizon: int, discount="linear", *, x0=None, tol: float = 1e-14,
                     xtol: float | None = None, seed=None, rate=None, max_steps: int = 60,
                     accelerate: bool = True, max_iter: int = 3000) -> SteadyState:
    """The closed-loop steady state ``xbar_N = f(xbar_N, mu_N(xbar_N))`` of MPC with horizon ``N``.

    Iterates the MPC map ``x -> f(x, mu_N(x))`` (one :func:`solve_ocp` per
    step, warm started with the shifted previous plan), Aitken/secant
    accelerated (``accelerate=True``), until ``|mu_N(x) - x|_inf
    <= xtol``. Meant for closed loops that converge to a steady state (for a
    periodic or chaotic closed loop there is no such fixed point, or it is
    unstable and the iteration does not find it: an error says so).

    Parameters
    ----------
    model : ContinuousModel
    horizon : int
        ``N >= 1``.
    discount : str, Discount or callable
        As for :func:`solve_ocp` (default ``"linear"``: LDE-MPC, ``beta_N``).
    x0 : array_like or str, optional
        Where the iteration starts (a point of ``X`` or a name of
        ``model.initial_states``); default the centre of ``X``. A nearby
        steady state (e.g. the one of a neighbouring horizon) saves solves.
    tol : float
        IPOPT's ``tol`` (default 1e-14).
    xtol : float, optional
        The fixed-point residual asked for; default ``2 * tol * max(1, |x0|_inf)``.
    seed : optional
        A seed of the first solve, as :func:`solve_ocp` takes it (e.g. constant
        inputs at ``x0``); later solves are warm started with the shifted plan.
        A warm start whose cost is undefined falls back to the default seed.
    max_steps : int
        Largest number of solves.
    rate : array_like, optional
        An estimate of the map's slope ``d f(x, mu_N(x)) / dx`` (diagonal), e.g.
        ``rate`` of a neighbouring horizon's :class:`SteadyState`: the first step
        is then ``x + (mu_N(x) - x) / (1 - rate)`` instead of a plain MPC step.
    accelerate : bool
        Secant (Aitken) acceleration (default); ``False`` iterates plainly (the closed loop itself).
    max_iter : int
        IPOPT's iteration limit per solve.

    Returns
    -------
    SteadyState

    Raises
    ------
    TypeError, ValueError
        As :func:`solve_ocp` (a bad model, horizon, discount or ``x0``), or ``max_steps < 2``.
    SteadyStateError
        If the residual is not reached within ``max_steps`` solves (names the last residual).

    Examples
    --------
    >>> from finite_empc.continuous.examples import growth_model
    >>> ss = mpc_steady_state(growth_model(), 10, x0=[2.0])
    >>> round(float(ss.state[0]), 6), ss.residual <= ss.xtol
    (1.887358, True)
    """
    check_model(model)
    N = check_horizon(horizon)
    d = as_discount(discount)
    if max_steps < 2:
        raise ValueError(f"max_steps={max_steps!r}: expected at least 2")
    if x0 is None:
        x = np.asarray(model.box_centre()[0], dtype=float)
    else:
        x = initial_state(model, x0)
    lo, hi = model.state_lo, model.state_hi
    if xtol is None:
        xtol = 2.0 * tol * max(1.0, float(np.max(np.abs(x))))
    solves = 0
    slope = np.zeros(model.state_dim) if rate is None else np.broadcast_to(np.asarray(rate, float), (model.state_dim,)).copy()
    residual = float("inf")

    def mu(x, plan):
        nonlocal solves
        seeds = [_shifted(x, plan)] if plan is not None else ([seed] if seed is not None else None)
        solves += 1
        try:
            p = solve_ocp(model, x, N, d, seeds=seeds, tol=tol, max_iter=max_iter)
        except ValueError as e:  # an undefined warm start (not infeasibility): the default seeds
            if seeds is None or type(e) is not ValueError:
                raise
            p = solve_ocp(model, x, N, d, tol=tol, max_iter=max_iter)
        return p.states[1].astype(float), p

    xk, pk = x, None
    xp = gp = None
    while solves < max_steps:
        x_next, p = mu(xk, pk)
        g = x_next - xk
        residual = float(np.max(np.abs(g)))
        if residual <= xtol:
            return SteadyState(state=xk.copy(), plan=p, average_cost=float(model.stage_cost(xk, p.inputs[0])),
                               solves=solves, residual=residual, solver="ipopt", tolerance=tol, horizon=N,
                               discount=d.name, xtol=xtol, rate=slope)
        if gp is not None:  # the secant through the last two points (Aitken's step when they are x, mu(x))
            dx, dg = xk - xp, g - gp
            ok = (dx != 0) & (dg != 0)
            slope = np.where(ok, 1.0 + dg / np.where(ok, dx, 1.0), slope)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = g / (1.0 - slope) if accelerate else g
        nxt = xk + step
        if not (np.all(np.isfinite(nxt)) and np.all((nxt > lo) & (nxt < hi))
                and np.all(np.abs(step) <= 100 * np.abs(g) + 1e-12)):
            nxt, slope = x_next, np.zeros_like(slope)  # the safeguard: a plain MPC step
        xp, gp, xk, pk = xk, g, nxt, p
    raise SteadyStateError(
        f"mpc_steady_state(N={N}, discount={d.name!r}): the MPC map did not settle within {max_steps} solves "
        f"(last |mu_N(x) - x| = {residual:.2e} > xtol = {xtol:.1e}); the closed loop may not converge to a "
        "steady state")

