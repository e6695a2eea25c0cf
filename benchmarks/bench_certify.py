"""Benchmark: SCIP's "gap 0" claims on Example 'Harmonic oscillator' against plans found by any method.

Issue 13 (certified global optima for the paper's continuous examples). The
paper's Example 'Harmonic oscillator' (``x+ = A x + B u``, ``l = x_1^3``,
``||x||_inf <= 1``, ``||u||_inf <= 0.1``) gives, per horizon ``N`` and state
``x``, the nonconvex polynomial program ``min sum_{k<N} w_k x_1(k)^3``
(undiscounted: ``w_k = 1``). SCIP (pyscipopt) solves it by
:func:`finite_empc.continuous._scip.scip_plan` (multiple shooting, ``x0``
fixed by equalities, epigraph objective) and usually says "optimal, gap 0".
This benchmark measures how far that claim can be trusted:

(a) The issue's instance, ``N = 17`` undiscounted from
    ``x = (-0.26089163450945924, 0.3307973367718855)``: SCIP in four
    configurations (default, presolving off, another random seed, dual
    reductions off), each with its claimed value, claimed (dual) bound, status,
    nodes and time, the numpy-simulated cost of its plan; and SCIP with
    ``u_0`` fixed to ``(-0.1, 0.1)`` (the issue: a plan of simulated cost
    ``-2.3878858337`` exists there).
(b) ``--instances`` (default 20) states that undiscounted closed loops from
    ``x0^1`` visit, ``N = 11..26`` (instance ``i``: ``N = 11 + i mod 16``, the
    state ``x(t)`` with ``t = 1 + 7 i mod 24`` of
    ``closed_loop(m, "x0^1", N, "undiscounted")``, repeated pairs skipped; a
    deterministic choice): SCIP in the four configurations on each.

Each configuration is run with two formulations of the same objective
(``--epigraph both``, the default): one epigraph variable for the whole sum
(the issue's formulation; columns ``default`` ... ``dual_off``) and one per
stage (``t_k >= x_1(k)^3``; columns ``ps:default`` ... ``ps:dual_off``).
Which configuration goes wrong depends on such details: on the instance of
(a), the issue's "default is wrong" is reproduced by ``ps:default``.

For every instance the best plan found by *any* method is the lowest
numpy-simulated cost of: every SCIP plan, the local solver (IPOPT, via
:func:`finite_empc.continuous.solve_ocp`) seeded with every SCIP plan and the
zero input, and (c) the certifier's plan when it is available. Reported:

* per instance, whether the configurations that claim gap 0 (status
  ``optimal``) disagree with each other by more than 1e-6;
* "SCIP's claim was wrong": a configuration whose claimed bound lies above the
  best simulated value + 1e-6 (it claimed a lower bound that a plan beats),
  counted per configuration and per instance.

(c) The certifier column: ``solve_ocp(m, x, N, "undiscounted", solver="global",
    time_limit=...)`` (the library's own branch and bound with exactly checked
    LP dual bounds, issue 13) with its value, verified bound, gap, whether it
    is certified, its nodes and wall time; "certifier not available" while it
    does not exist.

(d) ``--periods`` (default 7 9 11 13): the certified ``l^p``
    (``optimal_periodic_orbit(m, p, solver="global")``, time limit
    ``--certifier-time-limit``) with the lap's phase fixed
    (``Certificate.phase_fixed``, the default) and, right after it on the same
    ``p``, without (``_relaxation.PHASE_FIX = False``, the search before the phase
    fix): value, verified bound, gap, nodes and time of each, and the ratios.

(e) ``--horizons`` (default 50; the issue's target: one certified open loop at
    ``N = 50`` within 10 s): from ``x0^1``, undiscounted and linearly
    discounted, the certifier with a 10 s limit and with
    ``--certifier-time-limit`` (value, verified bound, gap, nodes, time), next
    to SCIP's default configuration on the same problem (its claim and the
    simulated cost of its plan) and the local solver's value.

SCIP's solutions meet its constraints only to its feasibility tolerance
(1e-6), so its claimed values lie up to a few 1e-6 below the simulated cost
of its own (clipped, polished) plans; disagreements are therefore counted at
two thresholds, 1e-6 (the issue's) and 1e-4 (different local optima).

Usage: ``python benchmarks/bench_certify.py [--time-limit 10] [--instances 20]
[--certifier-time-limit 60] [--no-certifier] [--epigraph single|per_stage|both] [--periods 7 9 11 13]
[--periods-only] [--horizons 50] [--horizons-only]``.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from finite_empc.continuous import closed_loop, oscillator_model, solve_ocp
from finite_empc.continuous._nlp import weights
from finite_empc.continuous._scip import EPIGRAPHS, SETTINGS, scip_plan
from finite_empc.discount import as_discount

ISSUE_STATE = (-0.26089163450945924, 0.3307973367718855)
ISSUE_N = 17
ISSUE_FIX = (-0.1, 0.1)
ISSUE_FIXED_VALUE = -2.3878858337
#: Two claimed values differing by more than this disagree; a bound above best + this is wrong.
TOL = 1e-6
#: Claims differing by more than this are different local optima, not tolerance noise.
BIG = 1e-4


def pick_instances(model, count):
    """``count`` deterministic ``(label, N, x)`` of states visited by undiscounted closed loops from x0^1.

    Candidate ``i`` is ``x(t)`` of the loop at ``N = 11 + i mod 16`` with ``t = 1 + 7 i mod 24``; a
    candidate whose ``(N, x)`` was already chosen (``x`` within 1e-9) is skipped.
    """
    loops, out, i = {}, [], 0
    while len(out) < count:
        N, t = 11 + i % 16, 1 + (7 * i) % 24
        i += 1
        if N not in loops:
            loops[N] = closed_loop(model, "x0^1", N, "undiscounted", steps=25)
        x = loops[N].states[t]
        if any(M == N and np.max(np.abs(np.subtract(y, x))) <= 1e-9 for _, M, y in out):
            continue
        out.append((f"b{len(out):02d}", N, tuple(float(v) for v in x)))
    return out


def configurations(epigraph):
    """``(name, scip_plan keywords)``: the four settings, per formulation ("ps:" marks per-stage epigraphs)."""
    forms = EPIGRAPHS if epigraph == "both" else (epigraph,)
    return [(("ps:" if e == "per_stage" else "") + s, dict(settings=s, epigraph=e)) for e in forms for s in SETTINGS]


def certify(model, x, N, time_limit, enabled):
    """The certifier's plan as a dict, or None (and a reason) when it is not available."""
    if not enabled:
        return None, "certifier skipped (--no-certifier)"
    start = time.perf_counter()
    try:
        plan = solve_ocp(model, x, N, "undiscounted", solver="global", time_limit=time_limit)
    except Exception as exc:  # noqa: BLE001 - the SCIP columns must not depend on the certifier
        missing = isinstance(exc, (TypeError, NotImplementedError, ImportError, AttributeError)) \
            or (type(exc) is ValueError and "solver=" in str(exc))
        return None, (f"certifier {'not available' if missing else 'failed'} after "
                      f"{time.perf_counter() - start:.1f} s ({type(exc).__name__}: {str(exc)[:100]})")
    elapsed = time.perf_counter() - start
    cert = getattr(plan, "certificate", None)
    nodes = getattr(cert, "nodes", None)
    if isinstance(nodes, (tuple, list)):  # the tree itself (Split and Leaf objects)
        nodes = len(nodes)
    return dict(value=float(plan.value), bound=float(getattr(plan, "bound", math.nan)),
                gap=float(getattr(plan, "gap", math.nan)), certified=getattr(plan, "certified", None),
                nodes=nodes, time=elapsed), None


