"""Certified global optima of the continuous horizon-``N`` problem (``solve_ocp(..., solver="global")``).

A local optimum proves nothing about the paper's disputed numbers; a global
solver's claim of optimality is not a proof either (SCIP's "gap 0" answers
on these problems are often wrong, see ``benchmarks/bench_certify.py``). Here
plans come from IPOPT (the caller's seeds), from the LP relaxations and from
IPOPT started at their points; the lower bound comes from the branch and bound
of :mod:`finite_empc.continuous._bnb`, and is the value that
:func:`~finite_empc.continuous.certificate.check_certificate` proves in exact
rational arithmetic from the stored tree, cuts and duals.

The returned plan meets its constraints exactly: its inputs lie in ``U`` and
its states, simulated in exact arithmetic with the float64 data, in ``X``.
When a solver's plan leaves ``X`` by a rounding error it is first nudged: the
least-squares input correction, bounded so that the inputs stay in ``U`` (an
input on a bound may move inwards), that puts the offending states ``1e-15``
inside ``X``. If that fails it is projected: the
least ``max_k |u'_k - u_k|`` (an LP) such that the simulated states keep a
margin of ``2e-10`` (then ``1e-9``, ... ``1e-7``; HiGHS's feasibility
tolerance is set to ``1e-10``) inside ``X``, checked exactly.
The change is reported as :attr:`Plan.projection`.
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import NamedTuple

import numpy as np

from ..arithmetic import Arithmetic
from ..discount import as_discount
from ..errors import InfeasibleError
from ._bnb import search
from ._nlp import default_seed, initial_state, solve_local
from .certificate import exact_states, plan_value
from .structure import require_structure

__all__ = ["check_limits", "first_input_margin", "TieMargin", "first_input_cost", "FirstInputCost", "solve_global",
           "exact_plan", "round_down", "round_up", "TOL", "DEFAULT_TIME_LIMIT"]

#: Default absolute and relative gap of a certified plan.
TOL = 1e-9
#: Default time limit of one certified solve, in seconds.
DEFAULT_TIME_LIMIT = 60.0
#: Default node limit of one certified search.
DEFAULT_MAX_NODES = 100_000
#: Margins tried by the projection into ``X`` (see the module docstring).
PROJECTION_MARGINS = (2e-10, 1e-9, 1e-8, 1e-7)
#: The nudge tried first moves violated states this far inside ``X``.
NUDGE = 1e-15
#: HiGHS's primal feasibility tolerance in the projection LP (below the first margin).
PROJECTION_FEASIBILITY = 1e-10


def round_down(v: Fraction) -> float:
    """The largest float ``<= v``."""
    f = float(v)
    return math.nextafter(f, -math.inf) if Fraction(f) > v else f


def round_up(v: Fraction) -> float:
    """The least float ``>= v``."""
    f = float(v)
    return math.nextafter(f, math.inf) if Fraction(f) < v else f


def _exact_weights(discount, N):
    w = [discount.weight(N, k, Arithmetic(exact=True)) for k in range(N)]
    if any(Fraction(v) < 0 for v in w):
        raise ValueError(f"discount {discount.name}: solver='global' needs weights w_{N}(k) >= 0, got "
                         f"{[str(v) for v in w]}")
    return [Fraction(v) for v in w]


def _weights(discount, N):
    """``(exact, float)``: the weights as Fractions (checked ``>= 0``) and as a float array."""
    wx = _exact_weights(discount, N)
    return wx, np.array([float(v) for v in wx])


def _first_inputs(model, name, value, N):
    """``value`` as a first input ``(m,)`` or a block of first inputs ``(K, m)``, ``1 <= K <= N`` (a ValueError
    naming ``name`` otherwise)."""
    a = np.asarray(value, dtype=float)
    if a.shape != (model.input_dim,) and not (a.ndim == 2 and a.shape[1] == model.input_dim and 1 <= len(a) <= N):
        raise ValueError(f"{name}: expected shape ({model.input_dim},) or (K, {model.input_dim}) with "
                         f"1 <= K <= {N}, got {a.shape}")
    return a


def _project(model, x0, u, margin):
    """Inputs within ``max |u' - u|`` of ``u`` whose simulated states stay ``margin`` inside ``X`` (an LP)."""
    from scipy.optimize import linprog

    N, n, m = len(u), model.state_dim, model.input_dim
    c0, G = _input_map(model, x0, N)
    lo = np.tile(model.state_lo + margin, N) - c0
    hi = np.tile(model.state_hi - margin, N) - c0
    uf = u.ravel()
    # unknowns (u', t): min t, -t <= u' - u <= t, lo <= G u' <= hi, u' in U
    I = np.eye(N * m)
    A_ub = np.block([[G, np.zeros((N * n, 1))], [-G, np.zeros((N * n, 1))],
                     [I, -np.ones((N * m, 1))], [-I, -np.ones((N * m, 1))]])
    b_ub = np.concatenate([hi, -lo, uf, -uf])
    bounds = [(a, b) for a, b in zip(np.tile(model.input_lo, N), np.tile(model.input_hi, N))] + [(0, None)]
    res = linprog(np.r_[np.zeros(N * m), 1.0], A_ub=A_ub, b_ub=b_ub, bounds=bounds, method="highs",
                  options={"primal_feasibility_tolerance": PROJECTION_FEASIBILITY})
    return None if res.status != 0 else model.clip_input(res.x[:-1].reshape(N, m))


