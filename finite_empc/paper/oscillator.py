"""Example 'Harmonic oscillator' on the grid: Figs. 'optimal_period_length', 'ss', 'aap', 'tp'.

* :func:`fig_optimal_period_length`: ``l^p(Pi^p)`` on a coarse plain grid;
* :func:`oscillator_study`: the main grid, undiscounted closed loops for
  ``N = 27`` (Fig. 'ss'), ``J_av - l*`` and ``J^tr`` of the three schemes of
  :data:`finite_empc.mpc.PAPER_SCHEMES` for ``N = 2..50`` (Figs. 'aap', 'tp'),
  then the refined continuous loops (:mod:`finite_empc.paper.refined`);
* :func:`grid_convergence`: ``l*_grid`` and LDE-MPC's ``J^tr`` on several plain grids;
* :func:`wait_or_leave`: the exact grid decision behind the paper's ``N = 9`` result.

Each step writes its CSV and PNG files and returns what the report
(:mod:`finite_empc.paper.report`) says about it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._performance import transient_performance
from ..dp import solve
from ..models import harmonic_oscillator, oscillator_initial_states
from ..mpc import PAPER_SCHEMES, closed_loop, horizon_sweep
from ..orbits import optimal_orbit, orbit_costs
from ._text import spans
from .data import (
    PAPER_HORIZONS,
    PAPER_LSTAR,
    PAPER_P_STAR,
    PAPER_SS_HORIZON,
    PAPER_T0,
    paper_by_horizon,
    paper_series,
)

if TYPE_CHECKING:
    from .refined import RefinedStudy
    from .run import Run

__all__ = ["WAIT_HORIZON", "wait_or_leave", "PeriodFigure", "fig_optimal_period_length", "OscillatorStudy",
           "oscillator_study", "GridConvergence", "grid_convergence"]

#: The horizon where the paper's undiscounted MPC leaves x0^1 (Fig. 'aap') and the exact grid optimum waits.
WAIT_HORIZON = 9
#: Seconds per certified ``l^p`` (Fig. 'optimal_period_length'): p = 1..8 need at most 8 s each; p = 13 took
#: 39-55 s alone and reached gap 9.5e-7 within 60 s inside the ``--certify`` run on a slow machine; with the
#: warm-started node LPs (session 11) p = 14 took 54 s, p = 16, 17, 19 144-188 s with both cores busy.
PERIOD_TIME_LIMIT = 240.0
#: ... except at these periods (``--certify-long``, :data:`finite_empc.paper.run.CERTIFY_LONG_PERIODS`), which get
#: ``(seconds, nodes)`` instead of PERIOD_TIME_LIMIT and 100,000 nodes: p = 15 ended at gap 3.0e-3 after 180 s
#: (session 11); in session 16, with the other core busy, it ended at 100,001 nodes and gap 3.8e-4 after 245 s, and
#: with 400,000 nodes allowed it was certified in 280 s (gap 4.2e-10). p = 20 ended at gap 1.5e-2 after 180 s
#: (session 11); in session 17 it was certified in 1,108 s with 352,005 nodes (gap 4.7e-10, peak 5.0 GB; the test
#: suite ran beside it for 5 of those minutes).
PERIOD_LIMITS = {15: (900.0, 400_000), 20: (2400.0, 1_000_000)}


def wait_or_leave(system, solution, i: int, N: int):
    """At state index ``i``, horizon ``N``, step 0: the best move that waits (self-loop) vs the best that leaves.

    Returns ``(margin, wait_head, leave_head)``: ``margin`` = best leaving
    candidate minus best waiting candidate (:meth:`Solution.row_candidates`
    units; > 0 means waiting is the exact optimum), and the next-state indices
    of the two best moves (``None`` where no such move exists).
    """
    positions, cand = solution.row_candidates(i, N)
    heads = system.heads[positions]
    best = {}
    for name, mask in (("wait", heads == i), ("leave", heads != i)):
        best[name] = (float(cand[mask].min()), int(heads[mask][np.argmin(cand[mask])])) if mask.any() else None
    margin = best["leave"][0] - best["wait"][0] if best["wait"] and best["leave"] else float("nan")
    return margin, *(best[k][1] if best[k] else None for k in ("wait", "leave"))


# ------------------------------------------------------------------ Fig. 'optimal_period_length'
@dataclass(frozen=True)
class PeriodFigure:
    """What :func:`fig_optimal_period_length` found: ``l^p`` on the grid for ``p = 1..max_period``."""

    spacing: float
    n_states: int
    n_transitions: int
    max_period: int
    elapsed: float
    costs: tuple  # l^p_grid, p = 1..max_period
    paper: dict  # {p: the paper's l^p}
    best: int  # least p attaining the minimum
    at_min: bool  # every multiple of p* attains the minimum
    gap: float  # l^{p*}_grid - the paper's l^{p*}
    certified: dict = None  # {p: (value, bound, gap, certified, nodes, seconds)} of the certified continuous l^p
    local: tuple = None  # continuous l^p, p = 1..max_period, local optima (continuous.orbit_costs)
    local_violation: float = 0.0  # the largest periodicity defect or box violation of those laps
    local_seconds: float = 0.0
    exact_upper: dict = None  # {p: (mean, margin, proven)}: the exact orbit of the local lap where it beats the paper
    storage: tuple = None  # (bound, l_star, gap, certified, leaves, seconds, fitted): l^p >= bound for every p


def fig_optimal_period_length(run: Run) -> PeriodFigure:
    """Fig. 'optimal_period_length' into ``run``: ``optimal_period_length.csv`` and its PNG."""
    q = run.settings
    t = time.perf_counter()
    s = harmonic_oscillator(q["period_spacing"], orbit_points=False)
    P = q["max_period"]
    run.say(f"Fig. optimal_period_length: l^p for p = 1..{P} on a {s.n_states}-state grid (spacing {q['period_spacing']})")
    oc = orbit_costs(s, P)
    costs = [float(c) for c in oc.mean_costs]
    paper = paper_series("optimal_period_length")["l_p"]
    pp = dict(zip([int(p) for p in paper[0]], paper[1]))
    local, certified = continuous_period_costs(run, s, oc, q.get("certified_periods", ()))
    lc = None if local is None else [float(v) for v in local[0].mean_costs]
    exact = {} if lc is None else _exact_upper(local[0], {p: pp[p] for p in pp if p <= P and lc[p - 1] < pp[p] - 1e-6})
    storage = certified_storage(run, fit=q.get("storage_fit", False))
    lower = None if storage is None or not storage[3] else storage[0]
    run.write_csv("optimal_period_length.csv", ["p", "l_p_grid", "l_p_paper", "l_p_local", "l_p_lower_bound"],
                  [(p, c, pp.get(p), None if lc is None else lc[p - 1], lower) for p, c in zip(oc.periods, costs)])
    if run.plt is not None:
        from ..plot import plot_orbit_costs

        run.save(plot_orbit_costs(oc.periods, costs, paper=paper, local=lc), "optimal_period_length.png")
    run.write_csv("optimal_period_length_certified.csv", ["p", "value", "bound", "gap", "certified", "nodes",
                                                          "seconds", "l_p_grid", "l_p_paper"],
                  [(p, *v, costs[p - 1] if p <= P else None, pp.get(p)) for p, v in certified.items()])
    best = next(int(p) for p, c in zip(oc.periods, costs) if c <= min(costs) + 1e-12)
    multiples = [p for p in oc.periods if p % PAPER_P_STAR == 0]
    at_min = all(abs(costs[p - 1] - min(costs)) <= 1e-12 for p in multiples)
    gap = costs[PAPER_P_STAR - 1] - pp[PAPER_P_STAR] if P >= PAPER_P_STAR else float("nan")
    return PeriodFigure(q["period_spacing"], s.n_states, s.n_transitions, P, time.perf_counter() - t, tuple(costs), pp,
                        best, at_min, gap, certified, None if lc is None else tuple(lc),
                        0.0 if local is None else local[0].max_violation, 0.0 if local is None else local[1], exact,
                        storage)


def certified_storage(run: Run, *, fit: bool = False):
    """``(bound, l_star, gap, certified, leaves, seconds, fitted)``: a lower bound on ``l^p`` for every ``p`` at once.

    :func:`finite_empc.continuous.storage.storage_function` on the exact 6-periodic lap of
    :data:`~finite_empc.models.OSCILLATOR_REFINED_ORBIT` (inputs from the dynamics, clipped to the box; the last
    input solved exactly). ``fit=False``: the stored degree-6 ``lambda``
    (:func:`~finite_empc.continuous.storage.oscillator_storage_coefficients`), proven again here (seconds) with
    ``tolerance=OSCILLATOR_STORAGE_TOLERANCE`` (a gap below ``1e-10``);
    ``fit=True`` (the run setting ``"storage_fit"``; neither the default run nor ``--certify`` sets it): fitted
    from scratch (minutes; up to 60 cutting-plane rounds), the stored coefficients if that fit ends without a
    proof (``fitted`` then False). None without CasADi.
    """
    from ..continuous import optimal_periodic_orbit, oscillator_model
    from ..continuous.storage import OSCILLATOR_STORAGE_TOLERANCE, oscillator_storage_coefficients, storage_function
    from ..models import OSCILLATOR_REFINED_ORBIT

    m = oscillator_model()
    try:
        orbit = optimal_periodic_orbit(m, PAPER_P_STAR, seeds=[OSCILLATOR_REFINED_ORBIT])
    except ImportError:  # pragma: no cover - casadi is in the refine and test extras
        return None
    run.say("Fig. optimal_period_length: a polynomial storage (degree 6) for a lower bound on every l^p"
            + (", fitted from scratch" if fit else ", stored coefficients proven again"))
    st = None
    if fit:
        try:
            st = storage_function(m, orbit, tolerance=OSCILLATOR_STORAGE_TOLERANCE,
                                  progress=lambda i, margin, status: run.say(f"  storage round {i}: {status}"))
        except ImportError:  # pragma: no cover - scipy is in the refine and test extras
            st = None
        if st is None or not st.certified:
            run.say("  the fit did not complete a proof; proving the stored coefficients instead")
            fit, st = False, None
    if st is None:
        st = storage_function(m, orbit, coefficients=oscillator_storage_coefficients(),
                              tolerance=OSCILLATOR_STORAGE_TOLERANCE)
    return st.bound, st.l_star, st.gap, st.certified, st.leaves, st.seconds, fit


def _exact_upper(local, paper) -> dict:
    """``{p: (mean cost, margin, proven)}`` for the local laps of the periods in ``paper`` (``{p: l^p of the paper}``).

    :func:`~finite_empc.continuous.certificate.exact_orbit` closes each lap exactly through its last input
    (well-conditioned at every period); ``proven`` compares in exact arithmetic: the orbit lies inside the boxes
    and its exact mean cost is below the paper's value.
    """
    from fractions import Fraction

    from ..continuous import oscillator_model
    from ..continuous.certificate import exact_orbit

    m = oscillator_model()
    boxes = (m.state_lo, m.state_hi, m.input_lo, m.input_hi)
    out = {}
    for p, value in paper.items():
        lap = local.orbits[p - 1]
        _, _, mean, margin = exact_orbit(m.structure, lap.inputs, boxes, x0=lap.states[0])
        out[p] = (float(mean), float(margin), margin >= 0 and mean < Fraction(value))
    return out


def continuous_period_costs(run: Run, grid, grid_costs, periods) -> tuple:
    """Continuous ``l^p``: local for every period of ``grid_costs``, certified for ``periods``.

    ``((PeriodCosts, seconds) or None, {p: (value, bound, gap, certified, nodes, seconds)})``; ``(None, {})``
    without CasADi. The local chain (:func:`finite_empc.continuous.orbit_costs`, seeded by the grid's best
    walks and by shorter laps) and the certified periods
    (``optimal_periodic_orbit(..., solver="global")``; multiples of ``p*`` seeded with
    :data:`finite_empc.models.OSCILLATOR_REFINED_ORBIT`) share one process per core.
    """
    periods = list(periods)
    try:
        from ..continuous._ops import require_casadi

        require_casadi()
    except ImportError:  # pragma: no cover - casadi is in the refine and test extras
        return None, {}
    tasks = [("local", len(grid_costs.periods))] + [("certified", p) for p in sorted(periods, reverse=True)]
    jobs = run.workers(len(tasks))
    run.say(f"Fig. optimal_period_length: continuous l^p, local for p = 1..{len(grid_costs.periods)}"
            + (f", certified for p = {spans(periods)}" if periods else "") + f" on {jobs} process(es)")
    _PERIOD_WORK.update(grid=grid, grid_costs=grid_costs)
    try:
        found = run.map(_period_task, tasks, jobs, "continuous l^p", "tasks")
    finally:
        _PERIOD_WORK.clear()
    return found[0], {p: found[tasks.index(("certified", p))] for p in periods}


#: What the period workers read (set before they fork, cleared after).
_PERIOD_WORK: dict = {}


def _period_task(task):
    kind, p = task
    if kind == "certified":
        return _certified_period(p)
    from ..continuous import orbit_costs as continuous_orbit_costs
    from ..continuous import oscillator_model

    t = time.perf_counter()
    pc = continuous_orbit_costs(oscillator_model(), p, grid=_PERIOD_WORK["grid"], grid_costs=_PERIOD_WORK["grid_costs"])
    return pc, time.perf_counter() - t


def _certified_period(p: int) -> tuple:
    """``(value, bound, gap, certified, nodes, seconds)`` of the certified ``l^p`` (runs in a worker)."""
    from ..continuous import optimal_periodic_orbit, oscillator_model
    from ..models import OSCILLATOR_REFINED_ORBIT

    t = time.perf_counter()
    seeds = [np.vstack([OSCILLATOR_REFINED_ORBIT] * (p // PAPER_P_STAR))] if p % PAPER_P_STAR == 0 else None
    seconds, nodes = PERIOD_LIMITS.get(p, (PERIOD_TIME_LIMIT, None))
    limits = {"time_limit": seconds} if nodes is None else {"time_limit": seconds, "max_nodes": nodes}
    o = optimal_periodic_orbit(oscillator_model(), p, solver="global", seeds=seeds, **limits)
    return o.l_star, o.bound, o.gap, o.certified, o.nodes, time.perf_counter() - t


# ------------------------------------------------------------------ Figs. 'ss', 'aap', 'tp' on the grid
@dataclass(frozen=True)
class OscillatorStudy:
    """What :func:`oscillator_study` found on the main grid (``J_av - l*`` and ``J^tr`` against ``l*_grid``).

    ``loops`` maps each initial state of Fig. 'ss' to ``(J_av - l*, period,
    transient_length)`` of its undiscounted closed loop; ``excess`` and
    ``transient`` map ``(scheme, N)`` to ``J_av - l*`` and ``J^tr`` (NaN where
    ``N < p*`` for p*-step MPC); ``paper_aap`` and ``paper_tp`` are the paper's
    ``{scheme: {N: value}}``.
    """

    aligned: bool
    spacing: tuple
    n_states: int
    n_transitions: int
    elapsed: float
    period: int
    l_star: float
    unique: bool
    orbit_distance: float  # farthest paper orbit point from the grid orbit
    refined_l_star: float | None
    loops: dict
    stays: list  # N where undiscounted MPC stays at x0^1 forever
    paper_stays: list
    lde_optimal: list  # N where LDE-MPC reaches the optimal grid orbit
    lde_missed: list  # N >= 15 where it does not
    pstep_optimal: list
    tp_deviation: dict  # {N >= 15: |J^tr_lin - paper|}
    lde_best: list  # N >= 14 where LDE-MPC has the least J^tr of the three schemes
    wait_margin: float  # wait_or_leave at x0^1, N = WAIT_HORIZON
    excess: dict
    transient: dict
    paper_aap: dict
    paper_tp: dict
    refined: RefinedStudy | None


def oscillator_study(run: Run) -> OscillatorStudy:
    """Figs. 'ss', 'aap', 'tp' on the main grid into ``run`` (``ss.csv``, ``aap_tp.csv``, PNGs), then the refined loops."""
    q = run.settings
    t0 = time.perf_counter()
    run.say(f"oscillator: building the grid (spacing {q['spacing']})")
    s = harmonic_oscillator(q["spacing"], orbit_points=q["aligned"])
    starts = oscillator_initial_states()
    x0 = {k: s.locate(v) for k, v in starts.items()}
    run.say(f"oscillator: {s.n_states} states, {s.n_transitions} transitions; optimal orbit")
    orbit = optimal_orbit(s, reachable_from=x0["x0^1"])
    lstar = float(orbit.l_star)
    try:
        from ..continuous import optimal_periodic_orbit, oscillator_model

        ref = optimal_periodic_orbit(oscillator_model(), orbit.period, grid=s, orbit=orbit)
    except ImportError:
        ref = None
    n_max = max(PAPER_HORIZONS)
    run.say(f"oscillator: DP to N = {n_max} (undiscounted and linear)")
    sols = {d: solve(s, n_max, d) for d in ("undiscounted", "linear")}
    run.say(f"oscillator: closed loops of the three schemes, N = {PAPER_HORIZONS[0]}..{n_max}")
    tab = horizon_sweep(s, x0["x0^1"], PAPER_HORIZONS, PAPER_SCHEMES, l_star=orbit, T0=PAPER_T0, p=PAPER_P_STAR,
                        solutions=sols.values())
    loops = {k: closed_loop(s, x0[k], horizon=PAPER_SS_HORIZON, discount="undiscounted", steps=60,
                            solution=sols["undiscounted"], l_star=orbit)
             for k in ("x0^1", "x0^2", "x0^3")}
    elapsed = time.perf_counter() - t0
    orbit_xy = s.points[[s.index(v) for v in orbit.states]]

    # Fig. 'ss'
    rows = []
    for k, cl in loops.items():
        for t, x in enumerate(cl.states):
            rows.append((k, t, *s.points[s.index(x)]))
    rows += [("orbit", t, *xy) for t, xy in enumerate(orbit_xy)]
    run.write_csv("ss.csv", ["series", "t", "x1", "x2"], rows)
    if run.plt is not None:
        from ..plot import plot_trajectories

        ax = plot_trajectories([s.points[[s.index(x) for x in cl.states]] for cl in loops.values()],
                               [f"from $x_0^{k[-1]}$" for k in loops], orbit_xy, box=1.05)
        ax.set_title(f"undiscounted MPC, N = {PAPER_SS_HORIZON}")
        run.save(ax, "ss.png")
    paper_orbit = np.array(paper_series("ss")["orbit"]).T
    dist = max(float(np.abs(orbit_xy - p).max(axis=1).min()) for p in paper_orbit)

    # Figs. 'aap' and 'tp'
    names = [name for name, *_ in PAPER_SCHEMES]
    aap, tp = paper_series("aap"), paper_series("tp")
    aap_by, tp_by = paper_by_horizon("aap"), paper_by_horizon("tp")
    table = {(str(r["scheme"]), int(r["horizon"])): r for r in tab}
    excess = {key: float(r["excess"]) for key, r in table.items()}
    transient = {key: float(r["transient"]) for key, r in table.items()}
    out_rows = []
    for N in PAPER_HORIZONS:
        row = [N]
        for key in names:
            row += [excess[(key, N)], aap_by[key].get(N), transient[(key, N)], tp_by[key].get(N)]
        out_rows.append(row)
    header = ["N"] + [f"{k}_{q_}" for k in names for q_ in ("Jav_minus_lstar", "Jav_paper", "Jtr", "Jtr_paper")]
    run.write_csv("aap_tp.csv", header, out_rows)
    if run.plt is not None:
        from ..plot import plot_sweep

        series = {k: (list(PAPER_HORIZONS), [excess[(k, N)] for N in PAPER_HORIZONS]) for k in names}
        run.save(plot_sweep(series, r"$J_\infty^{\mathrm{av}}(x_0^1,\mu) - \ell^\star_{\mathrm{grid}}$",
                            paper={k: aap[k] for k in names}), "aap.png")
        series = {k: (list(PAPER_HORIZONS), [transient[(k, N)] for N in PAPER_HORIZONS]) for k in names}
        run.save(plot_sweep(series, r"$J^{\mathrm{tr}}(x_0^1,\mu)$", paper={k: tp[k] for k in names}), "tp.png")

    stay = float(s.state_costs[x0["x0^1"]]) - lstar
    lde_optimal = [N for N in PAPER_HORIZONS if abs(excess[("linear", N)]) <= 1e-9]
    tp_deviation = {N: abs(transient[("linear", N)] - tp_by["linear"][N]) for N in range(15, n_max + 1)}
    refined = None
    if ref is not None:
        from .refined import refined_oscillator

        refined = refined_oscillator(run, s, sols, ref, starts)
    return OscillatorStudy(
        aligned=q["aligned"], spacing=tuple(s.spacing), n_states=s.n_states, n_transitions=s.n_transitions,
        elapsed=elapsed, period=orbit.period, l_star=lstar, unique=orbit.unique, orbit_distance=dist,
        refined_l_star=None if ref is None else ref.l_star,
        loops={k: (float(cl.excess_average_cost), cl.period, cl.transient_length) for k, cl in loops.items()},
        stays=[N for N in PAPER_HORIZONS if abs(excess[("undiscounted", N)] - stay) < 1e-9],
        paper_stays=[N for N in PAPER_HORIZONS if N == 3 or (N >= 15 and N % PAPER_P_STAR == 3)],
        lde_optimal=lde_optimal, lde_missed=[N for N in range(15, n_max + 1) if N not in lde_optimal],
        pstep_optimal=[N for N in PAPER_HORIZONS if abs(excess[("pstep", N)]) <= 1e-9],  # NaN for N < p*
        tp_deviation=tp_deviation,
        lde_best=[N for N in range(14, n_max + 1)
                  if transient[("linear", N)] <= min(transient[("undiscounted", N)], transient[("pstep", N)]) + 1e-12],
        wait_margin=wait_or_leave(s, sols["undiscounted"], x0["x0^1"], WAIT_HORIZON)[0],
        excess=excess, transient=transient, paper_aap=aap_by, paper_tp=tp_by, refined=refined)


# ------------------------------------------------------------------ grid convergence
@dataclass(frozen=True)
class GridConvergence:
    """What :func:`grid_convergence` found: one row per plain grid.

    Each row: ``(spacing, states, transitions, p*_grid, l*_grid, N in 15..50
    where LDE-MPC misses the grid optimum, max |J^tr - paper| with l*_grid,
    the same with the paper's l*, seconds)``.
    """

    rows: tuple


def grid_convergence(run: Run) -> GridConvergence | None:
    """``l*_grid`` and the paper's checks on several plain grids: does the disagreement shrink? (None: no grids)."""
    spacings = run.settings["convergence"]
    if not spacings:
        return None
    n_max = max(PAPER_HORIZONS)
    tpl = paper_by_horizon("tp")["linear"]
    lde = [scheme for scheme in PAPER_SCHEMES if scheme[0] == "linear"]
    rows = []
    t_start = time.perf_counter()
    for k, h in enumerate(spacings, 1):
        t = time.perf_counter()
        run.say(f"grid convergence: plain grid spacing {h}")
        s = harmonic_oscillator(h, orbit_points=False)
        x1 = s.locate(oscillator_initial_states()["x0^1"])
        orbit = optimal_orbit(s, reachable_from=x1)
        lin = solve(s, n_max, "linear")
        tab = horizon_sweep(s, x1, range(15, n_max + 1), lde, l_star=orbit, T0=PAPER_T0, p=PAPER_P_STAR,
                            solutions=[lin])
        bad = [int(r["horizon"]) for r in tab if abs(float(r["excess"])) > 1e-9]
        lstar = float(orbit.l_star)
        dev = max(abs(float(r["transient"]) - tpl[int(r["horizon"])]) for r in tab)
        # J^tr against the paper's l* instead of l*_grid: the sum of J_T - T l* is that of J_T - T l*_grid plus
        # that of T (l*_grid - l*), i.e. J^tr of a loop that costs l*_grid at every step, measured against l*
        shift = transient_performance(s.arithmetic, lambda T, c=lstar: T * c, PAPER_LSTAR, PAPER_T0, PAPER_P_STAR)
        dev_true = max(abs(float(r["transient"]) + shift - tpl[int(r["horizon"])]) for r in tab)
        rows.append((max(s.spacing), s.n_states, s.n_transitions, orbit.period, lstar, len(bad), dev, dev_true,
                     time.perf_counter() - t))
        del lin, s
        run.progress("grid convergence", k, len(spacings), t_start, "grids")
    return GridConvergence(tuple(rows))
