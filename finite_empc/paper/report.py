"""``REPORT.md``: our numbers next to the paper's, and where we differ from the paper.

:func:`write_report` turns the findings of the steps of
:data:`finite_empc.paper.run.FIGURES` into one section each and collects their
differences from the paper into the list at the top of the report.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from ._text import number as _g
from .data import PAPER_LSTAR, PAPER_P_STAR, PAPER_SS_HORIZON, PAPER_T0
from .growth import GROWTH_PAPER_RESOLUTION, GrowthFigure
from .motivating import MotivatingFigure
from .oscillator import (PERIOD_LIMITS, PERIOD_TIME_LIMIT, WAIT_HORIZON, GridConvergence, OscillatorStudy,
                         PeriodFigure)
from .refined import (
    REFINE_HORIZONS,
    REFINE_SHIFT,
    REFINE_SPREAD,
    REFINE_STEPS,
    SS_MAX_PERIOD,
    SS_NEAR,
    RefinedStudy,
)
from .verdicts import disputed_from

if TYPE_CHECKING:
    from pathlib import Path

    from .run import Run

__all__ = ["write_report"]

#: The window of J^tr in words (Example 'Harmonic oscillator', point (iii)).
_WINDOW = f"T = {PAPER_T0}..{PAPER_T0 + PAPER_P_STAR - 1}"


def write_report(run: Run, findings) -> Path:
    """Write ``REPORT.md`` into ``run.out`` from the steps' findings (None: a step with nothing to say)."""
    diffs, sections = [], []
    for finding in findings:
        for d, s in _texts(finding):
            diffs += d
            sections.append(s)
    d, s = disputed_from(findings)
    diffs += d
    sections += [s] if s else []
    head = [
        "# finite_empc: reproduction of Schwenkel et al., linearly discounted economic MPC\n",
        f"Settings: `{run.quality}`. Total time {time.perf_counter() - run.t0:.1f} s, peak memory {_peak_rss_gb():.2f} GB.",
        "PNG figures were written." if run.plt is not None else
        "matplotlib is not installed (`pip install 'finite_empc[plot]'`): data only, no PNG figures.",
        "",
    ]
    report = run.out / "REPORT.md"
    differences = "## Where we differ from the paper\n\n" + "\n".join(f"- {d}" for d in diffs) + "\n"
    report.write_text("\n".join(head) + "\n" + differences + "\n" + "\n".join(sections)
                      + "\n## Files\n\n" + "\n".join(f"- `{f}`" for f in run.files) + "\n")
    return report


def _texts(finding) -> list:
    """``[(differences, section), ...]`` of one step's finding."""
    if finding is None:
        return []
    if isinstance(finding, OscillatorStudy):
        return [_oscillator(finding)] + ([_refined(finding.refined)] if finding.refined is not None else [])
    from .certified import CertifiedStudy, certified_section
    from .discounts import DiscountStudy, discount_section

    text = {MotivatingFigure: _motivating, PeriodFigure: _period, GrowthFigure: _growth,
            GridConvergence: _convergence, CertifiedStudy: certified_section,
            DiscountStudy: discount_section}[type(finding)]
    return [text(finding)]


def _peak_rss_gb() -> float:
    """Peak resident memory of this process or its largest worker in GB (0 where the platform does not tell)."""
    try:
        import resource

        self_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # kB on Linux
        child_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss  # the largest worker (shared pages count)
        return max(self_kb, child_kb) / 1e6
    except (ImportError, AttributeError):  # pragma: no cover - not on Linux
        return 0.0


# ------------------------------------------------------------------ Fig. 'fig_motiv_exmp'
def _motivating(f: MotivatingFigure):
    r = {row.N: row for row in f.rows}
    diffs = [f"Fig. 'fig_motiv_exmp': none; our exact fractions match the paper's printed numbers to "
             f"{max(f.dev_linear, f.dev_undiscounted):.1e}."]
    return diffs, (
        "## Fig. 'fig_motiv_exmp' (motivating example)\n\n"
        "Exact, from the motivating example (`x+ = u`, eps = 1/2, x0 = -1), N = 1..50, "
        "`J_N(x0,u1) - J_N(x0,u2)`.\n\n"
        f"| quantity | ours | paper |\n|---|---|---|\n"
        f"| linear, N = 3 | {r[3].linear} | {r[3].paper_linear} |\n"
        f"| linear, N = 50 | {r[50].linear} | {r[50].paper_linear} |\n"
        f"| undiscounted, odd / even N | {r[3].undiscounted} / {r[2].undiscounted} | "
        f"{r[3].paper_undiscounted} / {r[2].paper_undiscounted} |\n\n"
        f"Largest deviation from the paper's printed numbers over N = 1..50: linear {f.dev_linear:.1e}, "
        f"undiscounted {f.dev_undiscounted:.1e} (the paper prints 15 digits; our values are exact fractions, "
        "closed form `-(N-1)/(4N)` for odd N and `-(N+2)/(4N)` for even N). "
        f"Going to the orbit at once is strictly better with the linear discount for every N >= 2: {f.go_at_once}; "
        f"undiscounted only for even N: {f.undiscounted_even}. At N = 1 both strategies cost the same.\n")


