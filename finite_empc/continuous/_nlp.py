"""The local NLP machinery shared by the continuous solvers (private).

One home for what :mod:`~finite_empc.continuous.local` (open loops),
:mod:`~finite_empc.continuous.periodic` (orbits) and
:mod:`~finite_empc.continuous.loop` (closed loops) all use:

* the checks at the door (:func:`check_model`, :func:`check_solver`,
  :func:`initial_state`);
* the CasADi functions of a model and the IPOPT solvers of its NLPs, built
  once per ``(model, horizon)`` and cached per model object (:func:`nlp`);
* the horizon-``N`` open-loop solve from a list of seeds, with the numpy
  simulation and polish of the winner (:func:`solve_local`), the
  escape from a plan whose Newton answer stopped at a flat stage
  (:data:`FLAT_STAGE`), and the tail check of Lemma 'Dynamic programming
  principle' (:func:`_tail_check`).

The NLPs are multiple-shooting problems: unknowns ``x_1..x_N`` and
``u_0..u_{N-1}`` (or one lap ``x_0..x_{p-1}``, ``u_0..u_{p-1}`` of an orbit),
equality constraints ``x_{k+1} = f(x_k, u_k)``, the boxes as bounds and
``admissible >= 0`` as inequalities. ``x0`` and the discount's weights are
parameters, so one solver serves every state and every discount.
"""

from __future__ import annotations

import threading
import weakref
from typing import NamedTuple

import numpy as np

from ..arithmetic import Arithmetic
from ..errors import InfeasibleError
from ._ops import casadi_ops, require_casadi
from .model import ContinuousModel

__all__ = ["SEED_TIE", "VIOLATION_LIMIT", "BOX_MARGIN", "CACHE", "check_model", "check_solver", "initial_state",
           "nlp", "ipopt", "weights", "default_seed", "LocalSolution", "solve_local", "flat_stages", "flat_escape",
           "FLAT_STAGE", "FLAT_BRANCHES", "FLAT_STEP", "TAIL_LENGTHS", "WARM_OPTIONS", "tail_lengths"]

#: Two local optima whose simulated costs differ by at most this count as equal; the earlier seed wins.
SEED_TIE = 1e-10
#: A solution whose simulated trajectory violates a constraint by more than this is infeasible.
VIOLATION_LIMIT = 1e-6
#: The open-loop NLP shrinks the state box by BOX_MARGIN * tol (relative to the bounds): room for IPOPT's defects.
BOX_MARGIN = 1.0
#: A stage ``k >= 1`` whose stage-cost gradient ``||grad_(x,u) l(x_k, u_k)||_inf`` is at most this is *flat*.
#: IPOPT's exact-Hessian Newton steps are drawn to flat points of a cubic cost (on ``x^3`` Newton's
#: stationarity step is ``x -> x/2``), where a plan can be stationary without being a local minimum: the
#: oscillator's LDE-MPC at N = 20 from ``x0^1`` stops with ``x_1(7) = 3e-6``, and the cost falls by
#: ``3.6e-5`` (as ``t^3``) along the line to a lower plan. When the lowest plan over the seeds has flat
#: stages, the solve looks to both sides of each (:func:`_flat_escape`); a lower plan found there wins.
FLAT_STAGE = 1e-8
#: At most this many flat stages of a plan are looked at (each costs 2 to 4 IPOPT runs per cost coordinate).
FLAT_BRANCHES = 2
#: How far to each side of a flat stage ``x_j(k)`` the escape starts, relative to the width of the state box.
FLAT_STEP = 1e-3
#: The tail check (:func:`_tail_check`) re-solves the last ``k`` stages of the winner for each of these
#: ``k < N``; ``()`` switches it off. A turnpike plan leaves the orbit in its last few stages (the
#: oscillator's undiscounted plans in their last 5), so one tail of 8 stages covers that end: at two states
#: of the paper run's loops where IPOPT missed the lower end (N = 23, t = 21; N = 41, t = 9), tails of 5 to 8
#: stages find it, tails of 2 to 4 do not; with 8, the benchmark's 13 such loops are all mended.
TAIL_LENGTHS = (8,)
#: Per model object: its CasADi functions and IPOPT solvers (dropped with the model), one set per thread: a
#: CasADi solver must not run in two threads at once (it crashes), so threads of one process never share one.
CACHE: weakref.WeakKeyDictionary[ContinuousModel, dict] = weakref.WeakKeyDictionary()
_CACHE_LOCK = threading.Lock()


