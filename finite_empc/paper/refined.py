"""Figs. 'tp', 'aap' and 'ss' from continuous closed loops seeded by the grid.

:func:`refined_oscillator` runs :func:`finite_empc.continuous.closed_loop`
(IPOPT with exact derivatives, every step seeded by the grid's optimal open
loops) from x0^1 for the horizons of ``QUALITY[...]["refine"]`` (in parallel,
one process per core), compares the grid's best waiting and leaving plans at
the paper's ``N = 9`` in the continuous problem
(:func:`finite_empc.continuous.solve_ocp`), and repeats Fig. 'ss' from x0^2.
These are local optima: the report says so.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..continuous import closed_loop as continuous_closed_loop
from ..continuous import oscillator_model, solve_ocp
from ..mpc import PAPER_SCHEMES
from .data import (
    PAPER_HORIZONS,
    PAPER_P_STAR,
    PAPER_SS_HORIZON,
    PAPER_T0,
    paper_by_horizon,
    paper_series,
)
from .oscillator import WAIT_HORIZON, wait_or_leave

if TYPE_CHECKING:
    from .run import Run

__all__ = ["WAIT_DISTANCE", "certify_wait_or_leave", "REFINE_SPREAD", "REFINE_HORIZONS", "REFINE_SHIFT", "REFINE_STEPS",
           "SS_NEAR", "SS_MAX_PERIOD", "RefinedStudy", "refined_oscillator"]

#: Seeds of the refined closed loops: the grid plans of horizons N-6..N+6 (one period p* either side) ...
REFINE_SPREAD = PAPER_P_STAR
#: ... and of the multiples of p* = 6 (a plan of horizon k p*, continued, starts in another phase).
REFINE_HORIZONS = range(PAPER_P_STAR, max(PAPER_HORIZONS) + 1, PAPER_P_STAR)
#: Steps of each refined closed loop: J^tr needs T <= 30; J_av is estimated from the last p* steps.
REFINE_STEPS = 42
#: Every solve is also seeded by the previous plan shifted (what a warm-started NLP solver has). Measured (session
#: 13, the 143 loops of the default grid): with it LDE N = 7 and undiscounted N = 13, 19 reach the certified loops
#: (J^tr 2.418045 -> 2.257053, 1.974756 -> 1.865165, 2.657966 -> 1.865173), no loop moves away from a certified one,
#: and every other J^tr stays within 1e-6. Cost: the 143 loops one after the other on one core 159 s instead of 118 s.
REFINE_SHIFT = True
#: A refined loop from x0^2 whose final states are within this distance of the optimal orbit "reaches" it.
SS_NEAR = 0.05
#: The longest period looked for at the end of a refined loop of Fig. 'ss'.
SS_MAX_PERIOD = 12

#: The certified N = 9 verdict: plans whose first input is this far (max norm) from the optimum's compete.
WAIT_DISTANCE = 1e-3

#: What the refined closed-loop workers read (set before the worker processes fork, cleared after).
_REFINE_WORK: dict = {}


def _refine_task(task):
    """One refined closed loop from x0^1 (runs in a worker): J^tr, J_av - l* and bookkeeping."""
    key, N = task
    w = _REFINE_WORK
    disc, apply, sol, spread_steps = w["setups"][key]
    ref = w["ref"]
    cl = continuous_closed_loop(w["model"], w["x1"], N, disc, REFINE_STEPS, apply=apply, grid=w["s"], solution=sol,
                                l_star=ref.l_star, spread=REFINE_SPREAD, horizons=REFINE_HORIZONS,
                                spread_steps=spread_steps, shift=REFINE_SHIFT)
    p = PAPER_P_STAR
    jav = cl.average_cost(p) - ref.l_star
    settle = abs(float(np.mean(cl.costs[-2 * p:-p])) - ref.l_star - jav)
    own = f"grid horizon {N}"  # the grid plan of the loop's own horizon; another seed winning is a reseed
    reseeded = sum(1 for r in cl.records if r.seed != own)
    failures = sum(1 for r in cl.records if r.status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"))
    return (cl.transient_performance(PAPER_T0, p), jav, settle, cl.solves, reseeded, failures, cl.max_violation)


def _distance(states, orbit_states) -> np.ndarray:
    """Euclidean distance of each state to the nearest point of an orbit's lap."""
    X, P = np.asarray(states, dtype=float), np.asarray(orbit_states, dtype=float)
    return np.sqrt(((X[:, None, :] - P[None, :, :]) ** 2).sum(axis=2)).min(axis=1)


