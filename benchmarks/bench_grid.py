"""Benchmark and paper check of the gridded examples (issue 6). Not run by pytest.

Usage::

    python3 benchmarks/bench_grid.py                 # default grid study, spacings, growth
    python3 benchmarks/bench_grid.py --big           # also the ~1.5e5-state grid
    python3 benchmarks/bench_grid.py --quick         # coarse grids only (seconds)
    python3 benchmarks/bench_grid.py --spacing 0.01 [--aligned]   # one oscillator grid

Prints, per oscillator grid: build time, states, transitions, peak memory
(``resource.getrusage``), one DP step's time, the optimal grid orbit, its
refinement, and the whole study's time (orbit, the three schemes for
``N = 2..50``, closed loops from the three initial states), with the paper's
numbers (Figs. 'optimal_period_length', 'aap', 'tp', 'ss', 'conv_speed') next
to the grid's. Baseline in the same run: the coarse grid (spacing 0.04) study.
"""

from __future__ import annotations

import argparse
import math
import resource
import sys
import time

import numpy as np

from finite_empc.continuous.refine import axis_points, refine_orbit
from finite_empc.dp import bellman_step, solve
from finite_empc.models import (
    GROWTH_STEADY_STATE,
    economic_growth,
    harmonic_oscillator,
    oscillator_initial_states,
)
from finite_empc.mpc import closed_loop, horizon_sweep
from finite_empc.orbits import optimal_orbit
from finite_empc.paper import paper_series, wait_or_leave

PAPER_LSTAR = -0.205615697834115
# the paper's numbers, as copied from its figure files into finite_empc/paper_data/
PAPER_ORBIT = np.array(paper_series("ss")["orbit"]).T


def _by_n(fig, series, first=2, last=50):
    """The paper's values of one series for N = first..last (None where the paper has none)."""
    xs, ys = paper_series(fig)[series]
    d = dict(zip(map(int, xs), ys))
    return [d.get(N) for N in range(first, last + 1)]


AAP_U, AAP_L, AAP_P = (_by_n("aap", k) for k in ("undiscounted", "linear", "pstep"))
TP_U, TP_L, TP_P = (_by_n("tp", k) for k in ("undiscounted", "linear", "pstep"))
CONV_L = dict(zip(map(int, paper_series("conv_speed")["linear"][0]), paper_series("conv_speed")["linear"][1]))
CONV_U = dict(zip(map(int, paper_series("conv_speed")["undiscounted"][0]), paper_series("conv_speed")["undiscounted"][1]))


def peak_gb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6  # Linux: kB


def fmt(v, w=10):
    return " " * (w - 1) + "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:{w}.3g}"