# ------------------------------------------------------------------ checks at the door
def check_model(model):
    if not isinstance(model, ContinuousModel):
        raise TypeError(f"model: expected a ContinuousModel, got {type(model).__name__}")


def check_solver(solver, allowed=("local", "global")):
    if solver not in allowed:
        raise ValueError(f"solver={solver!r}: expected one of {', '.join(map(repr, allowed))}")


def initial_state(model: ContinuousModel, x0) -> np.ndarray:
    """``x0`` as a point of ``X``: coordinates, or the name of one of ``model.initial_states``."""
    if isinstance(x0, str):
        if x0 not in model.initial_states:
            names = ", ".join(repr(k) for k in model.initial_states) or "none"
            raise ValueError(f"x0={x0!r}: not a named initial state of model {model.name} (its names: {names})")
        return np.array(model.initial_states[x0], dtype=float)
    return model.check_point(x0)


# ------------------------------------------------------------------ CasADi functions and IPOPT solvers
def _cached(model, key, build):
    key = (threading.get_ident(), key)
    with _CACHE_LOCK:
        slot = CACHE.setdefault(model, {})
    if key not in slot:
        slot[key] = build()
    return slot[key]


def _symbolic(model):
    """CasADi functions ``f``, ``l`` and ``admissible`` (or None) of the model."""
    def build():
        ca, ops = require_casadi(), casadi_ops()
        x, u = ca.SX.sym("x", model.state_dim), ca.SX.sym("u", model.input_dim)
        fx = ca.SX(model.f(x, u, ops))
        if fx.shape != (model.state_dim, 1):
            raise ValueError(f"model {model.name}: f returned shape {fx.shape}, expected ({model.state_dim}, 1)")
        out = {"f": ca.Function("f", [x, u], [fx])}
        for key, fun in (("l", model.cost), ("a", model.admissible)):
            if fun is None:
                out[key] = None
                continue
            e = ca.SX(fun(x, u, ops))
            if e.shape != (1, 1):
                raise ValueError(f"model {model.name}: {key} returned shape {e.shape}, expected a scalar")
            out[key] = ca.Function(key, [x, u], [e])
            if key == "l":
                out["dl"] = ca.Function("dl", [x, u], [ca.jacobian(e, ca.vertcat(x, u))])
                out["cost_states"] = [j for j in range(model.state_dim) if ca.depends_on(e, x[j])]
        return out
    return _cached(model, "symbolic", build)


#: IPOPT options of a *warm* solve (:func:`nlp` with ``warm=True``): a start that is already a good plan stays
#: in its basin (a small barrier parameter, no push away from the bounds) instead of being moved inside the
#: box first.
WARM_OPTIONS = dict(mu_strategy="monotone", mu_init=1e-9, bound_push=1e-12, bound_frac=1e-12)


def _ipopt_options(tol: float, max_iter: int, warm: bool = False) -> dict:
    options = dict(print_level=0, sb="yes", tol=tol, constr_viol_tol=tol, acceptable_tol=max(tol, 1e-9),
                   max_iter=max_iter, bound_relax_factor=0.0, mu_strategy="adaptive")
    return dict(expand=True, print_time=False, error_on_fail=False, ipopt={**options, **(WARM_OPTIONS if warm else {})})


