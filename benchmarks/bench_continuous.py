"""Benchmark: the continuous local solver (CasADi + IPOPT, :mod:`finite_empc.continuous`).

(a) Fig. 'conv_speed' (Example 'Economic growth'): ``J_av(x0, mu_N) - l*`` of
    LDE-MPC at every horizon the paper prints (51 rows, N up to 10^4) and of
    undiscounted MPC at N = 1..15, each as a ratio to the paper's number.

    The growth closed loop converges to a steady state ``xbar_N``, the fixed
    point of the MPC map ``x -> mu_N(x)``, and ``J_av = l(xbar_N, xbar_N)``
    exactly. ``xbar_N`` is computed by iterating the map with
    :func:`~finite_empc.continuous.local.solve_ocp` (warm started with the
    shifted previous plan, Aitken/secant-accelerated) until ``|mu_N(x) - x| <= 2 tol max(1, |x0|)``:
    :func:`finite_empc.continuous.steady.mpc_steady_state`, started from the
    previous horizon's steady state (extrapolated as ``x_s - c/N`` for LDE-MPC).
    Two independent checks: the library's
    :func:`~finite_empc.continuous.loop.closed_loop` from the paper run's
    ``x0 = 1`` ends at the same state (small N), and a Newton solve of the
    first-order conditions of the fixed point (a banded system, active bounds
    taken from IPOPT's plan) gives the same ``xbar_N``.
    ``J_av - l* = -log(g(xbar)/g(x_s))`` with ``g(x) = 5 x^0.34 - x`` and
    ``g(xbar) - g(x_s)`` summed without cancellation. Its uncertainty is
    ``|h'(xbar)| dx`` with ``h(x) = l(x, x)`` and ``dx`` the disagreement of the
    two fixed points (at least 1e-15 x_s); rows where it exceeds 1e-5 of the
    value are marked "below solver accuracy". The paper's own numbers are
    ``l(xbar, xbar) - l*`` in float64, i.e. multiples of ``ulp(l*) = 2^-52``
    (its N = 15 value is exactly 55 ulp); rows where that resolution exceeds
    1e-6 of the value say so.

    The growth problem is convex in the inputs: with ``x+ = u`` the horizon-N
    cost is ``sum_k w_k l(u_{k-1}, u_k)``, ``-log`` is convex and decreasing,
    ``(x, u) -> 5 x^0.34 - u`` is concave, so each stage term is convex, and the
    weights are >= 0; the feasible set (boxes, ``5 x^0.34 - u >= 0``) is
    convex. A local optimum is therefore global, and IPOPT's answer is ``mu_N``.

(b) Oscillator LDE-MPC closed loops from ``x0^1`` (42 steps; N = 10, 30, 50):
    IPOPT (``closed_loop(..., grid=s)``: seeded with the grid's optimal open
    loop, as :func:`finite_empc.continuous.refine.refine_closed_loop` is; also
    with the shifted previous plan, and at ``tol = 1e-14``) against
    ``refine_closed_loop`` (dense SLSQP, finite differences), timed in the same
    run, with the closed-loop cost ``J_42``, ``J^tr`` and the largest
    constraint violation. The grid (default spacing 0.01 with the refined
    orbit's points, as in ``bench_refine.py``) and its DP are shared and not timed.

(c) The paper run's 143 refined oscillator loops (``finite_empc.paper``,
    quality "default": LDE-MPC N = 2..50, p*-step MPC N = 6..50, undiscounted
    MPC N = 2..50; 42 steps from ``x0^1``; seeds: the grid plans of horizons
    ``N - REFINE_SPREAD .. N + REFINE_SPREAD`` and ``REFINE_HORIZONS`` at the
    first solve of the 1-step schemes and at every solve of p*-step MPC), each
    solved by ``refine_closed_loop`` (SLSQP) and by ``closed_loop(...,
    grid=s, shift=False)`` (IPOPT, the same seeds in the same order), both on
    ``--jobs`` forked processes, taking turns in ``--rounds`` (default 4) interleaved shares of the loops
    in the same run (the machine's speed drifts by up to 60% within an hour here). Reports
    the wall-clock ratio, the CPU time of the loops (less sensitive to other
    load on the machine), per loop the two ``J^tr`` (T = 25..30 against the
    refined ``l*``), the largest state and stage-cost differences, and the
    MPC values of the two solvers at the steps where both loops are in the
    same state (to 1e-9): whether IPOPT's local optimum is the same or lower.
    The grid and its DP are shared and not timed.

Run as ``python benchmarks/bench_continuous.py [--skip-growth] [--skip-oscillator]
[--skip-paper] [--max-n 10000] [--jobs 2] [--shift]``. Not run by pytest.
"""