# ------------------------------------------------------------------ Fig. 'optimal_period_length'
def _period(f: PeriodFigure):
    P = f.max_period
    loc = (lambda p: f"{f.local[p - 1]:.10f}") if f.local is not None else (lambda p: "-")
    rows = "\n".join(f"| {p} | {f.costs[p - 1]:.6f} | {loc(p)} | {_g(f.paper.get(p), 10)} |"
                     for p in (1, 2, 3, 5, 6, 7, 12, 13, 22, 40, 100) if p <= P)
    diffs = [f"Fig. 'optimal_period_length': the grid's l^p lie above the paper's (at p = {PAPER_P_STAR} by "
             f"{f.gap:.3f}) because the figure uses a coarse grid (spacing {f.spacing}); the shape (minimum at "
             f"every multiple of {PAPER_P_STAR}: {f.at_min}) agrees."]
    paper_max = max(f.paper)
    local = ""
    if f.local is not None:
        common = [p for p in range(1, P + 1) if f.paper.get(p) is not None]
        lower = {p: f.local[p - 1] - f.paper[p] for p in common if f.local[p - 1] < f.paper[p] - 1e-6}
        higher = {p: f.local[p - 1] - f.paper[p] for p in common if f.local[p - 1] > f.paper[p] + 1e-6}
        local = (f"Continuous l^p for every p = 1..{P} (`continuous.orbit_costs`: IPOPT from the grid's best closed "
                 f"walk, the best laps of the divisors and concatenations of two shorter laps; {f.local_seconds:.0f} "
                 f"s; every lap periodic and inside the boxes to {f.local_violation:.1e}). These are local optima, "
                 f"upper bounds on l^p: where one lies below the paper's value, the paper's is not the minimum. Below "
                 f"the paper by more than 1e-6 at {len(lower)} periods"
                 + (f" ({', '.join(f'p = {p}: {d:.1e}' for p, d in sorted(lower.items()))})" if lower else "")
                 + f"; above it by more than 1e-6 at {len(higher)}"
                 + (f" ({', '.join(f'p = {p}: +{d:.1e}' for p, d in sorted(higher.items()))}: our local search "
                    "missed, no verdict)" if higher else "") + ".\n\n")
        exact = {p: v for p, v in (f.exact_upper or {}).items() if v[2]}  # v[2]: proven in exact arithmetic
        if lower:
            diffs.append(f"Fig. 'optimal_period_length': at p = {', '.join(map(str, sorted(lower)))} we found "
                         f"p-periodic orbits (IPOPT, periodic and in the boxes to {f.local_violation:.0e}) whose mean "
                         f"cost is {min(-d for d in lower.values()):.1e} to {max(-d for d in lower.values()):.1e} "
                         "below the paper's l^p: the paper's values there are not the minimum"
                         + (f" (proven at p = {', '.join(map(str, sorted(exact)))}: the exact periodic orbit of each "
                            "lap (its last input solved exactly so that it closes), computed in rational arithmetic with "
                            "the float64 data exact, lies inside "
                            f"the boxes with margin >= {min(v[1] for v in exact.values()):.1e} and its exact mean cost "
                            "is below the paper's)" if exact else "") + ".")
        if exact:
            local += ("Exact check of the laps below the paper (`continuous.certificate.exact_orbit`): "
                      + ", ".join(f"p = {p}: mean {v[0]:.10f}, margin {v[1]:.1e}" for p, v in sorted(exact.items()))
                      + ".\n\n")
    certified = ""
    if f.certified:
        def verdict(p, v):
            paper = f.paper.get(p)
            if paper is None or not v[3]:
                return "no paper value" if paper is None else "not certified"
            if paper < v[1]:
                return f"paper {v[1] - paper:.1e} below the proven bound: not attainable in this model"
            if paper > v[0]:
                return f"paper {paper - v[0]:.1e} above the certified optimum (not optimal)"
            return "paper within [bound, value]: confirmed"

        crow = "\n".join(f"| {p} | {f.costs[p - 1]:.6f} | {v[0]:.10f} | {v[1]:.10f} | {v[2]:.1e} | "
                          f"{_g(f.paper.get(p), 10)} | {verdict(p, v)} | {v[4]} | {v[5]:.1f} |"
                          for p, v in f.certified.items())
        below = {p: v[1] - f.paper[p] for p, v in f.certified.items() if v[3] and f.paper.get(p) is not None
                 and f.paper[p] < v[1]}
        close = all(v[3] and f.paper.get(p) is not None and v[1] - 5e-7 <= f.paper[p] <= v[0] + 5e-7
                    for p, v in f.certified.items() if f.paper.get(p) is not None)
        diffs.append(
            f"Fig. 'optimal_period_length', continuous and certified (p = {', '.join(map(str, f.certified))}): "
            + ("the certified l^p agree with the paper's to its printed 6 digits; " if close else "")
            + (f"the paper's full-precision values lie below the proven lower bounds at p = {sorted(below)} (by "
               f"{min(below.values()):.1e} to {max(below.values()):.1e}): no orbit of this model (float64 data of the "
               "exact discretisation, boxes met exactly) attains them, so the paper's last digits come from a solver "
               "tolerance (an orbit slightly outside X) or slightly different data" if below else "the paper's values lie within the "
               "certified intervals")
            + "; the grid's values lie above by its discretisation error.")
        certified = (
            "\nCertified continuous l^p (`optimal_periodic_orbit(..., solver='global')`: the best lap found by IPOPT "
            "and the LP relaxations, periodic to 1e-9; the bound proven in exact arithmetic by the branch-and-bound "
            f"certificate, the lap's phase fixed; at most {PERIOD_TIME_LIMIT:g} s per period"
            + "".join(f", p = {p}: {s:g} s and {n:,} nodes" for p, (s, n) in PERIOD_LIMITS.items() if p in f.certified)
            + "), against the paper's "
            "figure data at full precision:\n\n"
            "| p | grid | value | proven bound | gap | paper | verdict | nodes | s |\n"
            "|---|---|---|---|---|---|---|---|---|\n" + crow + "\n")
    storage = ""
    if f.storage is not None:
        bound, l_star, gap, ok, leaves, seconds, fitted = f.storage
        below = sorted(p for p, v in f.paper.items() if v < bound)
        storage = (
            "\nA lower bound on l^p for every period at once (`continuous.storage.storage_function`: a polynomial "
            "storage lambda of degree 6 with g = l - c + lambda(x) - lambda(Ax + Bu) >= 0 proven on all of "
            "X x U with Ax + Bu in X by a box branch and bound, g expanded exactly, float64 bounds with a rigorous "
            f"rounding term; {'fitted in this run' if fitted else 'stored coefficients, proven again in this run'}, "
            f"{leaves} leaves, {seconds:.1f} s): "
            + (f"l^p >= {bound:.13f} for every p, and the exact 6-periodic orbit costs {l_star:.13f}, so p* = "
               f"{PAPER_P_STAR} is an optimal period and l^(6k) = l* for every k to a certified gap of {gap:.1e}."
               if ok else f"not certified (gap {gap:.1e}).") + "\n")
        if ok:
            diffs.append(f"Fig. 'optimal_period_length': the paper's 'optimal period length p* = {PAPER_P_STAR}' is "
                         f"certified for the continuous model (every l^p >= {bound:.10f}, the 6-periodic orbit within "
                         f"{gap:.1e} of it)"
                         + (f"; the paper's l^p at p = {below} lie below that bound (by up to "
                            f"{max(bound - f.paper[p] for p in below):.1e}): no orbit of this model attains them"
                            if below else "") + ".")
    return diffs, (
        "## Fig. 'optimal_period_length' (oscillator, l^p by period)\n\n"
        f"Grid: spacing {f.spacing} ({f.n_states} states, {f.n_transitions} transitions, inner rule), "
        f"p = 1..{P}, exact minimum over closed walks of length p on the grid ({f.elapsed:.1f} s). "
        + ("" if P >= paper_max else f"The paper goes to p = {paper_max}; `--quick` stops at {P}. ")
        + "A coarse grid is used for this figure because `orbit_costs` costs grow quickly with the grid "
        "(see docs/orbits.md).\n\n"
        "| p | l^p grid | l^p continuous, local | l^p paper |\n|---|---|---|---|\n" + rows + "\n\n" + local +
        f"Least l^p at p = {f.best} (paper: p* = {PAPER_P_STAR}); every multiple of {PAPER_P_STAR} attains the "
        f"minimum: {f.at_min}. Grid values lie above the paper's (the inner rule gives upper bounds; the gap is the "
        "grid's discretisation error and shrinks with the spacing).\n" + storage + certified)


