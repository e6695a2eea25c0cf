"""Locally optimal periodic orbits of a continuous model (IPOPT, exact derivatives).

:func:`optimal_periodic_orbit` solves, for a fixed period ``p``, the problem of
Definition 'Optimal periodic orbit' (eq. (ellstar) for that ``p``):
``min (1/p) sum_{k<p} l(x_k, u_k)`` subject to ``x_{(k+1) mod p} = f(x_k, u_k)``,
the boxes and ``admissible >= 0``. One lap ``x_0..x_{p-1}``, ``u_0..u_{p-1}`` is
the unknown of a cached NLP (:mod:`finite_empc.continuous._nlp`); the lowest
local optimum over the seeds wins. Its mean cost is the continuous ``l*`` when
the seed lies in the global basin: seed it with a grid's optimal orbit (e.g.
:func:`finite_empc.orbits.optimal_orbit` of a gridded model). The result is
a :class:`PeriodicOrbit`; pass it as ``l_star=`` to
:func:`~finite_empc.continuous.loop.closed_loop` for ``l*`` and ``p*``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from .._args import check_horizon
from ..errors import InfeasibleError
from ..orbits import optimal_orbit
from ._bnb import search
from ._nlp import SEED_TIE, VIOLATION_LIMIT, check_model, check_solver, flat_escape, flat_stages, ipopt, nlp
from ._seeds import check_grid, orbit_lap
from .certify import DEFAULT_MAX_NODES, check_limits, round_down, round_up
from .model import ContinuousModel
from .structure import require_structure

__all__ = ["PeriodicOrbit", "optimal_periodic_orbit", "default_laps"]


@dataclass(frozen=True)
class PeriodicOrbit:
    """A locally optimal ``p``-periodic orbit (Definition 'Optimal periodic orbit'); see :func:`optimal_periodic_orbit`.

    Attributes
    ----------
    l_star : float
        Its mean cost ``l^p(Pi) = (1/p) sum_k l(Pi(k))`` (the continuous ``l*``
        if this is the optimal orbit).
    states, inputs : ndarray, shape (p, n), (p, m)
        One lap (``x_{(k+1) mod p} = f(x_k, u_k)`` up to ``max_violation``).
    period : int
    minimal_period : int
        Least ``q`` dividing ``p`` with the lap ``q``-periodic (to ``1e-7``).
    max_violation : float
        Largest periodicity defect ``|x_{(k+1) mod p} - f(x_k, u_k)|``, box or admissibility violation.
    solver, solver_status, tolerance, seed
        As in :class:`~finite_empc.continuous.local.Plan`.
    bound, gap, certified, certificate, nodes
        ``solver="global"``: the lower bound on ``l^p`` proven by the
        certificate (:class:`~finite_empc.continuous.certificate.Certificate`
        with ``periodic=True``, rounded down), ``l_star - bound`` (rounded up;
        ``l_star`` is the mean cost of a lap periodic to ``max_violation``, not
        an exact orbit), whether the gap is within tolerance, the proof and the
        branch-and-bound nodes. None / False / 0 for local orbits.
    """

    l_star: float
    states: np.ndarray = field(repr=False)
    inputs: np.ndarray = field(repr=False)
    period: int
    minimal_period: int
    max_violation: float
    solver: str
    solver_status: str
    tolerance: float
    seed: int
    bound: float | None = None
    gap: float | None = None
    certified: bool = False
    certificate: object = field(default=None, repr=False)
    nodes: int = 0


def default_laps(model, p: int, count: int = 8) -> list:
    """The default seeds of :func:`optimal_periodic_orbit`: the box centre as a steady state and ``count``
    random laps (states and inputs uniform in their boxes, a fixed random seed, so reproducible)."""
    n, m = model.state_dim, model.input_dim
    xc, _ = model.box_centre()
    rng = np.random.default_rng(0)
    laps = [(np.tile(xc, (p, 1)), np.tile(model.clip_input(np.zeros(m)), (p, 1)))]
    return laps + [(rng.uniform(model.state_lo, model.state_hi, (p, n)),
                    rng.uniform(model.input_lo, model.input_hi, (p, m))) for _ in range(count)]


def _orbit_seeds(model, p, seeds):
    n, m = model.state_dim, model.input_dim
    if seeds is None:
        seeds = default_laps(model, p)
        quiet = True
    else:
        quiet = False
    out = []
    for i, s in enumerate(seeds):
        s = (s.states, s.inputs) if hasattr(s, "states") and hasattr(s, "inputs") else s
        states, inputs = (s if isinstance(s, tuple) and len(s) == 2 else (s, None))
        states = np.asarray(states, dtype=float)
        inputs = np.tile(model.clip_input(np.zeros(m)), (p, 1)) if inputs is None else np.asarray(inputs, dtype=float)
        if states.size != p * n or inputs.size != p * m:
            raise ValueError(f"seeds[{i}]: expected a lap of {p} states of dimension {n} and {p} inputs of "
                             f"dimension {m}, got shapes {states.shape} and {inputs.shape}")
        states, inputs = states.reshape(p, n), model.clip_input(inputs.reshape(p, m))
        with np.errstate(all="ignore"):
            c = model.stage_cost(states, inputs)
        if not np.all(np.isfinite(c)):
            if quiet:
                continue
            k = int(np.flatnonzero(~np.isfinite(c))[0])
            raise ValueError(f"seeds[{i}]: the cost is undefined at k={k} "
                             f"(x={states[k].tolist()}, u={inputs[k].tolist()})")
        out.append((i, states, inputs))
    return out


def optimal_periodic_orbit(model: ContinuousModel, period: int, *, solver: str = "local", seeds=None, grid=None,
                           orbit=None, tol: float = 1e-12, max_iter: int = 3000, gap_abs: float = 1e-9,
                           gap_rel: float = 1e-9, time_limit: float = 60.0,
                           max_nodes: int = DEFAULT_MAX_NODES) -> PeriodicOrbit:
    """A locally optimal ``p``-periodic orbit of the continuous system (IPOPT from each seed).

    ``min (1/p) sum_{k<p} l(x_k, u_k)`` subject to ``x_{(k+1) mod p} = f(x_k,
    u_k)``, ``x_k in X``, ``u_k in U``, ``admissible >= 0`` (Definition
    'Optimal periodic orbit', eq. (ellstar) for fixed ``p``). The lowest local
    optimum over the seeds wins. A local answer: seed it with a grid's optimal
    orbit (e.g. :func:`finite_empc.orbits.optimal_orbit` of a gridded model)
    to start in the global basin.

    Parameters
    ----------
    model : ContinuousModel
    period : int
        ``p >= 1``.
    solver : str
        ``"local"`` (IPOPT) or ``"global"``: the best lap found (IPOPT from
        the seeds and from the LP relaxations' laps) with a lower bound on
        ``l^p(Pi^p)`` proven in exact arithmetic by the branch and bound of
        :mod:`finite_empc.continuous.certify` (a model with a
        :class:`~finite_empc.continuous.structure.LinearCubic` structure).
    seeds : list, optional
        Laps: ``(states, inputs)`` pairs of shapes ``(p, n)``, ``(p, m)``,
        states alone (inputs start at zero clipped into ``U``), or objects with
        ``.states`` and ``.inputs``. Default: the box centre as a steady state
        and eight random laps (fixed random seed); with ``grid``, the grid's orbit.
    grid : GriddedSystem, optional
        A grid of ``model`` (checked): its optimal orbit
        (:func:`finite_empc.orbits.optimal_orbit`), or ``orbit``, repeated to
        ``period`` steps, is the first seed (before ``seeds``).
    orbit : Orbit or sequence of state labels, optional
        With ``grid``: the grid orbit to start from (one lap; ``period`` must be
        a multiple of its length).
    tol, max_iter : float, int
        IPOPT settings.
    gap_abs, gap_rel, time_limit, max_nodes
        ``solver="global"``: as in :func:`~finite_empc.continuous.local.solve_ocp`.

    Returns
    -------
    PeriodicOrbit

    Raises
    ------
    TypeError, ValueError
        A bad model, period, solver or seed (a seed whose cost is undefined names the seed and step).
    InfeasibleError
        If no seed gives a lap within :data:`VIOLATION_LIMIT` of the constraints.

    Examples
    --------
    >>> from finite_empc.continuous.examples import oscillator_model
    >>> from finite_empc.models import OSCILLATOR_REFINED_ORBIT
    >>> orbit = optimal_periodic_orbit(oscillator_model(), 6, seeds=[OSCILLATOR_REFINED_ORBIT])
    >>> round(orbit.l_star, 7), orbit.minimal_period  # the paper: -0.2056157, p* = 6
    (-0.2056157, 6)

    From a grid's optimal orbit:

    >>> from finite_empc.models import harmonic_oscillator
    >>> grid = harmonic_oscillator(spacing=0.1, orbit_points=False)
    >>> round(optimal_periodic_orbit(oscillator_model(), 6, grid=grid).l_star, 7)
    -0.2056157
    """
    check_model(model)
    check_solver(solver)
    p = check_horizon(period, "period")
    if solver == "global":
        local = optimal_periodic_orbit(model, p, seeds=seeds, grid=grid, orbit=orbit, tol=tol, max_iter=max_iter)
        return _certified_orbit(model, p, local, tol, max_iter, gap_abs, gap_rel, time_limit, max_nodes)
    n, m = model.state_dim, model.input_dim
    if grid is not None:
        check_grid(model, grid)
        if orbit is None:
            orbit = optimal_orbit(grid)
        seeds = [orbit_lap(grid, orbit, p)] + list(seeds or [])
    elif orbit is not None:
        raise ValueError("orbit: a grid orbit needs its grid (pass grid=)")
    problem, bounds = nlp(model, p, True, tol, max_iter)

    def lap(z, status):
        """``(mean, xs, us, violation, status)`` of an IPOPT answer; the mean is infinite if infeasible."""
        xs = np.clip(z[:p * n].reshape(p, n), model.state_lo, model.state_hi)
        us = model.clip_input(z[p * n:].reshape(p, m))
        defect = float(np.max(np.abs(np.roll(xs, -1, axis=0) - model.step(xs, us))))
        viol = max(defect, model.trajectory_violation(xs, us))
        with np.errstate(all="ignore"):
            mean = float(np.mean(model.stage_cost(xs, us)))
        return (mean if np.isfinite(mean) and viol <= VIOLATION_LIMIT else np.inf), xs, us, viol, status

    best, statuses = None, []
    for i, states, inputs in _orbit_seeds(model, p, seeds):
        # the unknowns are vec(X), vec(U): x_0, x_1, ... (a row-major ravel of the (p, n) lap)
        z0 = np.concatenate([np.clip(states, model.state_lo, model.state_hi).ravel(), inputs.ravel()])
        z, status = ipopt(problem, bounds, z0, [])
        statuses.append(status)
        found = lap(z, status)
        if np.isfinite(found[0]) and (best is None or found[0] < best[0][0] - SEED_TIE):
            best = (found, z, i)
    if best is None:
        raise InfeasibleError(f"no seed gave a {p}-periodic orbit within {VIOLATION_LIMIT} of the constraints "
                              f"(model {model.name}); IPOPT: {sorted(set(statuses))}")
    found, z, i = best
    if not model.convex:  # IPOPT may have stopped at a flat point of the cost (FLAT_STAGE): look to both sides
        flats = flat_stages(model, found[1], found[2], periodic=True)
        if flats.size:
            lower, _ = flat_escape(model, problem, bounds, [], z, found[0], flats, lambda k: k, lap)
            found = found if lower is None else lower
    mean, xs, us, viol, status = found
    q = next(q for q in range(1, p + 1) if p % q == 0 and np.allclose(np.roll(xs, -q, axis=0), xs, rtol=0, atol=1e-7))
    return PeriodicOrbit(l_star=mean, states=xs, inputs=us, period=p, minimal_period=q, max_violation=viol,
                         solver="ipopt", solver_status=status, tolerance=tol, seed=i)


def _certified_orbit(model, p, local, tol, max_iter, gap_abs, gap_rel, time_limit, max_nodes) -> PeriodicOrbit:
    """The certified version of a local orbit: branch and bound over one lap (``Certificate(periodic=True)``)."""
    require_structure(model)
    check_limits(time_limit, gap_abs, gap_rel)
    wx = [Fraction(1, p)] * p
    w = np.full(p, 1.0 / p)

    def polish(lap):
        try:
            o = optimal_periodic_orbit(model, p, seeds=[lap], tol=tol, max_iter=max_iter)
        except (InfeasibleError, ValueError):
            return None
        return (o.states, o.inputs)

    found = search(model, None, w, wx, incumbents=[((local.states, local.inputs), "IPOPT")], polish=polish,
                   tol_abs=gap_abs, tol_rel=gap_rel, time_limit=time_limit, max_nodes=max_nodes, periodic=True)
    xs, us = found.inputs
    defect = float(np.max(np.abs(np.roll(xs, -1, axis=0) - model.step(xs, us))))
    gap = Fraction(found.value) - found.bound
    q = next(q for q in range(1, p + 1) if p % q == 0 and np.allclose(np.roll(xs, -q, axis=0), xs, rtol=0, atol=1e-7))
    return PeriodicOrbit(l_star=found.value, states=xs, inputs=us, period=p, minimal_period=q,
                         max_violation=max(defect, model.trajectory_violation(xs, us)), solver="global",
                         solver_status="certified" if gap <= max(gap_abs, gap_rel * abs(found.value)) else
                         ("gap above tolerance" if found.complete else "limit reached"),
                         tolerance=tol, seed=local.seed, bound=round_down(found.bound), gap=round_up(gap),
                         certified=bool(gap <= max(gap_abs, gap_rel * abs(found.value))),
                         certificate=found.certificate, nodes=found.nodes)