@dataclass(frozen=True)
class RefinedStudy:
    """What :func:`refined_oscillator` found.

    ``results`` maps ``(scheme, N)`` to ``(J^tr, paper J^tr, J_av - l*, paper
    J_av - l*)`` (paper values None where the paper has none); ``schemes`` is
    the order of the schemes; ``off`` maps a scheme to the ``N`` where J^tr is
    off the paper's by more than 1e-4; ``plans`` maps ``"waits"``/``"leaves"``
    to the refined value of the grid's best such plan at x0^1, ``N = 9``
    (``leaves``: the leaving seed still leaves after refinement); ``ss`` maps a
    seed setting to ``(J_av - l*, farthest final state from the optimal orbit,
    from x0^1, period or None)`` of Fig. 'ss' from x0^2.
    """

    l_star: float
    elapsed: float
    n_loops: int
    max_settle: float  # largest change of the J_av estimate from the window before
    schemes: tuple
    results: dict
    lde_deviation: float  # max |J^tr - paper| of LDE-MPC for N >= 15 ...
    lde_worst: int | None  # ... and where
    off: dict
    jav_lde: list  # J_av - l* of LDE-MPC and p*-step MPC for N >= 15 ...
    jav_paper: list  # ... and the paper's
    plans: dict
    margin: float
    leaves: bool
    ss: dict
    certified: dict | None = None  # the certified N = 9 verdict (certify_wait_or_leave)
    grid_margin: float = float("nan")  # the grid's best leaving minus best waiting candidate at N = 9


def certify_wait_or_leave(model, x1, seeds, time_limit: float = 60.0) -> dict:
    """The certified answer to the paper's ``N = 9`` question: does undiscounted MPC wait at ``x0^1``?

    The certified global optimum of the horizon-``WAIT_HORIZON`` problem
    (:func:`finite_empc.continuous.solve_ocp` with ``solver="global"``) and
    its first input; then the certified margin
    (:func:`finite_empc.continuous.certify.first_input_margin`) of the plans
    whose first input is at least :data:`WAIT_DISTANCE` away from the
    optimum's. ``waits``: the optimum's first input keeps ``x0^1`` fixed (to
    1e-9); ``determined``: the margin is proven at least its tie tolerance.
    """
    from ..continuous.certify import first_input_margin

    t0 = time.perf_counter()
    plan = solve_ocp(model, x1, WAIT_HORIZON, "undiscounted", solver="global", seeds=seeds, time_limit=time_limit)
    s = model.structure
    wait_input = np.linalg.solve(s.B, np.asarray(x1) - s.A @ np.asarray(x1))
    tm = first_input_margin(model, x1, WAIT_HORIZON, "undiscounted", plan.inputs[0], WAIT_DISTANCE,
                            value=plan.value, time_limit=time_limit)
    return dict(value=plan.value, bound=plan.bound, gap=plan.gap, certified=plan.certified, nodes=plan.nodes + tm.nodes,
                waits=bool(np.abs(plan.states[1] - np.asarray(x1)).max() <= 1e-9),
                first_input=plan.inputs[0].tolist(), wait_input=wait_input.tolist(), margin=tm.margin,
                determined=tm.certified and plan.certified, distance=WAIT_DISTANCE,
                elapsed=time.perf_counter() - t0)


