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

from finite_empc.closed_loop import closed_loop, horizon_sweep
from finite_empc.dp import bellman_step, solve
from finite_empc.grid import axis_points, refine_orbit
from finite_empc.models import GROWTH_STEADY_STATE, economic_growth, harmonic_oscillator, oscillator_initial_states
from finite_empc.orbits import optimal_orbit

PAPER_LSTAR = -0.205615697834115
ORBIT_MAX = 60_000_000  # optimal_orbit above this many transitions needs more than the 8 GB budget
PAPER_ORBIT = np.array([[-1.0, -0.52221738], [-0.01279363, -0.99668827], [0.72631472, -0.47447089],
                        [0.72631472, 0.47447089], [-0.01279363, 0.99668827], [-1.0, 0.52221738]])
# Fig. 'aap' (J_av - l*) and Fig. 'tp' (J^tr), N = 2..50 (p*-step from N = 6)
AAP_U = [0.199480227265211, 0.204744906161363, 0.0477655998312956, 0.0579308076933009, 4.43997061339019e-11,
         1.52567755281052e-05, 8.17159302307635e-06, 2.347717115464e-05, 0.00451726833289975, 2.34768691942111e-05,
         5.6486482158391e-12, 9.5394872556831e-09, 1.06088422347494e-05, 0.20474490614334, 2.34777028324806e-05,
         -1.94108062956388e-11, 4.6715409318665e-13, 1.08526753006544e-06, 3.77167451071081e-06, 0.204744906143336,
         2.34768820528142e-05, -2.16883733195061e-11, -1.7508772209851e-12, 1.11054654361453e-07, 2.34764415477651e-05,
         0.204744906143336, 2.34768740336455e-05, -1.06968323088097e-11, -1.45186640487793e-12, 7.92031698837459e-08,
         2.34764350211525e-05, 0.204744906143336, 2.34768745869252e-05, -1.84194326457998e-11, -1.39280253996787e-12,
         5.72121791886371e-08, 2.34764284811617e-05, 0.204744906143336, 2.34768691456944e-05, -1.64108726607992e-11,
         4.30928959183063e-10, 2.65573964763899e-08, 2.34764150889022e-05, 0.204744906143336, 2.34769250080924e-05,
         -1.50359724671034e-11, 2.93503749082547e-10, 3.73251671237362e-09, 2.34764039916957e-05]
AAP_L = [0.199469642889747, 0.204744906170454, 0.204744906167424, 0.0477470652924176, 0.0246434003306534,
         0.00365156533899264, 0.0257312710123661] + [2.35e-5, 2.35e-5, 2.35e-5, 0.0134839107942328,
                                                      0.00381305430354548] + [2.35e-5] * 37
AAP_P = [None] * 4 + [2.34771137987699e-05, 0.00262347146416159, 0.00274630434263909, 0.00271838152586332,
                      5.87139781238477e-11, 1.40278322535714e-05] + [2.35e-5] * 39
TP_U = [5.52895539672582, 5.63048491934187, 3.25685268659539, 2.65334475867416, 1.76055941595265, 1.86536752513243,
        1.90987561527185, 1.6618580312126, 1.79979227351398, 2.00644165912042, 1.76055856583522, 1.86516524428822,
        2.16288134296314, 5.63048491884634, 1.75628279217897, 2.6758234747334, 1.76055813802476, 1.86519186697761,
        2.9283886200568, 5.63048491884629, 1.75628277831713, 2.63905863696755, 1.760557949852, 1.8651897845683,
        2.4640951436979, 5.63048491884629, 1.75628277821199, 2.63905840489712, 1.76055790470871, 1.86518935545059,
        2.46409514327708, 5.63048491884629, 1.96100421011738, 2.63905843636753, 1.76055783468787, 1.8651890833474,
        2.46409514273852, 5.63048491884629, 1.75628277824863, 2.63905834538955, 1.76055777053753, 1.86518882547511,
        2.46409514204714, 5.63048491884629, 1.75628277843442, 2.63905814740997, 1.76055769803129, 1.86518336240646,
        2.46409514032313]
TP_L = [5.5236726821982, 5.6304849195782, 5.63048491950854, 2.94214657352079, 2.08575258706332, 1.68239312669478,
        1.79713867661965, 1.49596899186644, 1.49581327806242, 1.49581328851004, 1.65298478671536, 1.53746105586512,
        1.49595328931795, 1.49581327774835, 1.49581328717316, 1.49581327768014, 1.49581327769332, 1.49581327680432,
        1.49411301289541, 1.49165530961021, 1.48946254564444, 1.48693477663695, 1.48461154632493, 1.48250506370135,
        1.4815530839151, 1.48152332694085, 1.48046309639761, 1.47950297539363, 1.47863077201656, 1.4778360859869,
        1.47711000849083, 1.47644487280528, 1.47583405266107, 1.47527179776485, 1.47475309799065, 1.47427357306439,
        1.47382940272084, 1.47370653515737] + [1.4737065348] * 11