def nlp(model, N: int, periodic: bool, tol: float, max_iter: int, warm: bool = False):
    """The cached IPOPT solver of the horizon-``N`` problem (or the ``N``-periodic orbit) and its bounds.

    ``warm=True``: the solver with :data:`WARM_OPTIONS`, for starts that are already good plans.
    """
    def build():
        ca = require_casadi()
        sym = _symbolic(model)
        n, m = model.state_dim, model.input_dim
        X, U = ca.MX.sym("X", n, N), ca.MX.sym("U", m, N)
        if periodic:  # x_0..x_{p-1}, x_p = x_0
            P = ca.MX.sym("P", 0)
            Xk, Xnext, w = X, ca.horzcat(X[:, 1:], X[:, :1]), ca.DM.ones(N) / N
        else:  # x_1..x_N, x_0 and the weights are parameters
            P = ca.MX.sym("P", n + N)
            Xk, Xnext, w = ca.horzcat(P[:n], X[:, :N - 1]), X, P[n:]
        g = [ca.vec(Xnext - sym["f"].map(N)(Xk, U))]
        if sym["a"] is not None:
            g.append(ca.vec(sym["a"].map(N)(Xk, U)))
        problem = dict(x=ca.vertcat(ca.vec(X), ca.vec(U)), p=P, f=ca.mtimes(sym["l"].map(N)(Xk, U), w),
                       g=ca.vertcat(*g))
        solver = ca.nlpsol(f"{model.name}_{'orbit' if periodic else 'ocp'}_{N}", "ipopt", problem,
                           _ipopt_options(tol, max_iter, warm))
        ng_a = N if sym["a"] is not None else 0
        # open loops: the state box shrunk by tol (relative), so that IPOPT's dynamics defects (<= tol) leave the
        # simulation inside X; orbits keep the box (their defects are reported, not simulated away)
        lo, hi = model.state_lo, model.state_hi
        shrink = 0.0 if periodic else np.minimum(BOX_MARGIN * tol * np.maximum(1.0, np.maximum(np.abs(lo), np.abs(hi))),
                                                 (hi - lo) / 4)
        bounds = dict(lbx=np.concatenate([np.tile(lo + shrink, N), np.tile(model.input_lo, N)]),
                      ubx=np.concatenate([np.tile(hi - shrink, N), np.tile(model.input_hi, N)]),
                      lbg=np.zeros(n * N + ng_a), ubg=np.concatenate([np.zeros(n * N), np.full(ng_a, np.inf)]))
        return solver, bounds
    return _cached(model, ("orbit" if periodic else "ocp", N, float(tol), int(max_iter), bool(warm)), build)


def ipopt(solver, bounds, z0, p):
    """``(z, return status)`` of one IPOPT run from ``z0`` with parameters ``p``."""
    res = solver(x0=z0, p=p, **bounds)
    return np.array(res["x"], dtype=float).ravel(), str(solver.stats()["return_status"])


# ------------------------------------------------------------------ open loops
def weights(discount, N: int) -> np.ndarray:
    """The weights ``w_N(0..N-1)`` of a normalised discount, as floats."""
    w = np.array([float(discount.weight(N, k, Arithmetic(exact=False))) for k in range(N)])
    if not np.all(np.isfinite(w)):
        raise ValueError(f"discount {discount.name}: weights w_{N}(k) must be finite, got {w.tolist()}")
    return w


def _seed_pair(model, x0, N, seed, what, quiet):
    """``(states (N+1, n), inputs (N, m))`` of a seed given as inputs, a pair or a Plan-like object.

    A malformed seed raises; one whose cost is undefined raises too, or gives
    None when ``quiet``.
    """
    if hasattr(seed, "inputs") and hasattr(seed, "states"):
        seed = (seed.states, seed.inputs)
    if isinstance(seed, tuple) and len(seed) == 2:
        states, inputs = (np.asarray(v, dtype=float) for v in seed)
    else:
        states, inputs = None, np.asarray(seed, dtype=float)
    n, m = model.state_dim, model.input_dim
    if inputs.size != N * m:
        raise ValueError(f"{what}: expected {N} inputs of dimension {m} (shape ({N}, {m})), got shape {inputs.shape}")
    inputs = model.clip_input(inputs.reshape(N, m))
    if states is None:
        states = model.simulate(x0, inputs)
    elif states.size in (N * n, (N + 1) * n):
        states = np.vstack([x0[None, :], states.reshape(-1, n)[-N:]])
    else:
        raise ValueError(f"{what}: expected {N} or {N + 1} states of dimension {n}, got shape {states.shape}")
    with np.errstate(all="ignore"):
        costs = model.stage_cost(states[:-1], inputs)
    bad = np.flatnonzero(~np.isfinite(costs) | ~np.all(np.isfinite(states[1:]), axis=1))
    if bad.size:
        if quiet:
            return None
        k = int(bad[0])
        raise ValueError(f"{what}: the cost is undefined at step k={k} (x={states[k].tolist()}, "
                         f"u={inputs[k].tolist()}); give a seed inside the model's domain")
    return states, inputs