def local_polish(model, x, N, plans):
    seeds = [p.inputs for p in plans if p.inputs is not None] + [np.zeros((N, model.input_dim))]
    try:
        return float(solve_ocp(model, x, N, "undiscounted", seeds=seeds).value)
    except Exception as exc:  # noqa: BLE001 - a failed local solve only loses one candidate
        print(f"    local solver failed: {type(exc).__name__}: {exc}")
        return math.inf


def fmt(v, width=14):
    return f"{v:{width}.10f}" if math.isfinite(v) else f"{v!s:>{width}}"


def run_instance(model, label, N, x, args, extra=()):
    """SCIP in the four configurations (and ``extra`` runs) on one instance; prints and returns a summary dict."""
    w = weights(as_discount("undiscounted"), N)
    print(f"[{label}] N = {N}, x = ({x[0]!r}, {x[1]!r})")
    print(f"    {'configuration':<18}{'claimed value':>15}{'claimed bound':>15}{'status':>11}{'nodes':>7}"
          f"{'time':>7}{'simulated':>15}")
    runs = {}
    for name, kwargs in args.configs + list(extra):
        r = scip_plan(model, x, N, w, time_limit=args.time_limit, **kwargs)
        runs[name] = r
        print(f"    {name:<18}{fmt(r.claimed_value, 15)}{fmt(r.claimed_bound, 15)}{r.status[:10]:>11}{r.nodes:>7}"
              f"{r.time:>7.2f}{fmt(r.simulated_value, 15)}")
    local = local_polish(model, x, N, runs.values())
    print(f"    {'local (IPOPT)':<18}{'':>55}{fmt(local, 15)}   seeded with the SCIP plans")
    cert, why = certify(model, x, N, args.certifier_time_limit, not args.no_certifier)
    if cert is None:
        print(f"    {why}")
    else:
        print(f"    {'certifier':<18}{fmt(cert['value'], 15)}{fmt(cert['bound'], 15)}  gap {cert['gap']:.2e} "
              f"certified {cert['certified']} nodes {cert['nodes']} {cert['time']:.2f} s")
    best = min([r.simulated_value for r in runs.values() if math.isfinite(r.simulated_value)] + [local]
               + ([cert["value"]] if cert else []))
    spread = {}
    for group, names in (("single", SETTINGS), ("all", [c for c, _ in args.configs])):
        claims = [runs[c].claimed_value for c in names if c in runs and runs[c].status == "optimal"]
        spread[group] = max(claims) - min(claims) if claims else 0.0
    wrong = [c for c in runs if runs[c].claimed_bound > best + TOL]
    print(f"    best simulated {best:.10f}; gap-0 claims spread {spread['all']:.3e}"
          f"{' (DISAGREE)' if spread['all'] > TOL else ''}; SCIP's claim was wrong: {', '.join(wrong) or 'none'}")
    return dict(label=label, N=N, runs=runs, best=best, local=local, cert=cert, spread=spread, wrong=wrong)