TP_P = [None] * 4 + [1.74469330448435, 1.50391636025155, 1.7307307161924, 1.73079627229284, 1.97822166922101,
                     1.64729160413226, 1.51904148005218, 1.4737065346, 1.67869938434469, 1.88342079407047,
                     1.84675300717262, 1.64717096758189, 1.51904148005629, 1.47370653453153, 1.66027382181307,
                     1.86499522705878, 1.846753007204, 1.64717096765696, 1.51904148012748, 1.47370653459983,
                     1.66027382179805, 1.86499522707516, 1.84675300719362, 1.64717096765168, 1.51904148012982,
                     1.47370653461236, 1.6602738218107, 1.86499522709463, 1.8467530072042, 1.64717096761876,
                     1.51904148013337, 1.47370653456253, 1.66027382179878, 1.86499522711346, 1.86499522711371,
                     1.64717096761155, 1.51904148022532, 1.4737065349868, 1.66027382191043, 1.86499522713263,
                     1.846753007256, 1.64717096760821, 1.5190414800817, 1.47370653469255, 1.66027382193179]
CONV_L = {1: 0.685458831821469, 2: 0.172532129555068, 3: 0.068247055826915, 4: 0.0350720453964413,
          5: 0.0209843310438171, 6: 0.0138690926168494, 7: 0.0098228711263979, 8: 0.0073151966542242,
          10: 0.00450519745037914, 11: 0.00367239432813937, 14: 0.00220229448082776, 16: 0.0016642330756953,
          19: 0.00116343899056992, 23: 0.000783622825109687, 27: 0.000563468383898424, 32: 0.000397887058666502,
          38: 0.000280217589978538, 46: 0.00019001251987194, 54: 0.000137269341203616, 65: 9.43314563235376e-05,
          77: 6.69992128041752e-05, 92: 4.67965647272806e-05, 109: 3.32605037280942e-05, 130: 2.33354219758564e-05,
          154: 1.66016250271461e-05, 184: 1.16126108045123e-05, 218: 8.26326086711404e-06, 260: 5.80336797262326e-06,
          309: 4.10534725370226e-06, 368: 2.89244561435531e-06, 438: 2.04059404307344e-06, 521: 1.44150143244204e-06,
          620: 1.01748174730076e-06, 737: 7.19820585359798e-07, 877: 5.08197524062837e-07, 1044: 3.58528253308066e-07,
          1242: 2.53274423211991e-07, 1478: 1.78817499252304e-07, 1758: 1.26374004372209e-07, 2092: 8.92316047718111e-08,
          2489: 6.30300163173558e-08, 2962: 4.45030079454511e-08, 3524: 3.14380788069002e-08, 4193: 2.22050333675838e-08,
          4989: 1.568381691186e-08, 5937: 1.10745430603743e-08, 7064: 7.82244846675439e-09, 8404: 5.52660894825863e-09,
          10000: 3.90318932730338e-09}
CONV_U = {1: 0.685458831821469, 2: 0.0256512326473008, 3: 0.00235508659599493, 4: 0.000253958328866766,
          5: 2.86956636026403e-05, 6: 3.29189894876514e-06, 7: 3.79557375529416e-07, 8: 4.38381886347372e-08,
          9: 5.06617592321845e-09, 10: 5.85589798873798e-10, 11: 6.76916300790253e-11, 12: 7.82529596676795e-12,
          13: 9.04609720464578e-13, 14: 1.04805053524615e-13, 15: 1.22124532708767e-14}


def peak_gb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6  # Linux: kB


def fmt(v, w=10):
    return " " * (w - 1) + "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:{w}.3g}"