# ------------------------------------------------------------------ Figs. 'ss', 'aap', 'tp' on the grid
_PAPER_SAYS = {"x0^1": "stays at x0^1", "x0^2": f"trapped in a {PAPER_P_STAR}-periodic orbit around x0^1",
               "x0^3": "finds the optimal orbit"}


def _behaviour(excess, period, transient_length):
    """``(kind, words)`` of a grid closed loop: kind ``"stays"``, ``"reaches"`` (the optimal orbit) or ``"ends"``."""
    if period == 1 and transient_length == 0:
        return "stays", f"stays at its initial state forever (J_av - l* = {excess:.4g})"
    if abs(excess) <= 1e-9:
        return "reaches", f"reaches the optimal grid orbit after {transient_length} steps"
    return "ends", f"ends in a {period}-periodic cycle after {transient_length} steps, J_av - l* = {excess:.3g}"


def _oscillator(f: OscillatorStudy):
    aap, tp = f.paper_aap, f.paper_tp
    tpl = tp["linear"]

    def ex(k, N):
        return f.excess[(k, N)]

    def tr(k, N):
        return f.transient[(k, N)]

    behaviour = {k: _behaviour(*v) for k, v in f.loops.items()}
    differs = {"x0^1": lambda kind: kind != "stays", "x0^2": lambda kind: kind == "reaches",
               "x0^3": lambda kind: kind != "reaches"}
    diffs = [f"Fig. 'ss', from {k}: on the grid undiscounted MPC (N = {PAPER_SS_HORIZON}) {words}; the paper: "
             f"{_PAPER_SAYS[k]}." for k, (kind, words) in behaviour.items() if differs[k](kind)]
    extra_stay = sorted(set(f.stays) - set(f.paper_stays))
    if extra_stay:
        diffs.append(f"Fig. 'aap': undiscounted MPC also stays at x0^1 for N in {extra_stay}, where the paper's "
                     f"MPC leaves; at N = {WAIT_HORIZON} the exact grid optimum waits by a margin of "
                     f"{f.wait_margin:.1e} (it shrinks with the spacing; the refined check in the section 'Refined "
                     "continuous closed loops' compares the two continuous local optima).")
    if f.lde_missed:
        diffs.append(f"Fig. 'aap': LDE-MPC misses the optimal grid orbit for N in {f.lde_missed}.")
    diffs.append("Fig. 'aap': where LDE-MPC and p*-step MPC reach the orbit, J_av - l* is exactly 0 on the grid; "
                 "the paper's 2.35e-5 there is reproduced by the refined continuous loops (below).")
    if min(f.pstep_optimal, default=99) < 11:
        diffs.append(f"Fig. 'aap': p*-step MPC reaches the optimal orbit from N = {min(f.pstep_optimal)} on the grid "
                     "(paper: N >= 11).")
    dev = f.tp_deviation
    worst_N = max(dev, key=dev.get)
    diffs.append(f"Fig. 'tp': LDE-MPC's J^tr differs from the paper's by up to {dev[worst_N]:.3f} (N = {worst_N}) for "
                 "N >= 15 (target 0.03): the grid restricts the transient path to grid points, an error that "
                 "shrinks roughly in proportion to the spacing (measured: 0.105 at spacing 0.01, 0.052 at 0.005, "
                 "`--fine`).")
    how = ("uniform grid plus the coordinates of the refined optimal orbit (`models.OSCILLATOR_REFINED_ORBIT`, "
           "computed by a local solve from a 0.04 grid's optimal orbit, mean cost -0.2056156787)"
           if f.aligned else "plain uniform grid")
    ss_rows = "\n".join(f"| {k} | {words} | {_PAPER_SAYS[k]} |" for k, (_, words) in behaviour.items())
    sel_rows = "\n".join(
        f"| {N} | {_g(ex('undiscounted', N))} | {_g(aap['undiscounted'].get(N))} "
        f"| {_g(ex('linear', N))} | {_g(aap['linear'].get(N))} "
        f"| {_g(ex('pstep', N))} | {_g(aap['pstep'].get(N))} "
        f"| {tr('undiscounted', N):.4f} | {_g(tp['undiscounted'].get(N))} "
        f"| {tr('linear', N):.4f} | {_g(tpl.get(N))} "
        f"| {tr('pstep', N):.4f} | {_g(tp['pstep'].get(N))} |" for N in (2, 3, 6, 9, 12, 15, 21, 27, 33, 45, 50))
    lstar, refined = f.l_star, f.refined_l_star
    return diffs, (
        "## Example 'Harmonic oscillator' on the grid (Figs. 'ss', 'aap', 'tp')\n\n"
        f"Grid: {how}; spacing {tuple(round(h, 5) for h in f.spacing)}, {f.n_states} states, {f.n_transitions} "
        f"transitions (inner rule: every grid move is a feasible move of the continuous system). "
        f"Whole study (grid, orbit, two DP sweeps to N = 50, 3 x 49 closed loops, 3 loops for Fig. 'ss'): "
        f"{f.elapsed:.1f} s.\n\n"
        f"- optimal grid orbit: p*_grid = {f.period} (paper {PAPER_P_STAR}), l*_grid = {lstar:.7f} (paper "
        f"{PAPER_LSTAR}; {100 * (lstar - PAPER_LSTAR) / abs(PAPER_LSTAR):+.2f} %), unique: {f.unique}; farthest "
        f"paper orbit point from the grid orbit: {f.orbit_distance:.4f} (grid spacing {max(f.spacing):.4f}).\n"
        + (f"- continuous l* (`continuous.optimal_periodic_orbit`, IPOPT from the grid orbit; a local optimum): {refined:.9f}, minus paper {refined - PAPER_LSTAR:+.1e}; "
           f"gap l*_grid - l* = {lstar - refined:.2e}.\n" if refined is not None else "- continuous orbit skipped (casadi missing).\n")
        + f"- `J_av - l*` below is measured against l*_grid, `J^tr` against l*_grid with p = {PAPER_P_STAR} "
        f"({_WINDOW}).\n\n"
        f"### Fig. 'ss': undiscounted MPC, N = {PAPER_SS_HORIZON}\n\n| from | grid | paper |\n|---|---|---|\n"
        + ss_rows + "\n\n"
        "### Figs. 'aap' and 'tp'\n\n"
        f"- undiscounted MPC stays at x0^1 forever for N in {f.stays} (paper: N = 3 and N >= 15 with N mod "
        f"{PAPER_P_STAR} = 3, i.e. {f.paper_stays}).\n"
        f"- LDE-MPC reaches the optimal grid orbit (J_av = l*_grid to 1e-9) for N in {f.lde_optimal}; "
        + ("for every N >= 15, as in the paper." if not f.lde_missed else
           f"NOT for N in {f.lde_missed} of N >= 15 (the paper: every N >= 15).")
        + f"\n- p*-step MPC (apply {f.period}) reaches it for N in {f.pstep_optimal} (paper: all N >= 11).\n"
        f"- LDE-MPC's J^tr minus the paper's for N >= 15: max |diff| = {dev[worst_N]:.4f} at N = {worst_N} "
        "(target 0.03).\n"
        f"- LDE-MPC has the best J^tr of the three schemes for N in {f.lde_best} (paper: every N >= 14).\n"
        f"- N = {WAIT_HORIZON}, undiscounted, at x0^1: on the grid the best plan that waits beats the best plan that "
        f"leaves by {f.wait_margin:.3e} (in J_{WAIT_HORIZON} units; > 0 means waiting is the exact grid optimum). "
        f"The paper's MPC leaves x0^1 at N = {WAIT_HORIZON} (Fig. 'aap': J_av - l* = 2.3e-5); the exact grid "
        "solution waits there.\n\n"
        "| N | J_av-l* und | paper | lin | paper | p*-step | paper | J^tr und | paper | lin | paper | p*-step | paper |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n" + sel_rows + "\n\n"
        "Full table: `aap_tp.csv`.\n")