def summary(rows, configs):
    names = [c for c, _ in configs]
    print("\nclaimed values (gap 0 unless marked *: status not optimal), the best simulated plan, the spread of "
          "the gap-0 claims, the configurations whose claim was wrong")
    print(f"{'inst':<5}{'N':>3} " + "".join(f"{c:>16}" for c in names) + f"{'best found':>15}{'spread':>10}"
          f"{'wrong':>6}{'cert. bound':>14}{'cert. nodes':>12}{'cert. s':>8}")
    for r in rows:
        c = r["cert"]
        cert = (f"{fmt(c['bound'], 14)}{c['nodes']!s:>12}{c['time']:>8.2f}" if c else f"{'n/a':>14}{'':>12}{'':>8}")
        print(f"{r['label']:<5}{r['N']:>3} "
              + "".join(fmt(r["runs"][c].claimed_value, 15) + ("*" if r["runs"][c].status != "optimal" else " ")
                        for c in names)
              + f"{fmt(r['best'], 15)}{r['spread']['all']:>10.2e}{len(r['wrong']):>6}" + cert)
    n = len(rows)
    print()
    for group, what in (("single", "the four settings (single epigraph)"), ("all", f"all {len(names)} configurations")):
        if group == "single" and not set(SETTINGS) <= set(names):
            continue
        spreads = [r["spread"][group] for r in rows]
        print(f"{what}: gap-0 claims disagree by > {TOL:g} on {sum(x > TOL for x in spreads)} of {n} "
              f"instances, by > {BIG:g} on {sum(x > BIG for x in spreads)} (largest spread "
              f"{max(spreads, default=0.0):.4f})")
    for c in names:
        times, nodes = [r["runs"][c].time for r in rows], [r["runs"][c].nodes for r in rows]
        print(f"  {c:<16} claim wrong on {sum(c in r['wrong'] for r in rows):>2} / {n}; "
              f"status optimal on {sum(r['runs'][c].status == 'optimal' for r in rows):>2}, "
              f"error on {sum(r['runs'][c].status == 'error' for r in rows):>2}; "
              f"time mean {np.mean(times):.2f} s, max {np.max(times):.2f} s; nodes mean {np.mean(nodes):.0f}")
    certs = [r["cert"] for r in rows if r["cert"]]
    if certs:
        print(f"  {'certifier':<16} certified on {sum(bool(c['certified']) for c in certs)} / {len(certs)}; "
              f"time mean {np.mean([c['time'] for c in certs]):.2f} s, max {max(c['time'] for c in certs):.2f} s")
    print(f"SCIP's claim was wrong (claimed bound > best simulated + {TOL:g}): "
          f"{sum(len(r['wrong']) for r in rows)} of {n * len(names)} runs, "
          f"on {sum(bool(r['wrong']) for r in rows)} of {n} instances")