def _input_map(model, x0, N):
    """``(c0, G)`` with the states ``x(1..N) = c0 + G u`` (flattened; dense, N is small)."""
    s, n, m = model.structure, model.state_dim, model.input_dim
    G, c0 = np.zeros((N * n, N * m)), np.zeros(N * n)
    powers = [np.eye(n)]
    for _ in range(N):
        powers.append(s.A @ powers[-1])
    for k in range(1, N + 1):
        c0[(k - 1) * n:k * n] = powers[k] @ np.asarray(x0, dtype=float)
        for i in range(k):
            G[(k - 1) * n:k * n, i * m:(i + 1) * m] = powers[k - 1 - i] @ s.B
    return c0, G


def _nudge(model, x0, u):
    """Inputs moved by a least-squares correction so that the exactly simulated states are inside ``X``.

    The states that leave ``X`` (or lie within ``NUDGE`` of its boundary) are
    pushed ``NUDGE`` inside by the least-squares correction that keeps the
    inputs in ``U`` (a bounded least-squares problem, scipy's ``lsq_linear``,
    in units of ``NUDGE``: an input on a bound of ``U`` may only move inwards).
    None if that does not give an exactly feasible plan.
    """
    from scipy.optimize import lsq_linear

    s, N, n, m = model.structure, len(u), model.state_dim, model.input_dim
    _, G = _input_map(model, x0, N)
    lo, hi = np.tile(model.state_lo, N), np.tile(model.state_hi, N)
    for _ in range(4):
        X = [v for x in exact_states(s, x0, u)[1:] for v in x]
        viol_lo = [float(Fraction(float(a)) - b) for a, b in zip(lo, X)]  # > 0: below lo
        viol_hi = [float(b - Fraction(float(a))) for a, b in zip(hi, X)]  # > 0: above hi
        if max(viol_lo + viol_hi) <= 0:
            return u
        rows, target = [], []
        for r in range(N * n):
            if viol_lo[r] > -NUDGE:
                rows.append(G[r]), target.append(max(viol_lo[r], 0.0) + NUDGE)
            elif viol_hi[r] > -NUDGE:
                rows.append(-G[r]), target.append(max(viol_hi[r], 0.0) + NUDGE)
        flat = u.ravel()
        room_lo, room_hi = np.tile(model.input_lo, N) - flat, np.tile(model.input_hi, N) - flat  # <= 0 <= room_hi
        movable = room_hi > room_lo
        if not rows or not movable.any():
            return None
        res = lsq_linear(np.array(rows)[:, movable], np.array(target) / NUDGE, method="bvls",
                         bounds=(room_lo[movable] / NUDGE, room_hi[movable] / NUDGE))
        du = np.zeros_like(flat)
        du[movable] = res.x * NUDGE
        u = model.clip_input((flat + du).reshape(N, m))
    return None


def exact_plan(model, x0, u, weights):
    """``(inputs, value, projection)``: ``u`` itself if it is exactly feasible, else its projection."""
    s = model.structure
    boxes = (model.state_lo, model.state_hi, model.input_lo, model.input_hi)
    u = model.clip_input(np.asarray(u, dtype=float))
    value, viol = plan_value(s, x0, u, weights, boxes)
    if viol <= 0:
        return u, value, 0.0
    nudged = _nudge(model, x0, u)
    if nudged is not None:
        value, viol = plan_value(s, x0, nudged, weights, boxes)
        if viol <= 0:
            return nudged, value, float(np.abs(nudged - u).max())
    for margin in PROJECTION_MARGINS:
        p = _project(model, x0, u, margin)
        if p is None:
            continue
        value, viol = plan_value(s, x0, p, weights, boxes)
        if viol <= 0:
            return p, value, float(np.abs(p - u).max())
    raise InfeasibleError(f"the best plan from x0={np.asarray(x0).tolist()} leaves X by {float(viol):.3g} "
                          f"and no projection within margin {PROJECTION_MARGINS[-1]:g} is feasible")