def oscillator_study(spacing, *, aligned=False, table=False, report_stay=True):
    """Build, solve and simulate the oscillator on one grid; print and return the figures."""
    print(f"\n=== harmonic oscillator, spacing {spacing}{' + refined-orbit axis points' if aligned else ''} ===")
    t_all = time.perf_counter()
    t = time.perf_counter()
    s = harmonic_oscillator(spacing, orbit_points=False)
    extra_t = 0.0
    if aligned:
        tc = time.perf_counter()
        coarse = harmonic_oscillator(0.04, orbit_points=False)
        ref0 = refine_orbit(coarse, optimal_orbit(coarse))
        extra_t = time.perf_counter() - tc
        s = harmonic_oscillator(spacing, orbit_points=False, extra=axis_points(ref0))
    build = time.perf_counter() - t
    print(f"spacing {tuple(round(h, 5) for h in s.spacing)}, grid {s.grid.shape}, states {s.n_states}, "
          f"transitions {s.n_transitions} ({s.n_transitions / s.n_states:.0f}/state), build {build:.2f} s"
          + (f" (incl. {extra_t:.2f} s coarse grid + refinement)" if aligned else "") + f", peak RSS so far {peak_gb():.2f} GB")
    prev = np.zeros(s.n_states)
    t = time.perf_counter()
    for _ in range(3):
        prev, _ = bellman_step(s, 1.0, 1.0, prev)
    step = (time.perf_counter() - t) / 3
    print(f"DP step {step * 1e3:.0f} ms ({step / s.n_transitions * 1e9:.1f} ns/transition)")
    x0 = {k: s.locate(v) for k, v in oscillator_initial_states().items()}
    t = time.perf_counter()
    orbit = optimal_orbit(s, reachable_from=x0["x0^1"])
    lstar_grid, period, cyc_states = orbit.l_star, orbit.period, list(orbit.states[:orbit.period])
    what = "optimal grid orbit"
    t_orbit = time.perf_counter() - t
    xo = s.points[cyc_states]
    dist = max(np.abs(xo - p).max(axis=1).min() for p in PAPER_ORBIT)
    print(f"{what} ({t_orbit:.1f} s): p*_grid = {period} (paper 6), l*_grid = {lstar_grid:.7f} "
          f"(paper {PAPER_LSTAR:.7f}; {100 * (lstar_grid - PAPER_LSTAR) / abs(PAPER_LSTAR):+.2f} %), "
          f"farthest paper orbit point from the grid orbit: {dist:.4f} (spacing {max(s.spacing):.4f}); peak RSS {peak_gb():.2f} GB")
    t = time.perf_counter()
    ref = refine_orbit(s, orbit)
    print(f"refined ({time.perf_counter() - t:.2f} s): l* = {ref.l_star:.10f}, minus paper {ref.l_star - PAPER_LSTAR:+.2e}, "
          f"gap l*_grid - l* = {ref.gap:.3e}, period {ref.period} (minimal {ref.minimal_period}), violation {ref.max_violation:.1e}")
    t = time.perf_counter()
    sols = (solve(s, 50, "undiscounted"), solve(s, 50, "linear"))
    t_solve = time.perf_counter() - t
    t = time.perf_counter()
    ref_cost = orbit
    schemes = [("undiscounted", "undiscounted", 1), ("linear", "linear", 1), ("pstep", "undiscounted", 6)]
    tab = horizon_sweep(s, x0["x0^1"], range(2, 51), schemes, l_star=ref_cost, p=6, solutions=sols)
    loops = {}
    for k in ("x0^1", "x0^2", "x0^3"):
        loops[k] = closed_loop(s, x0[k], horizon=27, discount="undiscounted", steps=60, solution=sols[0],
                               l_star=ref_cost)
    t_sweep = time.perf_counter() - t
    total = time.perf_counter() - t_all
    print(f"study: two DP solves N=50 {t_solve:.1f} s, sweep of 3 schemes x 49 horizons + 3 closed loops {t_sweep:.1f} s; "
          f"WHOLE STUDY {total:.1f} s (target < 40 s), peak RSS {peak_gb():.2f} GB")
    rows = {name: tab[tab["scheme"] == name] for name in ("undiscounted", "linear", "pstep")}
    und, lin = rows["undiscounted"], rows["linear"]
    ex_u = dict(zip(und["horizon"].tolist(), und["excess"].tolist()))
    ex_l = dict(zip(lin["horizon"].tolist(), lin["excess"].tolist()))
    tr_l = dict(zip(lin["horizon"].tolist(), lin["transient"].tolist()))
    stay_val = s.state_costs[x0["x0^1"]] - lstar_grid
    stays = [N for N, e in ex_u.items() if abs(e - stay_val) < 1e-9]
    print(f"undiscounted MPC stays at x0^1 for N in {stays}   (paper: N >= 15 with N mod 6 = 3, and N = 3)")
    bad = [N for N in range(15, 51) if abs(ex_l[N]) > 1e-9]
    print(f"LDE-MPC reaches the optimal grid orbit for every N >= 15: {not bad}" + (f" (not for {bad})" if bad else ""))
    dev = [abs(tr_l[N] - TP_L[N - 2]) for N in range(15, 51)]
    print(f"LDE J^tr - paper for N >= 15: max |diff| {max(dev):.4f} (issue target 0.03), at N = {15 + int(np.argmax(dev))}")
    for k, cl in loops.items():
        cyc = np.round(s.points[list(cl.cycle.states)], 3).tolist()
        print(f"undiscounted N=27 from {k}: J_av - l*_grid = {cl.excess_average_cost:.4g}, period {cl.period}, "
              f"transient {cl.transient_length}, cycle {cyc if cl.period <= 6 else '...'}")
    if table:
        print("\n  N | J_av-l*: und (paper)        lin (paper)        p*-step (paper)   | J^tr: und (paper)   lin (paper)   p*-step (paper)")
        pst = rows["pstep"]
        for k, N in enumerate(range(2, 51)):
            print(f"{N:3d} | {fmt(und['excess'][k])} {fmt(AAP_U[k])}  {fmt(lin['excess'][k])} {fmt(AAP_L[k])}  "
                  f"{fmt(pst['excess'][k])} {fmt(AAP_P[k])} | {fmt(und['transient'][k], 7)} {fmt(TP_U[k], 7)}  "
                  f"{fmt(lin['transient'][k], 7)} {fmt(TP_L[k], 7)}  {fmt(pst['transient'][k], 7)} {fmt(TP_P[k], 7)}")
    # the paper's N = 9 undiscounted result (it leaves x0^1) in the light of the exact grid optimum
    i1 = x0["x0^1"]
    for N in (9, 14):
        margin = wait_or_leave(s, sols[0], i1, N)[0]
        print(f"N = {N} undiscounted at x0^1: best plan starting with 'wait' beats the best plan that leaves now by "
              f"{margin:+.3e} (J_{N}^1 units; > 0: waiting is the exact grid optimum)")
    return dict(spacing=max(s.spacing), states=s.n_states, transitions=s.n_transitions, lstar_grid=lstar_grid,
                period=period, refined=ref.l_star, stays=stays, lde_bad=bad, tr_dev=max(dev), total=total)