def periods(ps, time_limit):
    """Part (d): certified l^p with the phase fixed and without, back to back per p."""
    import finite_empc.continuous._relaxation as rel
    from finite_empc.continuous import optimal_periodic_orbit

    m = oscillator_model()
    print(f"\n(d) certified l^p with the lap's phase fixed and without (time limit {time_limit:g} s)")
    print(f"{'p':>3} {'phase':>6} {'l^p':>14} {'bound':>14} {'gap':>8} {'certified':>9} {'nodes':>7} {'s':>6}")
    saved = rel.PHASE_FIX
    try:
        for p in ps:
            got = {}
            for fix in (True, False):
                rel.PHASE_FIX = fix
                t = time.perf_counter()
                o = optimal_periodic_orbit(m, p, solver="global", time_limit=time_limit)
                got[fix] = (o.nodes, time.perf_counter() - t)
                print(f"{p:3d} {'fixed' if fix else 'free':>6} {o.l_star:14.10f} {float(o.bound):14.10f} "
                      f"{float(o.gap):8.1e} {str(o.certified):>9} {o.nodes:7d} {got[fix][1]:6.1f}", flush=True)
            print(f"    p = {p}: {got[False][0] / max(got[True][0], 1):.1f}x fewer nodes, "
                  f"{got[False][1] / got[True][1]:.1f}x less time with the phase fixed")
    finally:
        rel.PHASE_FIX = saved