def default_seed(model, N) -> list:
    """Zero inputs clipped into ``U``; the box centre (used where the cost of zero inputs is undefined)."""
    return [np.tile(model.clip_input(np.zeros(model.input_dim)), (N, 1)),
            np.tile(model.box_centre()[1], (N, 1))]


def _snap(model, u, rel: float = 1e-8):
    """``u`` with components within ``rel`` (relative) of a bound of ``U`` put on it; None if nothing moves.

    An interior-point solution keeps active bounds at a distance of about its
    barrier parameter; on the bound the cost is lower when the bound is truly active.
    """
    lo, hi = model.input_lo, model.input_hi
    gap = rel * np.maximum(1.0, np.maximum(np.abs(lo), np.abs(hi)))
    snapped = np.where(u - lo <= gap, lo, np.where(hi - u <= gap, hi, u))
    return None if np.array_equal(snapped, u) else snapped


def _candidate(model, x0, w, u):
    """``(value, states, inputs, violation, change)`` of the inputs ``u``, simulated and polished.

    ``value`` is ``inf`` if the polished trajectory is infeasible.
    """
    xs, us, change, _ = model.rollout(x0, u)
    viol = model.trajectory_violation(xs, us)
    with np.errstate(all="ignore"):
        value = float(np.dot(w, model.stage_cost(xs[:-1], us)))
    return (value if np.isfinite(value) and viol <= VIOLATION_LIMIT else np.inf), xs, us, viol, change


def flat_stages(model, states, inputs, periodic: bool = False) -> np.ndarray:
    """The flat stages of a plan (:data:`FLAT_STAGE`): stage-cost gradient at most ``FLAT_STAGE`` (sup norm).

    ``states`` has ``N + 1`` rows (``x_0`` first), ``inputs`` ``N``; stage 0
    is left out (its state is fixed). With ``periodic=True``, one lap of an
    orbit: ``p`` states and ``p`` inputs, every stage counts.
    """
    states, inputs = np.asarray(states, dtype=float), np.asarray(inputs, dtype=float)
    first = 0 if periodic else 1
    xk, uk = states[first:len(inputs)], inputs[first:]
    if len(xk) == 0:
        return np.zeros(0, dtype=int)
    mapped = _cached(model, ("dl", len(xk)), lambda: _symbolic(model)["dl"].map(len(xk)))
    g = np.array(mapped(xk.T, uk.T), dtype=float).reshape(len(xk), model.state_dim + model.input_dim)
    with np.errstate(invalid="ignore"):
        return first + np.flatnonzero(np.max(np.abs(g), axis=1) <= FLAT_STAGE)


def flat_escape(model, solver, bounds, p, z, value, flats, position, evaluate):
    """The least ``(value, *rest)`` of ``evaluate`` over runs on either side of the flat stages ``flats``.

    The plan's NLP vector is ``z`` (value ``value``); ``position(k)`` is the
    row of ``x(k)`` among the NLP's state unknowns. For each of the first
    :data:`FLAT_BRANCHES` flat stages ``k`` and each state coordinate ``j``
    the stage cost depends on, IPOPT is run from ``z`` with ``x_j(k)`` moved
    by ``FLAT_STEP`` (times the box width) to either side, with a bound that
    keeps it on that side. The answer is feasible for the original problem
    too; where the new bound is inactive it is a local optimum of it. Where
    the bound is active, IPOPT is run once more from the answer without it,
    and the lower of the two is kept (this run tends to return to the flat
    point: IPOPT's barrier moves a warm start off its bounds).
    ``evaluate(z, status)`` turns an answer into ``(value, ...)`` (infinite
    value if infeasible). Returns ``(best or None, IPOPT runs)``: None if no
    run is lower than ``value`` by more than :data:`SEED_TIE`.
    """
    n = model.state_dim
    lo, hi = model.state_lo, model.state_hi
    best, runs = None, 0
    for k in flats[:FLAT_BRANCHES]:
        for j in _symbolic(model)["cost_states"]:
            i = position(k) * n + j
            for side in (-1.0, 1.0):
                target = z[i] + side * FLAT_STEP * (hi[j] - lo[j])
                if not lo[j] < target < hi[j]:
                    continue
                held = {key: np.array(v, dtype=float) for key, v in bounds.items()}
                held["ubx" if side < 0 else "lbx"][i] = target
                z0 = np.array(z, dtype=float)
                z0[i] = target
                found = [ipopt(solver, held, z0, p)]
                if abs(found[0][0][i] - target) <= 1e-9 * max(1.0, abs(target)):  # held by the new bound: let go
                    found.append(ipopt(solver, bounds, found[0][0], p))
                runs += len(found)
                for zz, st in found:
                    other = evaluate(zz, st)
                    if other[0] < (value if best is None else best[0]) - SEED_TIE:
                        best = other
    return best, runs