def growth_study(first_step=1e-9, ratio=1.06):
    print(f"\n=== economic growth, graded grid first_step {first_step}, ratio {ratio} ===")
    t = time.perf_counter()
    s = economic_growth(first_step, ratio)
    print(f"states {s.n_states}, transitions {s.n_transitions}, build {time.perf_counter() - t:.2f} s")
    xs = GROWTH_STEADY_STATE
    lstar = -math.log(5 * xs**0.34 - xs)
    print(f"x_s = {xs:.10f}, l* = {lstar:.12f} (on the grid: l*_grid = l*)")
    x0 = s.locate([1.0])
    t = time.perf_counter()
    und = solve(s, 15, "undiscounted")
    lin = solve(s, 10000, "linear")
    print(f"DP solves (undiscounted N=15, linear N=10^4): {time.perf_counter() - t:.1f} s; peak RSS {peak_gb():.2f} GB")
    print("    N |  LDE grid    paper   ratio |  undiscounted grid  paper  ratio")
    pts = []
    for N in sorted(set(CONV_L) | set(CONV_U)):
        el = closed_loop(s, x0, horizon=N, discount="linear", steps=300, solution=lin, l_star=lstar).excess_average_cost
        pts.append((N, el))
        pl = CONV_L.get(N)
        line = f"{N:5d} | {el:9.3e} " + (f"{pl:9.3e} {el / pl:5.2f} |" if pl else "        -     - |")
        if N in CONV_U:
            eu = closed_loop(s, x0, horizon=N, discount="undiscounted", steps=300, solution=und, l_star=lstar).excess_average_cost
            line += f" {eu:9.3e} {CONV_U[N]:9.3e} {eu / CONV_U[N]:6.2f}"
        print(line)
    n = np.array([p[0] for p in pts if p[0] >= 10], dtype=float)
    e = np.array([p[1] for p in pts if p[0] >= 10])
    slope = np.polyfit(np.log(n), np.log(e), 1)[0]
    pn = np.array([k for k in CONV_L if k >= 10], dtype=float)
    pslope = np.polyfit(np.log(pn), np.log([CONV_L[k] for k in CONV_L if k >= 10]), 1)[0]
    print(f"LDE log-log slope over N = 10..10^4: grid {slope:.3f}, paper {pslope:.3f}")


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--big", action="store_true", help="also the ~1.5e5-state grid")
    ap.add_argument("--quick", action="store_true", help="coarse grids only")
    ap.add_argument("--no-growth", action="store_true")
    ap.add_argument("--spacing", type=float, help="run only the oscillator study on this spacing (and the baseline)")
    ap.add_argument("--aligned", action="store_true", help="with --spacing: add the refined orbit's axis points")
    args = ap.parse_args(argv)
    results = [oscillator_study(0.04)]  # baseline measured in the same run
    if args.spacing:
        results.append(oscillator_study(args.spacing, aligned=args.aligned, table=True))
        args.quick, args.no_growth = True, True
    if not args.quick:
        results.append(oscillator_study(0.02))
        results.append(oscillator_study(0.01, table=True))
        results.append(oscillator_study(0.01, aligned=True, table=True))
    if args.big:
        results.append(oscillator_study(0.0052))
    print("\n=== oscillator summary (plain grids unless marked) ===")
    print("spacing  states  transitions  p*_grid  l*_grid     vs paper   refined l* - paper  stays(N<=50)   LDE fails N>=15  max|J^tr-paper|  study s")
    for r in results:
        print(f"{r['spacing']:.4f} {r['states']:7d} {r['transitions']:12d} {r['period']:6d}  {r['lstar_grid']:.6f} "
              f"{100 * (r['lstar_grid'] - PAPER_LSTAR) / abs(PAPER_LSTAR):+7.2f} %  {r['refined'] - PAPER_LSTAR:+.2e}   "
              f"{r['stays']}  {r['lde_bad']}  {r['tr_dev']:.4f}  {r['total']:.1f}")
    if not args.no_growth:
        growth_study(1e-8, 1.15) if args.quick else growth_study()
    print(f"\npeak RSS of the whole run: {peak_gb():.2f} GB")


if __name__ == "__main__":
    sys.exit(main())