from __future__ import annotations

import argparse
import csv
import importlib.resources
import math
import os
import time

import numpy as np

from finite_empc.continuous.examples import growth_model, oscillator_model
from finite_empc.continuous.loop import closed_loop
from finite_empc.continuous.periodic import optimal_periodic_orbit
from finite_empc.continuous.steady import mpc_steady_state

XS = 1.7 ** (1 / 0.66)  # the optimal steady state of Example 'Economic growth'
GS = 5 * XS ** 0.34 - XS
L_STAR = -math.log(GS)


def paper(name: str) -> list:
    """Rows ``(series, N, value)`` of ``finite_empc/paper_data/<name>.csv`` (the paper's numbers as printed)."""
    text = (importlib.resources.files("finite_empc") / "paper_data" / f"{name}.csv").read_text()
    rows = csv.DictReader(line for line in text.splitlines() if not line.startswith("#"))
    return [(r["series"], int(float(r["N"])), float(r["value"])) for r in rows]


def excess(x: float) -> float:
    """``l(x, x) - l* = -log(g(x)/g(x_s))``, ``g(x) - g(x_s)`` without cancellation (``g'(x_s) = 0``)."""
    d = x - XS
    dg = 5 * XS ** 0.34 * math.expm1(0.34 * math.log1p(d / XS)) - d
    return -math.log1p(dg / GS)


def weights(discount: str, N: int) -> np.ndarray:
    return (N - np.arange(N)) / N if discount == "linear" else np.ones(N)


# ------------------------------------------------------------------ (a) growth
def kkt_fixed_point(plan, discount, iterations=30):
    """Newton on the first-order conditions of ``x = mu_N(x)`` for the growth model (independent of IPOPT).

    Unknowns ``u_0..u_{N-1}`` with ``u_{-1} = u_0``; ``F_k = w_k l_u(u_{k-1}, u_k) + w_{k+1} l_x(u_k, u_{k+1})``;
    inputs IPOPT put on a bound stay there. A tridiagonal system per iteration.
    """
    from scipy.linalg import solve_banded

    u = plan.inputs[:, 0].copy()
    N = len(u)
    w = weights(discount, N)
    wn = np.r_[w[1:], 0.0]
    active = (np.abs(u - 0.1) < 1e-9) | (np.abs(u - 10.0) < 1e-9)
    u[active] = np.where(np.abs(u[active] - 0.1) < 1e-9, 0.1, 10.0)
    last = np.arange(N) == N - 1

    def parts(x, v):  # g, l_x, l_u, l_xx, l_xu, l_uu of l = -log(5 x^0.34 - v)
        g, gx, gxx = 5 * x ** 0.34 - v, 1.7 * x ** -0.66, -1.122 * x ** -1.66
        return -gx / g, 1 / g, -gxx / g + gx ** 2 / g ** 2, -gx / g ** 2, 1 / g ** 2

    for _ in range(iterations):
        prev, nxt = np.r_[u[0], u[:-1]], np.r_[u[1:], u[-1]]
        _, lu_a, _, lxu_a, luu_a = parts(prev, u)
        lx_b, _, lxx_b, lxu_b, _ = parts(u, nxt)
        F = w * lu_a + np.where(last, 0.0, wn * lx_b)
        diag = w * luu_a + np.where(last, 0.0, wn * lxx_b)
        upper, lower = np.where(last, 0.0, wn * lxu_b), w * lxu_a
        diag[0] += lower[0]  # u_{-1} = u_0
        F[active], diag[active], upper[active], lower[active] = 0.0, 1.0, 0.0, 0.0
        ab = np.zeros((3, N))
        ab[0, 1:], ab[1], ab[2, :-1] = upper[:-1], diag, lower[1:]
        du = solve_banded((1, 1), ab, -F)
        u += du
        if np.max(np.abs(du)) <= 1e-16 * XS:
            break
    return float(u[0])