#: A complete certified search whose exact gap ends just above the tolerance runs once more with the
#: tolerance divided by this (in :func:`solve_global`; 1 would repeat the same search).
RETRY = 4


def check_limits(time_limit, gap_abs, gap_rel) -> None:
    """Raise a ValueError naming a time limit that is not a finite number > 0 or a negative gap tolerance."""
    if not (isinstance(time_limit, (int, float)) and time_limit > 0 and math.isfinite(time_limit)):
        raise ValueError(f"time_limit={time_limit!r}: expected a finite number of seconds > 0")
    for name, v in (("gap_abs", gap_abs), ("gap_rel", gap_rel)):
        if not (isinstance(v, (int, float)) and v >= 0):
            raise ValueError(f"{name}={v!r}: expected a number >= 0")


def solve_global(model, x, N, discount, entries, *, tol, max_iter, gap_abs=TOL, gap_rel=TOL,
                 time_limit=DEFAULT_TIME_LIMIT, max_nodes=DEFAULT_MAX_NODES):
    """The certified solve: ``(inputs, states, value, bound, gap, certified, certificate, search, projection, status)``."""
    require_structure(model)
    check_limits(time_limit, gap_abs, gap_rel)
    wx, w = _weights(discount, N)
    incumbents, status = [], "no local plan"
    try:
        r = solve_local(model, x, N, w, entries, tol, max_iter)
        incumbents.append((r.inputs, "IPOPT" if r.seed < len(entries) else "IPOPT (default seed)"))
        status = r.status
    except InfeasibleError:
        pass

    def polish(u):
        try:
            return solve_local(model, x, N, w, [("LP plan", u, True)], tol, max_iter).inputs
        except (InfeasibleError, ValueError):
            return None

    found = search(model, x, w, wx, incumbents=incumbents, polish=polish, tol_abs=gap_abs, tol_rel=gap_rel,
                   time_limit=time_limit, max_nodes=max_nodes)
    if found.inputs is not None and found.complete and found.elapsed < time_limit:
        # the search closes nodes within half the tolerance of its best plan in floats; the exact plan (projected
        # into X) can cost more and the proven bound be lower, leaving the gap just above the tolerance
        # (measured: 1.05e-9 at LDE N = 13, the projection of 4e-11 costing 6e-10): search once more, from the
        # exact plan, with a quarter of the tolerance in the time left
        inputs, value, _ = exact_plan(model, x, found.inputs, wx)
        if value - found.bound > max(Fraction(gap_abs), Fraction(gap_rel) * abs(value)):
            again = search(model, x, w, wx, incumbents=[(inputs, found.found_by)], polish=polish,
                           tol_abs=gap_abs / RETRY, tol_rel=gap_rel / RETRY, time_limit=time_limit - found.elapsed,
                           max_nodes=max(1, max_nodes - found.nodes))
            if again.inputs is not None and again.bound > found.bound:
                found = again._replace(nodes=found.nodes + again.nodes, lp_solves=found.lp_solves + again.lp_solves,
                                       elapsed=found.elapsed + again.elapsed)
    if found.inputs is None:
        s = model.structure
        most = sum(wx) * Fraction(s.scale) * max(abs(Fraction(float(v))) for v in
                                                 (model.state_lo[s.coordinate], model.state_hi[s.coordinate])) ** 3
        proof = ("proven infeasible: the certificate bounds every plan's cost below by "
                 f"{float(found.bound):.3g}, more than any plan in X can cost ({float(most):.3g})"
                 if found.bound > most else "not proven infeasible: the search found no plan within its limits")
        raise InfeasibleError(f"no feasible plan from x0={x.tolist()} (horizon {N}, model {model.name}); {proof}")
    inputs, value, projection = exact_plan(model, x, found.inputs, wx)
    gap = value - found.bound
    certified = gap <= max(Fraction(gap_abs), Fraction(gap_rel) * abs(value))
    return (inputs, model.simulate(x, inputs), round_up(value), round_down(found.bound), round_up(gap),
            bool(certified), found.certificate, found, projection, status)