def _flat_escape(model, x0, w, solver, bounds, p, cand, status):
    """The open-loop plan ``cand`` or a lower one from :func:`flat_escape`: ``(candidate, status, IPOPT runs)``.

    Each answer is simulated and polished like any seed's (:func:`_plan_candidate`).
    """
    if model.convex or not np.isfinite(cand[0]):  # convex: the local optimum is the optimum
        return cand, status, 0
    flats = flat_stages(model, cand[1], cand[2])
    if not flats.size:
        return cand, status, 0
    z = _plan_vector(model, cand[1], cand[2])

    def evaluate(zz, st):
        c = _plan_candidate(model, x0, w, zz)
        return c[0], c, st

    best, runs = flat_escape(model, solver, bounds, p, z, cand[0], flats, lambda k: k - 1, evaluate)
    return (cand, status, runs) if best is None else (best[1], best[2], runs)


def tail_lengths(N: int) -> list:
    """The tail lengths ``k < N`` of :data:`TAIL_LENGTHS` that :func:`_tail_check` re-solves at horizon ``N``."""
    return [k for k in TAIL_LENGTHS if k < N]


def _tail_check(model, x0, w, p, cand, status, tol, max_iter):
    """The plan ``cand`` or a lower one whose tail was re-solved: ``(candidate, status, IPOPT runs)``.

    Lemma 'Dynamic programming principle' (eq. (dpp)): the last ``k`` inputs
    of an optimal plan are optimal for the horizon-``k`` problem from
    ``x(N - k)`` with the weights ``w(N - k..N - 1)`` (for ``beta_N`` these
    are ``(k/N) beta_k``: the same minimisers). A local optimum of the whole
    problem need not be one of its tail problems: on the oscillator, IPOPT
    ends undiscounted plans with ``x_1 = -0.0071`` two steps after the
    periodic part, while the tail problem solved from that same tail, a
    smaller NLP whose barrier path differs, finds the end ``x_1 = -0.0186``
    that is 1.8e-6 lower for the whole plan. For each ``k`` of
    :func:`tail_lengths`, IPOPT solves the tail problem seeded with the
    plan's own tail; a lower tail (by more than :data:`SEED_TIE`) is spliced
    in and the whole problem is solved once more from the splice with the
    warm solver (:data:`WARM_OPTIONS`; the default barrier start would move
    the splice back into the old basin), so that the head adapts to the new
    end; the lowest simulated plan is kept and the next ``k`` starts from
    it. ``p`` holds the whole problem's parameters. Skipped for convex models.
    """
    if model.convex or not np.isfinite(cand[0]):
        return cand, status, 0
    N, runs = len(w), 0
    for k in tail_lengths(N):
        wt = np.asarray(w[N - k:], dtype=float)
        if not np.any(wt > 0):
            continue
        xs, us = cand[1], cand[2]
        start = xs[N - k]
        with np.errstate(all="ignore"):
            old = float(np.dot(wt, model.stage_cost(xs[N - k:-1], us[N - k:])))
        tail_solver, tail_bounds = nlp(model, k, False, tol, max_iter)
        z0 = _plan_vector(model, xs[N - k:], us[N - k:])
        z, _ = ipopt(tail_solver, tail_bounds, z0, np.concatenate([start, wt]))
        runs += 1
        tail = _plan_candidate(model, start, wt, z)
        if not tail[0] < old - SEED_TIE:
            continue
        spliced = _candidate(model, x0, w, np.vstack([us[:N - k], tail[2]]))
        zs = _plan_vector(model, spliced[1], spliced[2])
        again, st = _seed_run(model, x0, w, *nlp(model, N, False, tol, max_iter, warm=True), zs, p)
        runs += 1
        for c, s in ((spliced, status), (again, st)):
            if c[0] < cand[0] - SEED_TIE:
                cand, status = c, s
    return cand, status, runs