# ------------------------------------------------------------------ refined continuous closed loops
def _refined(f: RefinedStudy):
    res, off = f.results, f.off
    diffs = [
        "Fig. 'tp' with refined continuous closed loops (IPOPT (local optima) at every step, seeded by the grid and "
        f"the shifted previous plan): LDE-MPC's J^tr is "
        f"within {f.lde_deviation:.1e} of the paper for N >= 15 (worst N = {f.lde_worst}); the grid alone is off by "
        f"up to 0.1 there. Refined loops differ from the paper by more than 1e-4 at N = {off['linear']} (LDE), "
        f"{off['pstep']} (p*-step) and {off['undiscounted']} (undiscounted): different local optima of a "
        "continuous problem; see the refined section."]
    if f.jav_lde:
        diffs.append(
            f"Fig. 'aap': the refined continuous LDE-MPC and p*-step loops (N >= 15) settle on a "
            f"{PAPER_P_STAR}-periodic orbit about 0.0066 from the optimal one, J_av - l* between "
            f"{min(f.jav_lde):.4e} and {max(f.jav_lde):.4e} (paper {min(f.jav_paper, default=float('nan')):.4e} to "
            f"{max(f.jav_paper, default=float('nan')):.4e}): the paper's 2.35e-5 is a property of the continuous "
            "closed loop, not solver noise. On the grid the same loops reach the optimal orbit exactly "
            "(J_av - l*_grid = 0): the nearby off-optimal cycle is not a grid cycle.")
    c = f.certified
    if c:
        diffs.append(
            f"Fig. 'aap', N = {WAIT_HORIZON}, undiscounted, x0^1: grid {_verdict(f.grid_margin)} (margin "
            f"{f.grid_margin:+.1e}) | local: "
            + (_verdict(f.margin) + f" (margin {f.margin:+.1e})" if f.leaves else
               "waits (the leaving seed refines back to waiting)")
            + " | certified: "
            f"{'waits' if c['waits'] else 'leaves'} (gap {c['gap']:.1e}, smallest margin {c['margin']:.1e} at "
            f"distance {c['distance']:g}) | paper: leaves (J_av - l* = 2.3e-5). "
            + (("The certificate confirms the grid; the paper's N = 9 point is not the optimal MPC."
                if c["waits"] else "The certificate confirms the paper.") if c["determined"] else
               "Undetermined at step 0."))
    for name, v in f.ss.items():
        diffs.append(f"Fig. 'ss', x0^2, refined continuous loop ({name}): ends "
                     + ("next to the optimal orbit (as the grid loop)" if v[1] < SS_NEAR else
                        "away from the optimal orbit (as the paper's)")
                     + f", farthest final state {v[1]:.3g} from it, {v[2]:.3g} from x0^1.")
    sel = [N for N in (2, 4, 7, 9, 14, 15, 18, 19, 20, 24, 30, 34, 39, 45, 50)
           if any((k, N) in res for k in f.schemes)]
    table = "\n".join(
        f"| {N} | " + " | ".join(
            (f"{res[(k, N)][0]:.6f} | {_g(res[(k, N)][1], 7)}" if (k, N) in res else "- | -") for k in f.schemes) + " |"
        for N in sel)
    ss_lines = "".join(
        f"- Fig. 'ss', from x0^2, undiscounted N = {PAPER_SS_HORIZON}, refined with {name}: ends "
        + (f"in a {v[3]}-periodic orbit" if v[3] else f"without a period <= {SS_MAX_PERIOD} after 60 steps")
        + (" next to the optimal orbit" if v[1] < SS_NEAR else " away from the optimal orbit")
        + f" (J_av - l* = {v[0]:.3g}; farthest final state from the optimal orbit {v[1]:.3g}, from x0^1 "
        f"{v[2]:.3g}); the paper: {_PAPER_SAYS['x0^2']}.\n"
        for name, v in f.ss.items())
    H = REFINE_HORIZONS
    margin, waits, leaves = f.margin, f.plans["waits"], f.plans["leaves"]
    return diffs, (
        "## Refined continuous closed loops (Figs. 'tp', 'aap', 'ss')\n\n"
        "`finite_empc.continuous.closed_loop`: at every MPC step the continuous horizon-N problem is "
        "solved locally (IPOPT with exact derivatives, multiple shooting) from the grid's optimal open loop of the nearest grid state and "
        f"from the grid's plans of horizons N-{REFINE_SPREAD}..N+{REFINE_SPREAD} and {H[0]}, {H[1]}, ..., {H[-1]} "
        "(at the first solve for the 1-step schemes, at every solve for p*-step MPC)"
        + (" and from the previous plan shifted" if REFINE_SHIFT else "")
        + "; the lowest local optimum's "
        f"first input(s) drive the continuous state. {REFINE_STEPS} steps per loop, J^tr over {_WINDOW} against "
        f"the refined l* = {f.l_star:.10f}; J_av estimated from the last {PAPER_P_STAR} steps (change from the "
        f"{PAPER_P_STAR} before: max {f.max_settle:.1e}). Time: {f.elapsed:.1f} s for {f.n_loops} loops. Full table: "
        "`tp_aap_refined.csv`.\n\n"
        "| N | LDE J^tr | paper | p*-step J^tr | paper | undiscounted J^tr | paper |\n"
        "|---|---|---|---|---|---|---|\n" + table + "\n\n"
        f"- LDE-MPC, N >= 15: max |J^tr - paper| = {f.lde_deviation:.2e} (N = {f.lde_worst}); target 0.03.\n"
        f"- J^tr off the paper by more than 1e-4: LDE {off['linear']}, p*-step {off['pstep']}, undiscounted "
        f"{off['undiscounted']}. Where two closed loops differ, at least one of the two solvers took a "
        "local optimum that is not global at some step; J^tr alone cannot tell which (the MPC cost is not the "
        "closed-loop cost): the certified loops of `--certify` decide where they reach (the section 'Who was "
        "right'). Each refined step keeps the lowest of its seeds' local optima.\n"
        f"- N = {WAIT_HORIZON}, undiscounted, at x0^1: the grid's best plan that waits refines to {waits:.6f}, "
        f"its best plan that leaves to {leaves:.6f} (margin {margin:+.2e}"
        + ("" if f.leaves else "; the leaving seed refines back to a plan that stays at x0^1")
        + "). "
        + (f"Waiting is the better of the two continuous local optima: the paper's MPC, which leaves x0^1 at "
           f"N = {WAIT_HORIZON}, most likely used a worse local optimum there (unless a better leaving plan exists "
           "that the grid's best leaving plan does not lead to).\n" if f.leaves and margin > 1e-9 else
           "Leaving is better in the continuous problem: waiting on the grid is a discretisation effect.\n"
           if f.leaves and margin < -1e-9 else "The grid seeds do not settle the question.\n")
        + _certified_wait(f.certified)
        + ss_lines)