def _tie_search(model, x, w, wx, first, value, tie_tolerance, time_limit, max_nodes, warm, incumbents=()):
    """The certified search over the plans whose first input lies in the box ``first``, only as far as a tie
    question needs: it stops at a plan within ``tie_tolerance`` of ``value`` and closes nodes at twice that."""
    return search(model, x, w, wx, incumbents=list(incumbents), polish=None, tol_abs=TOL, tol_rel=TOL,
                  time_limit=time_limit, max_nodes=max_nodes, first=first, cutoff=value + 2 * tie_tolerance,
                  stop_below=value + tie_tolerance, warm=warm)


class TieMargin(NamedTuple):
    """How far the certified optimum's first input is from a tie; see :func:`first_input_margin`."""

    margin: float
    value: float
    bounds: tuple
    certified: bool
    nodes: int
    tie: bool = False
    # with tie: the inputs of the near-tie plan found (a first input distance away), made exactly feasible as
    # :func:`exact_plan` does (nudged or projected; measured: by at most 5e-13)
    alternative: object = None


def first_input_margin(model, x0, horizon, discount, reference, distance, *, tie_tolerance=1e-6, seeds=None,
                       tol=1e-12, max_iter=3000, time_limit=DEFAULT_TIME_LIMIT, max_nodes=DEFAULT_MAX_NODES,
                       value=None, warm=None) -> TieMargin:
    """The certified least cost of plans whose first input is ``distance`` away from ``reference``, minus the optimum.

    ``{u : max_i |u_0,i - reference_i| >= distance}`` is the union of the
    half-boxes ``u_0,i >= reference_i + distance`` and ``u_0,i <= reference_i -
    distance`` inside ``U``; each is searched with the first input restricted
    (a certificate with ``first_lo``, ``first_hi``) and the least proven bound
    counts. A ``reference`` of shape ``(K, m)`` is a block of first inputs
    (p-step MPC applies ``K = p`` of them): then the plans any of whose first
    ``K`` inputs is ``distance`` away, the union of the half-boxes of every
    ``u_k,i``, ``k < K`` (``bounds`` keyed ``(k, i, side)``). ``margin = that
    bound - value`` (``value``: the certified optimum, solved here if not
    given), rounded down: ``margin > 0`` proves that every optimal plan starts
    within ``distance`` of ``reference`` (its first ``K`` inputs). A search stops
    proving once its bound exceeds ``value + tie_tolerance``, so the margin is
    a proven lower bound, not the exact difference, and ``certified`` says
    that it reached ``tie_tolerance`` (the step is determined); False means a
    search stopped at its limits below it (undetermined). ``tie``: a plan
    found in a half-box is within ``tie_tolerance`` of the optimum (a proven
    near-tie: that search stops there); ``alternative`` is that plan's inputs,
    nudged or projected into the boxes exactly as the optimum's plan is
    (:func:`exact_plan`), so that a tie branch following them (``closed_loop``
    with ``check_ties``) starts from states exactly inside ``X``. ``bounds``
    lists ``((i, side), bound)`` per half-box searched.

    ``warm``: the certified search of the optimum itself (the ``Search`` that
    :func:`solve_global` returns, or the ``Plan`` of ``solve_ocp(...,
    solver="global")``; without ``value``, the optimum solved here). Each half-box search then
    starts from the optimum's tree instead of the root: a plan in a half-box
    lies in one of its leaves, so only the leaves whose bound is below the
    cutoff are solved again with the first input restricted (and branched);
    the others keep their duals, whose bound holds on the smaller box too,
    and (from a ``Search``) their proven bounds, so the exact check covers only
    the new leaves. Measured on the oscillator, undiscounted ``N = 21`` from
    ``x0^1``: 9 LPs and 0.1 s per half-box instead of 4,500-4,900 nodes and
    11 s. The margin is then the least bound over all leaves, so it is
    reported as about two tie tolerances where the cold search proves more
    (both prove the step determined).
    """
    d = as_discount(discount)
    x = initial_state(model, x0)
    N = int(horizon)
    ref = _first_inputs(model, "reference", reference, N)
    block = ref.ndim == 2
    if not (isinstance(distance, (int, float)) and distance > 0):
        raise ValueError(f"distance={distance!r}: expected a number > 0")
    wx, w = _weights(d, N)
    entries = [("default seed", s, True) for s in default_seed(model, N)] if seeds is None else \
        [(f"seeds[{i}]", s, False) for i, s in enumerate(seeds)]
    if value is None:
        solved = solve_global(model, x, N, d, entries, tol=tol, max_iter=max_iter, time_limit=time_limit,
                              max_nodes=max_nodes)
        value = solved[2]
        if warm is None:
            warm = solved[7]  # the optimum's search: the half-boxes start from its tree
    bounds, nodes, tie, alternative = [], 0, False, None
    rows = ref if block else ref[None, :]
    for k, i, side in ((k, i, side) for k in range(len(rows)) for i in range(model.input_dim) for side in (+1, -1)):
        lo, hi = np.tile(model.input_lo, (len(rows), 1)), np.tile(model.input_hi, (len(rows), 1))
        if side > 0:
            lo[k, i] = rows[k, i] + distance
        else:
            hi[k, i] = rows[k, i] - distance
        if lo[k, i] > hi[k, i]:
            continue  # this half-box misses U
        found = _tie_search(model, x, w, wx, (lo, hi) if block else (lo[0], hi[0]), value, tie_tolerance,
                            time_limit, max_nodes, warm)
        bounds.append(((k, i, side) if block else (i, side), round_down(found.bound)))
        nodes += found.nodes
        if found.value <= value + tie_tolerance and not tie:
            tie, alternative = True, found.inputs
            try:  # exactly inside X, as the optimum's plan: a tie branch that follows it starts from a viable state
                alternative = exact_plan(model, x, alternative, wx)[0]
            except InfeasibleError:
                pass
    least = min((b for _, b in bounds), default=math.inf)
    margin = least - value if math.isfinite(least) else math.inf
    return TieMargin(margin=margin, value=value, bounds=tuple(bounds), certified=margin >= tie_tolerance, nodes=nodes,
                     tie=tie, alternative=alternative)