def horizons(Ns, time_limit, scip_limit):
    """Part (e): certified open loops at long horizons from x0^1, 10 s and ``time_limit``, next to SCIP."""
    m = oscillator_model()
    x = m.initial_states["x0^1"]
    print("\n(e) certified open loops from x0^1 at long horizons (target: N = 50 certified within 10 s)")
    print(f"{'N':>3} {'discount':>12} {'limit':>6} {'value':>15} {'bound':>15} {'gap':>8} {'certified':>9} "
          f"{'nodes':>7} {'s':>6}")
    for N in Ns:
        for disc in ("undiscounted", "linear"):
            local = solve_ocp(m, x, N, disc).value
            best = local
            for limit in dict.fromkeys((10.0, float(time_limit))):
                t = time.perf_counter()
                plan = solve_ocp(m, x, N, disc, solver="global", time_limit=limit)
                best = min(best, plan.value)
                print(f"{N:3d} {disc:>12} {limit:6.0f} {plan.value:15.10f} {plan.bound:15.10f} {plan.gap:8.1e} "
                      f"{str(plan.certified):>9} {plan.nodes:7d} {time.perf_counter() - t:6.1f}", flush=True)
            r = scip_plan(m, x, N, weights(as_discount(disc), N), time_limit=scip_limit)
            if math.isfinite(r.simulated_value):
                best = min(best, r.simulated_value)
            wrong = r.status == "optimal" and r.claimed_bound > best + TOL
            print(f"    local (IPOPT) {local:.10f}; SCIP default: claimed {r.claimed_value:.10f}, bound "
                  f"{r.claimed_bound:.10f}, {r.status}, {r.nodes} nodes, {r.time:.1f} s, simulated "
                  f"{r.simulated_value:.10f}; best plan {best:.10f}; SCIP's claim was "
                  f"{'WRONG' if wrong else 'not refuted'}", flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--time-limit", type=float, default=10.0, help="SCIP's time limit per run (s)")
    ap.add_argument("--instances", type=int, default=20, help="closed-loop states in part (b) (0: skip)")
    ap.add_argument("--certifier-time-limit", type=float, default=60.0, help="the certifier's time limit (s)")
    ap.add_argument("--no-certifier", action="store_true", help="skip the certifier column")
    ap.add_argument("--epigraph", choices=("single", "per_stage", "both"), default="both",
                    help="SCIP's objective formulation(s): one epigraph variable, one per stage, or both")
    ap.add_argument("--periods", type=int, nargs="*", default=[7, 9, 11, 13],
                    help="part (d): certified l^p with and without the phase fix (none: skip)")
    ap.add_argument("--periods-only", action="store_true", help="run part (d) only")
    ap.add_argument("--horizons", type=int, nargs="*", default=[50],
                    help="part (e): certified open loops from x0^1 at these horizons (none: skip)")
    ap.add_argument("--horizons-only", action="store_true", help="run part (e) only")
    args = ap.parse_args(argv)
    args.configs = configurations(args.epigraph)
    m = oscillator_model()
    start = time.perf_counter()
    if args.periods_only or args.horizons_only:
        if args.periods_only:
            periods(args.periods, args.certifier_time_limit)
        if args.horizons_only:
            horizons(args.horizons, args.certifier_time_limit, args.time_limit)
        print(f"\ntotal {time.perf_counter() - start:.1f} s")
        return

    print(f"(a) the issue's instance: N = {ISSUE_N} undiscounted (SCIP time limit {args.time_limit:g} s)")
    a = run_instance(m, "a", ISSUE_N, ISSUE_STATE, args,
                     extra=[("fix u0=(-.1,.1)", dict(fix_first=ISSUE_FIX))])
    fixed = a["runs"]["fix u0=(-.1,.1)"]
    print(f"    u_0 fixed to {ISSUE_FIX}: simulated {fixed.simulated_value:.10f} (issue: {ISSUE_FIXED_VALUE}); "
          f"configurations whose claimed bound is above it: "
          f"{', '.join(c for c, _ in args.configs if a['runs'][c].claimed_bound > fixed.simulated_value + TOL) or 'none'}")

    rows = []
    if args.instances > 0:
        print(f"\n(b) {args.instances} states visited by undiscounted closed loops from x0^1 (N = 11..26)")
        for label, N, x in pick_instances(m, args.instances):
            rows.append(run_instance(m, label, N, x, args))
        summary(rows, args.configs)
    if args.periods:
        periods(args.periods, args.certifier_time_limit)
    if args.horizons:
        horizons(args.horizons, args.certifier_time_limit, args.time_limit)
    print(f"\ntotal {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