def _verdict(margin: float) -> str:
    """``waits``/``leaves``/``tie`` from a margin (best leaving minus best waiting)."""
    return "waits" if margin > 1e-9 else "leaves" if margin < -1e-9 else "tie"


def _certified_wait(c) -> str:
    """The certified N = 9 verdict (``RefinedStudy.certified``) as a report line."""
    if not c:
        return ""
    verdict = ("waits at x0^1" if c["waits"] else "leaves x0^1") + (
        "" if c["determined"] else " (undetermined: the margin is not proven)")
    return (f"- Certified (`solve_ocp(..., solver='global')`, bound proven in exact arithmetic): at N = "
            f"{WAIT_HORIZON}, undiscounted, from x0^1 the optimum is {c['value']:.10f} (bound {c['bound']:.10f}, "
            f"gap {c['gap']:.1e}, {'certified' if c['certified'] else 'not certified'}); its first input "
            f"{[round(v, 12) for v in c['first_input']]} {verdict}; every plan whose first input differs from it by "
            f">= {c['distance']:g} costs at least {c['margin']:.2e} more ({c['nodes']} nodes, {c['elapsed']:.1f} s). "
            + ("Verdict: the grid and the local solver are right, the paper's MPC, which leaves x0^1 at "
               f"N = {WAIT_HORIZON}, did not use the optimal plan there.\n" if c["waits"] and c["determined"] else
               "Verdict: the paper is right, waiting is not optimal.\n" if c["determined"] else
               "Verdict: undetermined.\n"))