def growth(max_n: int, tol: float):
    m = growth_model()
    rows = [r for r in paper("conv_speed") if r[1] <= max_n]
    print(f"(a) Example 'Economic growth', l* = {L_STAR:.15f} (x_s = {XS:.15f}); IPOPT tol {tol:g}", flush=True)
    print(f"{'series':>12} {'N':>6} {'J_av - l*':>22} {'ratio to paper':>16} {'Newton ratio':>14} "
          f"{'|dx| ipopt-newton':>17} {'rel. uncert.':>12} {'solves':>6} {'s':>6}", flush=True)
    results, done, prev = {}, {}, {}
    worst = (0.0, None)
    for series, N, ref in rows:
        t = time.perf_counter()
        if (series, N) not in done:
            x, rate, Np = prev.get(series, (1.0, None, None))
            if series == "linear" and Np is not None and Np > 5:
                x = XS - (XS - x) * Np / N  # x_s - xbar_N ~ 1/N
            ss = mpc_steady_state(m, N, series, x0=[x], tol=tol, rate=rate, seed=np.full((N, 1), x))
            xbar, plan, solves = float(ss.state[0]), ss.plan, ss.solves
            xn = kkt_fixed_point(plan, series)
            done[(series, N)] = (xbar, xn, solves, time.perf_counter() - t)
            prev[series] = (xbar, ss.rate, N)
        xbar, xn, solves, secs = done[(series, N)]
        e, en = excess(xbar), excess(xn)
        dx = max(abs(xbar - xn), 1e-15 * XS)
        unc = abs(2 * 0.0340 * (xbar - XS)) * dx / e if e > 0 else math.inf  # |h'(x)| ~ h''(x_s) |x - x_s|
        ratio = e / ref
        # the paper's numbers are l(xbar, xbar) - l* in float64: multiples of ulp(|l*|) = 2^-52
        quantum = math.ulp(abs(L_STAR)) / ref
        flag = ("  below solver accuracy" if unc > 1e-5 else
                f"  paper's value is {round(ref / math.ulp(abs(L_STAR)))} ulp(l*): resolution {quantum:.1e}"
                if quantum > 1e-6 else "")
        if unc <= 1e-5 and quantum <= 1e-5 and abs(ratio - 1) > worst[0]:
            worst = (abs(ratio - 1), (series, N, ratio))
        results.setdefault(series, []).append((N, e, ref))
        print(f"{series:>12} {N:6d} {e:22.15e} {ratio:16.10f} {en / ref:14.10f} {abs(xbar - xn):17.3e} "
              f"{unc:12.1e} {solves:6d} {secs:6.2f}{flag}", flush=True)
    for series in ("linear",):
        pts = sorted({(N, e, ref) for N, e, ref in results.get(series, []) if N >= 10})
        if len(pts) > 1:
            lx = np.log([p[0] for p in pts])
            ours, theirs = (float(np.polyfit(lx, np.log([p[i] for p in pts]), 1)[0]) for i in (1, 2))
            print(f"LDE-MPC log-log slope over N = 10..{pts[-1][0]}: {ours:.6f} (paper's numbers: {theirs:.6f})")
    if worst[1] is not None:
        print(f"worst ratio (rows above our solver accuracy and the paper's float64 resolution): "
              f"{worst[1][2]:.10f} at {worst[1][0]} N = {worst[1][1]}")
    # the closed loop from the paper run's x0 = 1 ends at the same fixed point
    for series, N in (("linear", 5), ("linear", 54), ("undiscounted", 8)):
        if (series, N) in done:
            cl = closed_loop(m, [1.0], N, series, steps=60, tol=tol)
            print(f"closed_loop(x0 = 1, N = {N}, {series}, 60 steps): final state - xbar = "
                  f"{cl.states[-1, 0] - done[(series, N)][0]:.2e}", flush=True)