class FirstInputCost(NamedTuple):
    """The certified cost of the plans that start with a given input; see :func:`first_input_cost`."""

    value: float  # the best plan found that starts with the input (inf: none found)
    bound: float  # proven lower bound on every such plan, rounded down
    optimal: bool  # value <= optimum + tie_tolerance: the input starts a plan tied with the optimum
    worse: bool  # bound >= optimum + tie_tolerance: no plan that starts with it is tied with the optimum
    nodes: int
    inputs: object = None  # the plan found


def first_input_cost(model, x0, horizon, discount, first, *, value, tie_tolerance=1e-6, seeds=(),
                     time_limit=DEFAULT_TIME_LIMIT, max_nodes=DEFAULT_MAX_NODES, warm=None) -> FirstInputCost:
    """Whether a plan that starts with ``first`` is tied with the certified optimum ``value``.

    The certified search of :func:`first_input_margin` with the first input
    (a block ``(K, m)`` of first inputs for p-step MPC) fixed to ``first``
    (a degenerate first-input box, inside ``U``): it stops once a plan within
    ``tie_tolerance`` of ``value`` is found (``optimal``: ``first`` is one of
    the optimal first inputs, to that tolerance) or once every such plan is
    proven to cost ``value + tie_tolerance`` or more (``worse``: no optimal
    plan starts with ``first``). Neither, if the limits end the search first.
    :func:`~finite_empc.continuous.verify.verify_closed_loop` asks this where
    the optimum's own first input is not the candidate's and no margin
    separates them. ``seeds``: plans to start from (e.g. the candidate's own
    inputs; their first input is set to ``first``); further plans come from
    the node LPs, as in :func:`first_input_margin`. ``warm`` as there.
    """
    d = as_discount(discount)
    x = initial_state(model, x0)
    N = int(horizon)
    u = _first_inputs(model, "first", first, N)
    if np.any(u < model.input_lo) or np.any(u > model.input_hi):
        raise ValueError(f"first={u.tolist()}: expected inside U = [{model.input_lo.tolist()}, "
                         f"{model.input_hi.tolist()}]")
    wx, w = _weights(d, N)
    incumbents = [(np.asarray(s, dtype=float), f"seeds[{i}]") for i, s in enumerate(seeds)]
    found = _tie_search(model, x, w, wx, (u.copy(), u.copy()), value, tie_tolerance, time_limit, max_nodes, warm,
                        incumbents)
    bound = round_down(found.bound)
    return FirstInputCost(value=found.value, bound=bound, optimal=found.value <= value + tie_tolerance,
                          worse=bound >= value + tie_tolerance, nodes=found.nodes, inputs=found.inputs)