# ------------------------------------------------------------------ Fig. 'conv_speed'
def _growth(f: GrowthFigure):
    NL, NU = list(f.linear), list(f.undiscounted)
    ratios, ratios_u = f.linear_ratios, f.undiscounted_ratios
    diffs = [f"Fig. 'conv_speed': our J_av - l* is {min(ratios):.2f}..{max(ratios):.2f} times the paper's "
             f"for LDE-MPC and {min(ratios_u):.2f}..{max(ratios_u):.2f} times for undiscounted MPC (grid "
             f"resolution; slope {f.slope:.3f} against the paper's {f.paper_slope:.3f})."]
    sel = "\n".join(f"| {N} | {e:.3e} | {p:.3e} |" for N, (e, p) in f.linear.items()
                    if N in (1, 2, 5, 10, 23, 54, 130, 309, 737, 1758, 4193, 10000))
    selu = "\n".join(f"| {N} | {e:.3e} | {p:.3e} |" for N, (e, p) in f.undiscounted.items() if N in (1, 3, 6, 9, 12, 15))
    r = f.refined
    if r is None:
        refined = "\nContinuous growth steady states skipped (CasADi missing).\n"
    else:
        rl, ru = r.linear_ratios, r.undiscounted_ratios
        wr, ws, wn = r.worst
        lr, _, ln = r.worst_linear
        below = ", ".join(f"{s} N = {n} ({res:.0e})" for s, n, res in r.imprecise) or "none"
        solver = (f"{r.solver.upper()} with exact derivatives (CasADi), tol {r.tolerance:g}; the fixed point of the "
                  "MPC map x -> mu_N(x) by `mpc_steady_state` (Aitken/secant-accelerated, warm-started MPC solves, "
                  f"|mu_N(xbar) - xbar| <= {r.max_residual:.1e})")
        convex = ("The growth problem is convex, so IPOPT's local optimum is the global one, i.e. mu_N: with x+ = u the "
                  "horizon-N cost is sum_k w_k l(u_{k-1}, u_k), each term -log of the concave 5 x^0.34 - u (convex), "
                  "the weights w_k >= 0 and the constraints convex.")
        diffs.append(f"Fig. 'conv_speed', continuous closed-loop steady states at all {len(rl)} LDE horizons (every row) the paper "
                     f"prints (N <= {max(r.linear_horizons)}) and undiscounted N = {min(r.undiscounted_horizons)}.."
                     f"{max(r.undiscounted_horizons)} ({solver}): ratio ours/paper of J_av - l* = l(xbar, xbar) - l* "
                     f"within 1 +- {abs(lr - 1):.1e} for LDE-MPC (worst N = {ln}) and worst {wr:.8f} overall "
                     f"({ws} N = {wn}) over the rows within the paper's own precision; the rows below it (the paper's "
                     f"float64 value l(xbar, xbar) - l* is a multiple of ulp(l*) = 2^-52, resolution > "
                     f"{GROWTH_PAPER_RESOLUTION:g}): {below}. Slope {r.slope:.6f} (paper's numbers {r.paper_slope:.6f}). "
                     "The grid's ratios (previous item) are its discretisation error.")
        refined = (f"\nContinuous closed-loop steady states (`conv_speed_refined.csv`, {r.elapsed:.1f} s on {r.jobs} "
                   f"process(es), {r.solves} IPOPT solves): {solver}. {convex} J_av(x0, mu_N) = l(xbar_N, mu_N(xbar_N)) "
                   "for every x0 whose closed loop converges to xbar_N; l(xbar, xbar) - l* is evaluated without "
                   "cancellation. LDE-MPC at the paper's N = "
                   f"{min(r.linear_horizons)}..{max(r.linear_horizons)} ({len(rl)} horizons): ratio ours/paper "
                   f"{min(rl):.8f}..{max(rl):.8f} (worst N = {ln}); undiscounted N = {min(r.undiscounted_horizons)}.."
                   f"{max(r.undiscounted_horizons)}: {min(ru):.8f}..{max(ru):.8f}; worst ratio within the paper's "
                   f"precision {wr:.8f} ({ws} N = {wn}); below the paper's precision: {below}. LDE-MPC log-log slope "
                   f"over N >= 10: {r.slope:.6f} (paper's numbers: {r.paper_slope:.6f}). Largest constraint violation "
                   f"{r.max_violation:.1e}, largest stage-cost change over one closed-loop step {r.max_change:.1e}.\n")
    return diffs, (
        "## Fig. 'conv_speed' (economic growth)\n\n"
        f"Grid: graded around x_s = {f.steady_state:.6f} (first step {f.first_step}, ratio {f.ratio}), {f.n_states} "
        f"states, {f.n_transitions} transitions; l*_grid = l* = {f.l_star:.10f} (x_s is a grid point); x0 = 1; "
        f"{f.elapsed:.1f} s.\n\n"
        f"- LDE-MPC: log-log slope over N = 10..{max(NL)}: {f.slope:.3f} (paper's numbers: {f.paper_slope:.3f}); "
        f"ratio ours/paper between {min(ratios):.2f} and {max(ratios):.2f}.\n"
        f"- undiscounted MPC: exponential decay; ratio ours/paper between {min(ratios_u):.2f} and {max(ratios_u):.2f} "
        f"for N = {min(NU)}..{max(NU)}.\n\n"
        "| N | LDE J_av - l* | paper |\n|---|---|---|\n" + sel + "\n\n"
        "| N | undiscounted J_av - l* | paper |\n|---|---|---|\n" + selu + "\n" + refined)