# ------------------------------------------------------------------ (b) oscillator timing
def oscillator(horizons, steps: int, spacing: float):
    from finite_empc.continuous.refine import refine_closed_loop
    from finite_empc.dp import solve
    from finite_empc.models import OSCILLATOR_REFINED_ORBIT, harmonic_oscillator

    m = oscillator_model()
    x1 = m.initial_states["x0^1"]
    t = time.perf_counter()
    s = harmonic_oscillator(spacing=spacing, orbit_points=True)
    sol = solve(s, max(horizons), "linear")
    print(f"\n(b) oscillator LDE-MPC from x0^1, {steps} steps; grid {s} and its DP to N = {max(horizons)} in "
          f"{time.perf_counter() - t:.1f} s (shared by both solvers, not in the timings)", flush=True)
    orbit = optimal_periodic_orbit(m, 6, seeds=[OSCILLATOR_REFINED_ORBIT])
    tp = {N: v for series, N, v in paper("tp") if series == "linear"}

    print(f"{'N':>3} {'solver':>28} {'s':>7} {'J_42':>20} {'J^tr':>14} {'paper J^tr':>11} {'max viol.':>9}", flush=True)
    total = {}
    for N in horizons:
        runs = []
        t = time.perf_counter()
        ref = refine_closed_loop(s, x1, horizon=N, steps=steps, solution=sol, l_star=orbit.l_star)
        runs.append(("refine (SLSQP, grid seed)", time.perf_counter() - t, ref.costs, ref.max_violation))
        for label, shift, tol in (("ipopt (grid seed)", False, 1e-12), ("ipopt (grid + shifted seeds)", True, 1e-12),
                                  ("ipopt tol 1e-14 (grid seed)", False, 1e-14)):
            t = time.perf_counter()
            cl = closed_loop(m, x1, N, steps=steps, grid=s, solution=sol, shift=shift, tol=tol)
            runs.append((label, time.perf_counter() - t, cl.costs, cl.max_violation))
        for label, secs, costs, viol in runs:
            J = float(np.sum(costs))
            jtr = sum(float(np.sum(costs[:T])) - T * orbit.l_star for T in range(25, 31)) / 6
            total[label] = total.get(label, 0.0) + secs
            print(f"{N:3d} {label:>28} {secs:7.2f} {J:20.15f} {jtr:14.10f} {tp.get(N, float('nan')):11.7f} "
                  f"{viol:9.1e}", flush=True)
        base = float(np.sum(runs[0][2]))
        for label, _, costs, _ in runs[1:]:
            print(f"    {label}: J_42 - J_42(refine) = {float(np.sum(costs)) - base:+.3e}", flush=True)
    ref_total = total["refine (SLSQP, grid seed)"]
    print("total: " + ", ".join(f"{k} {v:.2f} s ({ref_total / v:.1f}x faster than refine)" for k, v in total.items()))


# ------------------------------------------------------------------ (c) the paper run's refined loops
#: What the workers of part (c) read (set before the worker processes fork).
_WORK: dict = {}


def _recording_lowest():
    """Wrap refine's choice of the lowest seed so that each MPC step's value is recorded (per process)."""
    from finite_empc.continuous import refine

    original = getattr(refine, "_lowest", None)
    if original is None:  # refine's internals moved: no per-step values
        return False

    def lowest(results):
        best = original(results)
        _WORK.setdefault("values", []).append(float(best[3]))
        return best

    refine._lowest = lowest
    return True