def refined_oscillator(run: Run, s, sols, ref, starts) -> RefinedStudy:
    """Figs. 'tp', 'aap' and 'ss' from continuous closed loops seeded by the grid (IPOPT, local optima).

    ``s``: the grid; ``sols``: its solutions by discount; ``ref``: the
    refined optimal orbit; ``starts``: the initial states. Writes
    ``tp_aap_refined.csv``, ``tp_refined.png`` and ``ss_refined.csv``.
    """
    q = run.settings["refine"]
    t0 = time.perf_counter()
    x1 = starts["x0^1"]
    tp = paper_series("tp")
    tp_by, aap_by = paper_by_horizon("tp"), paper_by_horizon("aap")
    # p-step MPC re-plans every p* steps, so its few solves all get the spread seeds; the 1-step schemes
    # get them at the first solve, where the closed loop picks its basin (checked against seeds at every
    # step for N = 2..35 undiscounted and N = 2..19 linear, see docs/refine.md)
    schemes = {name: (disc, ref.period if apply == "p*" else apply) for name, disc, apply in PAPER_SCHEMES}
    setups = {key: (schemes[key][0], schemes[key][1], sols[schemes[key][0]], None if schemes[key][1] > 1 else 1)
              for key in q}
    tasks = sorted(((key, N) for key in setups for N in q[key]), key=lambda t: -t[1])  # long ones first
    jobs = run.workers(len(tasks))
    run.say(f"refined closed loops: {len(tasks)} loops (LDE, p*-step, undiscounted) on {jobs} process(es)")
    model = oscillator_model()
    _REFINE_WORK.update(s=s, ref=ref, x1=x1, setups=setups, model=model)
    try:
        out = dict(zip(tasks, run.map(_refine_task, tasks, jobs, "refined closed loops", "loops")))
    finally:
        _REFINE_WORK.clear()
    rows, res = [], {}
    for key in setups:
        for N in q[key]:
            jtr, jav, settle, solves, reseeded, failures, viol = out[(key, N)]
            pt = tp_by[key].get(N)
            pa = aap_by[key].get(N)
            res[(key, N)] = (jtr, pt, jav, pa)
            rows.append((key, N, jtr, pt, jav, settle, pa, solves, reseeded, failures, viol))
    run.write_csv("tp_aap_refined.csv", ["scheme", "N", "Jtr_refined", "Jtr_paper", "Jav_minus_lstar_refined",
                                          "Jav_window_change", "Jav_paper", "solves", "reseeded_steps",
                                          "solver_failures", "max_violation"], rows)
    if run.plt is not None:
        from ..plot import plot_sweep

        series = {k: ([N for (kk, N) in res if kk == k], [res[(k, N)][0] for (kk, N) in res if kk == k])
                  for k in setups}
        run.save(plot_sweep(series, r"$J^{\mathrm{tr}}(x_0^1,\mu)$, refined continuous loops",
                            paper={k: tp[k] for k in setups}), "tp_refined.png")

    lde = {N: abs(v[0] - v[1]) for (k, N), v in res.items() if k == "linear" and N >= 15 and v[1] is not None}
    lde_dev, lde_N = (max(lde.values()), max(lde, key=lde.get)) if lde else (float("nan"), None)
    off = {key: [N for (k, N), v in res.items() if k == key and v[1] is not None and abs(v[0] - v[1]) > 1e-4]
           for key in schemes}
    jav_lde = [v[2] for (k, N), v in res.items() if k in ("linear", "pstep") and N >= 15]
    jav_paper = [v[3] for (k, N), v in res.items() if k in ("linear", "pstep") and N >= 15 and v[3] is not None]
    # the paper's N = 9 undiscounted result: the grid's best plan that waits at x0^1 vs its best plan that leaves
    i1 = s.locate(x1)
    grid_margin, wait_head, leave_head = wait_or_leave(s, sols["undiscounted"], i1, WAIT_HORIZON)
    plans = {}
    for name, h in (("waits", wait_head), ("leaves", leave_head)):
        path = [s.states[i1]] + list(sols["undiscounted"].open_loop(s.states[h], WAIT_HORIZON - 1).states)
        seed = (s.points[[s.index(x) for x in path]], s.path_inputs(path))
        plans[name] = solve_ocp(model, x1, WAIT_HORIZON, "undiscounted", seeds=[seed])
    margin = plans["leaves"].value - plans["waits"].value
    leaves = bool(np.abs(plans["leaves"].states[1] - x1).max() > 1e-6)
    certified = certify_wait_or_leave(model, x1, [plans["waits"], plans["leaves"]])
    # Fig. 'ss' from x0^2: grid seeds, and grid plus shifted seeds (as a warm-started NLP solver would have)
    ss, ss_rows = {}, []
    if PAPER_SS_HORIZON in q["undiscounted"]:
        for name, kw in (("grid seeds", dict(spread=REFINE_SPREAD, horizons=REFINE_HORIZONS, spread_steps=1,
                                             shift=False)),
                         ("grid + shifted seeds", dict(shift=True))):
            cl = continuous_closed_loop(model, starts["x0^2"], PAPER_SS_HORIZON, "undiscounted", 60, grid=s,
                                        solution=sols["undiscounted"], l_star=ref.l_star, **kw)
            X = cl.states
            period = next((p for p in range(1, SS_MAX_PERIOD + 1) if np.abs(X[-1] - X[-1 - p]).max() < 1e-6), None)
            ss[name] = (cl.average_cost(PAPER_P_STAR) - ref.l_star,
                        float(_distance(X, ref.states)[-PAPER_P_STAR:].max()),
                        float(np.abs(X[-PAPER_P_STAR:] - x1).max()), period)
            ss_rows += [(name, t, *xy) for t, xy in enumerate(X)]
        run.write_csv("ss_refined.csv", ["seeds", "t", "x1", "x2"], ss_rows)
    return RefinedStudy(
        l_star=ref.l_star, elapsed=time.perf_counter() - t0, n_loops=len(rows), max_settle=max(r[5] for r in rows),
        schemes=tuple(setups), results=res, lde_deviation=lde_dev, lde_worst=lde_N, off=off, jav_lde=jav_lde,
        jav_paper=jav_paper, plans={k: v.value for k, v in plans.items()}, margin=margin, leaves=leaves, ss=ss,
        certified=certified, grid_margin=grid_margin)