def oscillator_study(spacing, *, aligned=False, table=False, report_stay=True):
    """Build, solve and simulate the oscillator on one grid; print and return the figures."""
    print(f"\n=== harmonic oscillator, spacing {spacing}{' + refined-orbit axis points' if aligned else ''} ===")
    t_all = time.perf_counter()
    t = time.perf_counter()
    s = harmonic_oscillator(spacing)
    extra_t = 0.0
    if aligned:
        tc = time.perf_counter()
        coarse = harmonic_oscillator(0.04)
        ref0 = refine_orbit(coarse, optimal_orbit(coarse))
        extra_t = time.perf_counter() - tc
        s = harmonic_oscillator(spacing, extra=axis_points(ref0))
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
    if s.n_transitions <= ORBIT_MAX:
        orbit = optimal_orbit(s, reachable_from=x0["x0^1"])
        lstar_grid, period, cyc_states = orbit.mean_cost, orbit.period, list(orbit.states[:orbit.period])
        what = "optimal grid orbit"
    else:
        # optimal_orbit (Howard, finite_empc.orbits) needed > 15 GB here: use the limit cycle of LDE-MPC
        # (N = 50) instead -- an upper bound on l*_grid -- and say so
        lin50 = solve(s, 50, "linear")
        cl = closed_loop(s, x0["x0^1"], horizon=50, discount="linear", steps=60, solution=lin50, mean_cost=PAPER_LSTAR)
        del lin50
        orbit = None
        lstar_grid, period, cyc_states = cl.average_cost, cl.period, list(cl.cycle.states)
        what = "LDE-MPC (N=50) limit cycle, NOT the certified grid optimum (optimal_orbit skipped: memory)"
    t_orbit = time.perf_counter() - t
    xo = s.coordinates[cyc_states]
    dist = max(np.abs(xo - p).max(axis=1).min() for p in PAPER_ORBIT)
    print(f"{what} ({t_orbit:.1f} s): p*_grid = {period} (paper 6), l*_grid = {lstar_grid:.7f} "
          f"(paper {PAPER_LSTAR:.7f}; {100 * (lstar_grid - PAPER_LSTAR) / abs(PAPER_LSTAR):+.2f} %), "
          f"farthest paper orbit point from the grid orbit: {dist:.4f} (spacing {max(s.spacing):.4f}); peak RSS {peak_gb():.2f} GB")
    t = time.perf_counter()
    ref = refine_orbit(s, orbit if orbit is not None else cyc_states)
    print(f"refined ({time.perf_counter() - t:.2f} s): l* = {ref.mean_cost:.10f}, minus paper {ref.mean_cost - PAPER_LSTAR:+.2e}, "
          f"gap l*_grid - l* = {ref.gap:.3e}, period {ref.period} (minimal {ref.minimal_period}), violation {ref.max_violation:.1e}")
    t = time.perf_counter()
    sols = (solve(s, 50, "undiscounted"), solve(s, 50, "linear"))
    t_solve = time.perf_counter() - t
    t = time.perf_counter()
    ref_cost = orbit if orbit is not None else lstar_grid
    schemes = [("undiscounted", "undiscounted", 1), ("linear", "linear", 1), ("p*-step", "undiscounted", 6)]
    tab = horizon_sweep(s, x0["x0^1"], range(2, 51), schemes, mean_cost=ref_cost, p=6, solutions=sols)
    loops = {}
    for k in ("x0^1", "x0^2", "x0^3"):
        loops[k] = closed_loop(s, x0[k], horizon=27, discount="undiscounted", steps=60, solution=sols[0],
                               mean_cost=ref_cost)
    t_sweep = time.perf_counter() - t
    total = time.perf_counter() - t_all
    print(f"study: two DP solves N=50 {t_solve:.1f} s, sweep of 3 schemes x 49 horizons + 3 closed loops {t_sweep:.1f} s; "
          f"WHOLE STUDY {total:.1f} s (target < 40 s), peak RSS {peak_gb():.2f} GB")
    rows = {name: tab[tab["scheme"] == name] for name in ("undiscounted", "linear", "p*-step")}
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
        cyc = np.round(s.coordinates[list(cl.cycle.states)], 3).tolist()
        print(f"undiscounted N=27 from {k}: J_av - l*_grid = {cl.excess_average_cost:.4g}, period {cl.period}, "
              f"transient {cl.transient_length}, cycle {cyc if cl.period <= 6 else '...'}")
    if table:
        print("\n  N | J_av-l*: und (paper)        lin (paper)        p*-step (paper)   | J^tr: und (paper)   lin (paper)   p*-step (paper)")
        pst = rows["p*-step"]
        for k, N in enumerate(range(2, 51)):
            print(f"{N:3d} | {fmt(und['excess'][k])} {fmt(AAP_U[k])}  {fmt(lin['excess'][k])} {fmt(AAP_L[k])}  "
                  f"{fmt(pst['excess'][k])} {fmt(AAP_P[k])} | {fmt(und['transient'][k], 7)} {fmt(TP_U[k], 7)}  "
                  f"{fmt(lin['transient'][k], 7)} {fmt(TP_L[k], 7)}  {fmt(pst['transient'][k], 7)} {fmt(TP_P[k], 7)}")
    # the paper's N = 9 undiscounted result (it leaves x0^1) in the light of the exact grid optimum
    i1 = x0["x0^1"]
    for N in (9, 14):
        a, c, prev = sols[0].stage(N, 0)
        lo, hi = s.indptr[i1], s.indptr[i1 + 1]
        cand = a * s.costs[lo:hi] + c * prev[s.heads[lo:hi]]
        self_loop = s.heads[lo:hi] == i1
        stay, leave = cand[self_loop].min(), cand[~self_loop].min()
        print(f"N = {N} undiscounted at x0^1: best plan starting with 'wait' beats the best plan that leaves now by "
              f"{leave - stay:+.3e} (J_{N}^1 units; > 0: waiting is the exact grid optimum)")
    return dict(spacing=max(s.spacing), states=s.n_states, transitions=s.n_transitions, lstar_grid=lstar_grid,
                period=period, refined=ref.mean_cost, stays=stays, lde_bad=bad, tr_dev=max(dev), total=total)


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
        el = closed_loop(s, x0, horizon=N, discount="linear", steps=300, solution=lin, mean_cost=lstar).excess_average_cost
        pts.append((N, el))
        pl = CONV_L.get(N)
        line = f"{N:5d} | {el:9.3e} " + (f"{pl:9.3e} {el / pl:5.2f} |" if pl else "        -     - |")
        if N in CONV_U:
            eu = closed_loop(s, x0, horizon=N, discount="undiscounted", steps=300, solution=und, mean_cost=lstar).excess_average_cost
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
