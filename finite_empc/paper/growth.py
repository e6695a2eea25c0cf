"""Fig. 'conv_speed': economic growth, ``J_av - l*`` of LDE-MPC and undiscounted MPC over ``N``.

:func:`fig_conv_speed` runs the closed loops on a graded grid up to
``N = 10^4`` (log-log slope of LDE-MPC) and, for small ``N``, refined
continuous closed loops seeded by the grid (:func:`refined_growth`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..dp import solve
from ..models import GROWTH_STEADY_STATE, economic_growth
from ..mpc import closed_loop
from .data import paper_by_horizon, paper_series

if TYPE_CHECKING:
    from .run import Run

__all__ = ["GROWTH_REFINE_MAX_N", "GROWTH_REFINE_MAX_N_UNDISCOUNTED", "GrowthFigure", "fig_conv_speed",
           "RefinedGrowth", "refined_growth"]

#: Refined growth loops: LDE-MPC for the paper's N up to this (the dense SLSQP costs about 8 s per loop
#: at N = 54 and 44 s at N = 92, where 60 steps no longer settle to 1e-7).
GROWTH_REFINE_MAX_N = 27
#: Undiscounted refined loops only while J_av - l* is far above the local solver's accuracy (about 1e-11).
GROWTH_REFINE_MAX_N_UNDISCOUNTED = 6


@dataclass(frozen=True)
class RefinedGrowth:
    """What :func:`refined_growth` found: ratios ours/paper of ``J_av - l*`` per discount."""

    elapsed: float
    linear_ratios: tuple
    undiscounted_ratios: tuple
    max_change: float  # largest change of the stage cost over the last step


@dataclass(frozen=True)
class GrowthFigure:
    """What :func:`fig_conv_speed` found.

    ``linear`` and ``undiscounted`` map ``N`` to ``(J_av - l*, paper)``;
    ``*_ratios`` are ours/paper where both are positive; ``slope`` and
    ``paper_slope`` are LDE-MPC's log-log slopes over ``N >= 10``.
    """

    first_step: float
    ratio: float
    steady_state: float
    n_states: int
    n_transitions: int
    l_star: float
    elapsed: float
    linear: dict
    undiscounted: dict
    linear_ratios: tuple
    undiscounted_ratios: tuple
    slope: float
    paper_slope: float
    refined: RefinedGrowth | None


def _slope(ns, es):
    pts = [(n, e) for n, e in zip(ns, es) if n >= 10 and e > 0]
    return float(np.polyfit(np.log([p[0] for p in pts]), np.log([p[1] for p in pts]), 1)[0]) if len(pts) > 1 else float("nan")


def fig_conv_speed(run: Run) -> GrowthFigure:
    """Fig. 'conv_speed' into ``run``: ``conv_speed.csv``, its PNG and ``conv_speed_refined.csv``."""
    q = run.settings
    first_step, ratio = q["growth"]
    t = time.perf_counter()
    s = economic_growth(first_step, ratio)
    xs = GROWTH_STEADY_STATE
    lstar = -math.log(5 * xs**0.34 - xs)
    x0 = s.locate([1.0])
    paper = paper_series("conv_speed")
    NL = sorted({int(n) for n in paper["linear"][0] if n <= q["growth_max_N"]})
    NU = sorted({int(n) for n in paper["undiscounted"][0]})
    run.say(f"Fig. conv_speed: economic growth, {s.n_states} states; linear DP to N = {max(NL)}")
    lin = solve(s, max(NL), "linear")
    und = solve(s, max(NU), "undiscounted")
    el = [float(closed_loop(s, x0, horizon=N, discount="linear", steps=400, solution=lin, l_star=lstar)
                .excess_average_cost) for N in NL]
    lin_small = solve(s, GROWTH_REFINE_MAX_N, "linear")
    eu = [float(closed_loop(s, x0, horizon=N, discount="undiscounted", steps=400, solution=und, l_star=lstar)
                .excess_average_cost) for N in NU]
    del lin
    pl, pu = (paper_by_horizon("conv_speed")[k] for k in ("linear", "undiscounted"))
    rows = [("linear", N, e, pl.get(N)) for N, e in zip(NL, el)] + [("undiscounted", N, e, pu.get(N)) for N, e in zip(NU, eu)]
    run.write_csv("conv_speed.csv", ["series", "N", "Jav_minus_lstar", "paper"], rows)
    sl, psl = _slope(NL, el), _slope(NL, [pl[N] for N in NL])
    if run.plt is not None:
        from ..plot import plot_convergence

        run.save(plot_convergence({"linear": (NL, el), "undiscounted": (NU, eu)}, slopes={"linear": sl},
                                  paper={"linear": (NL, [pl[N] for N in NL]), "undiscounted": (NU, [pu[N] for N in NU])}),
                 "conv_speed.png")
    ratios = tuple(e / pl[N] for N, e in zip(NL, el) if pl[N] > 0 and e > 0)
    ratios_u = tuple(e / pu[N] for N, e in zip(NU, eu) if pu[N] > 0 and e > 0)
    refined = refined_growth(run, s, lin_small, und, lstar, pl, pu)
    return GrowthFigure(first_step, ratio, xs, s.n_states, s.n_transitions, lstar, time.perf_counter() - t,
                        {N: (e, pl[N]) for N, e in zip(NL, el)}, {N: (e, pu[N]) for N, e in zip(NU, eu)}, ratios,
                        ratios_u, sl, psl, refined)


def refined_growth(run: Run, s, lin, und, lstar, pl, pu) -> RefinedGrowth | None:
    """Fig. 'conv_speed' from continuous closed loops seeded by the grid, for small N (None without scipy).

    Writes ``conv_speed_refined.csv``.
    """
    try:
        import scipy  # noqa: F401  (the local solves need it)
    except ImportError:  # pragma: no cover - scipy is in the refine and test extras
        return None
    from ..continuous.refine import refine_closed_loop

    t = time.perf_counter()
    tasks = [(disc, sol, P, N) for disc, sol, P, top in (("linear", lin, pl, GROWTH_REFINE_MAX_N),
                                                          ("undiscounted", und, pu, GROWTH_REFINE_MAX_N_UNDISCOUNTED))
             for N in sorted(n for n in P if n <= top)]
    rows = []
    for k, (disc, sol, P, N) in enumerate(tasks, 1):
        cl = refine_closed_loop(s, [1.0], horizon=N, steps=60, discount=disc, solution=sol, l_star=lstar)
        e, change = float(cl.costs[-1] - lstar), float(abs(cl.costs[-1] - cl.costs[-2]))
        rows.append((disc, N, e, P[N], e / P[N], change, len(cl.failures), cl.max_violation))
        run.progress("refined growth loops", k, len(tasks), t, "loops")
    run.write_csv("conv_speed_refined.csv", ["series", "N", "Jav_minus_lstar_refined", "paper", "ratio",
                                            "last_step_change", "solver_failures", "max_violation"], rows)
    return RefinedGrowth(time.perf_counter() - t, tuple(r[4] for r in rows if r[0] == "linear"),
                         tuple(r[4] for r in rows if r[0] == "undiscounted"), max(r[5] for r in rows))