def _refine_loop(task):
    from finite_empc.continuous.refine import refine_closed_loop

    key, N = task
    w = _WORK
    disc, apply, spread_steps = w["setups"][key]
    w["values"] = []
    t, c = time.perf_counter(), time.process_time()
    cl = refine_closed_loop(w["s"], w["x1"], horizon=N, steps=w["steps"], discount=disc, apply=apply,
                            solution=w["sols"][disc], l_star=w["ref"], spread=w["spread"], horizons=w["horizons"],
                            spread_steps=spread_steps)
    return (task, time.perf_counter() - t, cl.states, cl.costs, list(w["values"]), cl.solves, cl.max_violation,
            time.process_time() - c)


def _ipopt_loop(task):
    key, N = task
    w = _WORK
    disc, apply, spread_steps = w["setups"][key]
    t, c = time.perf_counter(), time.process_time()
    cl = closed_loop(w["m"], "x0^1", N, disc, w["steps"], apply=apply, grid=w["s"], solution=w["sols"][disc],
                     shift=w["shift"], spread=w["spread"], horizons=w["horizons"], spread_steps=spread_steps,
                     l_star=w["ref"])
    return (task, time.perf_counter() - t, cl.states, cl.costs, [r.value for r in cl.records], cl.solves,
            cl.max_violation, time.process_time() - c)