def _plan_vector(model, states, inputs) -> np.ndarray:
    """The open-loop NLP vector ``(x_1..x_N, u_0..u_{N-1})`` of a plan (``N + 1`` states, ``x_0`` first), the
    states clipped into ``X``."""
    return np.concatenate([np.clip(states[1:], model.state_lo, model.state_hi).ravel(), np.ravel(inputs)])


def _plan_candidate(model, x0, w, z):
    """The open-loop NLP answer ``z`` simulated and polished (:func:`_candidate`), or with its near-bound
    inputs put on the bounds (:func:`_snap`) where that is lower and no less feasible."""
    N = len(w)
    u = z[N * model.state_dim:].reshape(N, model.input_dim)
    cand = _candidate(model, x0, w, u)
    snapped = _snap(model, u)
    if snapped is not None:
        other = _candidate(model, x0, w, snapped)
        if other[0] < cand[0] and other[3] <= cand[3]:
            cand = other
    return cand


def _seed_run(model, x0, w, solver, bounds, z0, p):
    """``(candidate, IPOPT status)`` of one seed (:func:`_plan_candidate` of IPOPT's answer from ``z0``)."""
    z, status = ipopt(solver, bounds, z0, p)
    return _plan_candidate(model, x0, w, z), status


class LocalSolution(NamedTuple):
    """The winner of :func:`solve_local` (cost, trajectory, violation, polish, IPOPT status, seed), the seeds
    solved and the further IPOPT runs of the flat-stage escapes (:func:`_flat_escape`) and of the tail
    check (:func:`_tail_check`)."""

    value: float
    states: np.ndarray
    inputs: np.ndarray
    violation: float
    projection: float
    status: str
    seed: int
    solved: int
    escapes: int = 0
    tails: int = 0


def solve_local(model, x0, N, w, seeds, tol, max_iter) -> LocalSolution:
    """The lowest local optimum of the horizon-``N`` problem over ``seeds``.

    ``seeds`` is a list of ``(label, seed, quiet)``: each seed is solved in turn
    (``label`` names it in errors); a ``quiet`` seed whose cost is undefined
    is skipped. If every seed was skipped, the default seeds are solved
    instead. A later local optimum must beat an earlier one by more than
    :data:`SEED_TIE`. ``seed`` of the result is the winner's index in ``seeds``
    (or ``len(seeds) + j`` for the ``j``-th default seed).

    Raises
    ------
    ValueError
        A malformed seed, or a seed that is not quiet and whose cost is undefined.
    InfeasibleError
        If no seed gives a solution within :data:`VIOLATION_LIMIT` of the constraints.
    """
    solver, bounds = nlp(model, N, False, tol, max_iter)
    pairs = [_seed_pair(model, x0, N, s, label, quiet) for label, s, quiet in seeds]
    if all(p is None for p in pairs):
        pairs += [_seed_pair(model, x0, N, s, "default seed", True) for s in default_seed(model, N)]
    p = np.concatenate([x0, w])
    best, statuses = None, []
    for i, pair in enumerate(pairs):
        if pair is None:
            continue
        states, inputs = pair
        z0 = _plan_vector(model, states, inputs)
        cand, status = _seed_run(model, x0, w, solver, bounds, z0, p)
        statuses.append(status)
        if np.isfinite(cand[0]) and (best is None or cand[0] < best[0][0] - SEED_TIE):
            best = (cand, status, i)
    if best is None:
        raise InfeasibleError(f"no seed gave a solution within {VIOLATION_LIMIT} of the constraints from "
                              f"x0={x0.tolist()} (horizon {N}, model {model.name}); IPOPT: {sorted(set(statuses))}")
    # Newton may have stopped the winner at a flat point (FLAT_STAGE): look to both sides of its flat stages
    cand, status, escapes = _flat_escape(model, x0, w, solver, bounds, p, best[0], best[1])
    cand, status, tails = _tail_check(model, x0, w, p, cand, status, tol, max_iter)
    value, xs, us, viol, change = cand
    return LocalSolution(value=value, states=xs, inputs=us, violation=viol, projection=change, status=status,
                         seed=best[2], solved=len(statuses), escapes=escapes, tails=tails)