# ------------------------------------------------------------------ grid convergence
def _convergence(f: GridConvergence):
    lines = "\n".join(
        f"| {h:.4f} | {n} | {m} | {period} | {lstar:.6f} | {100 * (lstar - PAPER_LSTAR) / abs(PAPER_LSTAR):+.2f} % | "
        f"{bad} | {dev:.3f} | {dev_true:.3f} | {seconds:.1f} |"
        for h, n, m, period, lstar, bad, dev, dev_true, seconds in f.rows)
    return [], (
        "## Grid convergence (plain uniform grids)\n\n"
        "| spacing | states | transitions | p*_grid | l*_grid | vs paper | N in 15..50 where LDE-MPC misses the grid "
        "optimum | max abs(J^tr_lin - paper), N >= 15, J^tr with l*_grid | same, J^tr with the paper's l* | s |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n"
        + lines + "\n\n"
        "l*_grid is an upper bound on l* (inner rule) and approaches the paper's value as the spacing shrinks; "
        "on plain grids the optimal grid cycle can have period 12 (two laps near the 6-periodic orbit), which is "
        "why the main study adds the refined orbit's coordinates to the grid. The J^tr deviation measured with "
        "l*_grid looks small on plain grids only because the two errors cancel (l*_grid > l* lowers "
        f"J_T - T l*_grid by about {PAPER_T0 + (PAPER_P_STAR - 1) / 2} (l*_grid - l*)); measured with the paper's "
        "l* it is the grid's real transient error.\n")


# ------------------------------------------------------------------ --certify