def _pool_run(fn, tasks, jobs, label):
    """``{task: result}`` of ``fn`` over ``tasks`` on ``jobs`` forked processes, with progress; and the wall time."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    out, t = {}, time.perf_counter()
    with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("fork")) as ex:
        futures = [ex.submit(fn, task) for task in tasks]
        for k, f in enumerate(as_completed(futures), 1):
            r = f.result()
            out[r[0]] = r
            secs = time.perf_counter() - t
            if k % 10 == 0 or k == len(tasks):
                print(f"  {label}: {k}/{len(tasks)} loops, {secs:.0f} s, {k / secs:.2f} loops/s", flush=True)
    return out, time.perf_counter() - t


def _compare(label, slsqp, ipopt, setups, q, l_star, recorded, resolve=None):
    """Per loop: the two J^tr, the largest state and stage-cost differences, the MPC values from the same state.

    ``resolve(key, N, t, x)``: IPOPT's MPC value from SLSQP's state ``x`` itself, with the loop's seeds; at
    each step where IPOPT's value is higher, it says whether that is the (up to 1e-9) state difference.
    """
    def jtr(costs):
        return sum(float(np.sum(costs[:T])) - T * l_star for T in range(25, 31)) / 6

    print(f"\n{label} against refine (SLSQP):")
    print(f"{'scheme':>12} {'N':>3} {'J^tr refine':>15} {'J^tr IPOPT':>15} {'diff':>10} {'max |dx|':>9} "
          f"{'max dl':>9} {'min dl':>9} {'MPC value IPOPT - SLSQP (same state)':>36} {'CPU s SLSQP':>11} {'IPOPT':>6}")
    diffs, worse, lower, steps = [], [], [], 0
    for key in setups:
        for N in q[key]:
            a, b = slsqp[(key, N)], ipopt[(key, N)]
            d = jtr(b[3]) - jtr(a[3])
            diffs.append((abs(d), key, N))
            dx = np.abs(a[2] - b[2]).max(axis=1)
            dl = b[3] - a[3]
            apply = setups[key][1]
            same = [k for k in range(len(b[4])) if dx[k * apply] <= 1e-9]  # MPC steps from the same state
            dv = [b[4][k] - a[4][k] for k in same] if recorded and len(a[4]) == len(b[4]) else []
            steps += len(dv)
            if dv and max(dv) > 1e-9:
                ts = [same[k] * apply for k, v in enumerate(dv) if v > 1e-9]
                again = ([resolve(key, N, t, a[2][t]) - a[4][t // apply] for t in ts] if resolve is not None else [])
                worse.append((key, N, max(dv), ts, max(again, default=None)))
            lower += [(key, N, v) for v in dv if v < -1e-9]
            value = f"{max(dv):+.1e} at worst, {len(dv)}/{len(b[4])} steps" if dv else "-"
            print(f"{key:>12} {N:3d} {jtr(a[3]):15.10f} {jtr(b[3]):15.10f} {d:+10.1e} {dx.max():9.1e} {dl.max():+9.1e} "
                  f"{dl.min():+9.1e} {value:>36} {a[7]:11.2f} {b[7]:6.2f}", flush=True)
    diffs.sort(reverse=True)
    n_ok = sum(1 for v, _, _ in diffs if v <= 1e-8)
    print(f"{label}: |J^tr(IPOPT) - J^tr(refine)| <= 1e-8 in {n_ok}/{len(diffs)} loops; largest: "
          + ", ".join(f"{k} N = {N}: {v:.1e}" for v, k, N in diffs[:6]))
    if recorded:
        print(f"{label}: of {steps} MPC solves from the same state (to 1e-9) as refine's, IPOPT's local optimum is "
              f"lower by more than 1e-9 at {len(lower)} (in {len({(k, N) for k, N, _ in lower})} loops; down to "
              f"{min((v for *_, v in lower), default=0.0):.1e}) and higher by more than 1e-9 in {len(worse)} loops"
              + (": " + "; ".join(f"{k} N = {N}: {v:+.1e} at t = {ts}" + ("" if r is None else
                                    f" (from SLSQP's exact state: {r:+.1e})") for k, N, v, ts, r in worse)
                 if worse else ""))
        if resolve is not None and worse:
            still = [(k, N, r) for k, N, _, _, r in worse if r is not None and r > 1e-9]
            print(f"{label}: re-solved from SLSQP's exact states, IPOPT is higher by more than 1e-9 in {len(still)} "
                  "of these loops" + (": " + "; ".join(f"{k} N = {N}: {r:+.1e}" for k, N, r in still) if still else
                                      " (the rest was the state difference of up to 1e-9)"))


def _resolver(s, m, sols, setups, shifted):
    """``resolve(key, N, t, x)`` for :func:`_compare`: IPOPT's MPC value from ``x`` with the loop's grid seeds
    at step ``t`` (None for the loops that also had the shifted previous plan, which is not reproduced)."""
    from finite_empc.continuous import grid_seeds, solve_ocp
    from finite_empc.paper import REFINE_HORIZONS, REFINE_SPREAD

    if shifted:
        return None

    def resolve(key, N, t, x):
        disc, apply, spread_steps = setups[key]
        seeds = grid_seeds(s, sols[disc], N, spread=REFINE_SPREAD, horizons=REFINE_HORIZONS,
                           spread_steps=spread_steps, apply=apply)
        return solve_ocp(m, x, N, disc, seeds=seeds(t, x)).value
    return resolve


def paper_loops(spacing: float, jobs: int, shift: bool, schemes=None, rounds: int = 4):
    """The paper run's refined oscillator loops (``finite_empc.paper``), SLSQP (refine) and IPOPT, same seeds.

    With ``shift``, IPOPT runs a second time with the shifted previous plan as a further seed. The loops are
    split into ``rounds`` shares (every ``rounds``-th loop, longest first); the solvers take turns, share by
    share, and each one's wall and CPU times are the sums over its shares.
    """
    from finite_empc.continuous.refine import refine_orbit
    from finite_empc.dp import solve
    from finite_empc.models import harmonic_oscillator
    from finite_empc.orbits import optimal_orbit
    from finite_empc.paper import QUALITY, REFINE_HORIZONS, REFINE_SPREAD, REFINE_STEPS

    q = QUALITY["default"]["refine"] if schemes is None else schemes
    m = oscillator_model()
    x1 = m.initial_states["x0^1"]
    t = time.perf_counter()
    s = harmonic_oscillator(spacing=spacing, orbit_points=True)
    sols = {d: solve(s, 50, d) for d in ("undiscounted", "linear")}
    ref = refine_orbit(s, optimal_orbit(s, reachable_from=s.locate(x1)))
    # the paper run's setups: p*-step MPC gets the spread seeds at every solve, the 1-step schemes at the first
    setups = {"linear": ("linear", 1, 1), "pstep": ("undiscounted", ref.minimal_period, None),
              "undiscounted": ("undiscounted", 1, 1)}
    tasks = sorted(((key, N) for key in setups for N in q[key]), key=lambda task: -task[1])  # long ones first
    print(f"\n(c) the paper run's refined oscillator loops: {len(tasks)} loops from x0^1 ({REFINE_STEPS} steps; "
          f"seeds: grid horizons N-{REFINE_SPREAD}..N+{REFINE_SPREAD} and {list(REFINE_HORIZONS)}, at the first "
          f"solve of the 1-step schemes, every solve of p*-step MPC), grid {s}, DP to 50, refined l* = "
          f"{ref.l_star:.12f}: {time.perf_counter() - t:.1f} s (not timed below). {jobs} processes each.", flush=True)
    recorded = _recording_lowest()
    _WORK.update(s=s, m=m, x1=x1, sols=sols, ref=ref, setups=setups, steps=REFINE_STEPS, spread=REFINE_SPREAD,
                 horizons=REFINE_HORIZONS, shift=False)
    runs = {}
    solvers = (("refine (SLSQP)", _refine_loop, False), ("IPOPT", _ipopt_loop, False),
               ("IPOPT + shifted seed", _ipopt_loop, True))[:3 if shift else 2]
    try:
        # interleaved: each solver runs a share of the loops in turn, so that a drift of the machine's speed
        # (measured here at up to 60% within an hour) falls on all of them alike
        for r in range(rounds):
            for label, fn, shifted in solvers:
                _WORK["shift"] = shifted
                load = os.getloadavg()[0]
                out, wall = _pool_run(fn, tasks[r::rounds], jobs, f"{label}, round {r + 1}/{rounds}")
                old = runs.get(label, ({}, 0.0, 0.0, 0, []))
                runs[label] = ({**old[0], **out}, old[1] + wall, old[2] + sum(x[7] for x in out.values()),
                               old[3] + sum(x[5] for x in out.values()), old[4] + [load])
    finally:
        _WORK.clear()
    base = runs["refine (SLSQP)"]
    for label, (out, wall, cpu, solves, load) in runs.items():
        print(f"{label:>22}: wall {wall:6.1f} s ({base[1] / wall:.2f}x refine's), CPU of the loops {cpu:6.1f} s "
              f"({base[2] / cpu:.2f}x), {solves} local solves in {rounds} interleaved rounds; load average "
              f"{', '.join(f'{v:.1f}' for v in load)} at their starts ({os.cpu_count()} cores)", flush=True)
    for label in list(runs)[1:]:
        _compare(label, base[0], runs[label][0], setups, q, ref.l_star, recorded,
                 resolve=_resolver(s, m, sols, setups, label != "IPOPT"))
    return runs


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--skip-growth", action="store_true")
    ap.add_argument("--skip-oscillator", action="store_true")
    ap.add_argument("--max-n", type=int, default=10000, help="largest LDE horizon of part (a)")
    ap.add_argument("--tol", type=float, default=1e-14, help="IPOPT tol of part (a)")
    ap.add_argument("--horizons", type=int, nargs="+", default=[10, 30, 50])
    ap.add_argument("--steps", type=int, default=42)
    ap.add_argument("--spacing", type=float, default=0.01, help="oscillator grid spacing of parts (b), (c) (seeds)")
    ap.add_argument("--skip-paper", action="store_true", help="skip part (c), the paper run's 143 loops")
    ap.add_argument("--jobs", type=int, default=2, help="processes per solver in part (c)")
    ap.add_argument("--shift", action="store_true", help="part (c): IPOPT also seeded with the shifted plan")
    ap.add_argument("--rounds", type=int, default=4, help="part (c): interleaved rounds of the solvers")
    args = ap.parse_args(argv)
    if not args.skip_growth:
        growth(args.max_n, args.tol)
    if not args.skip_oscillator:
        oscillator(args.horizons, args.steps, args.spacing)
    if not args.skip_paper:
        paper_loops(args.spacing, args.jobs, args.shift, rounds=args.rounds)


if __name__ == "__main__":
    main()
