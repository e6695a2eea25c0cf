"""``finite-empc paper --certify``: certified continuous closed loops of Figs. 'aap', 'tp' and 'ss'.

Every MPC step of every loop is a certified global optimum
(:func:`finite_empc.continuous.closed_loop` with ``solver="global"``) and
its tie margin is certified (``check_ties=True``): a loop is *determined*
when no step has another first input within :data:`TIE_TOLERANCE` of the
optimum at distance :data:`TIE_DISTANCE`. Only determined loops get a
verdict against the paper; an undetermined step is named. The loops run from
``x0^1`` for the horizons :data:`CERTIFY_HORIZONS` of the three schemes, one
process per core; each stops early once periodic (1e-10) and is then
continued by its cycle. The certified ``l*`` is that of the certified
6-periodic orbit.

Beyond ``N = 14`` the study certifies undiscounted MPC at
:data:`LONG_HORIZONS`, the horizons of the paper's claim (i) (Example
'Harmonic oscillator'): from ``x0^1`` undiscounted MPC "waits at ``x0^1``
for all ``N >= 15`` with ``[N]_{p*} = 3``", Fig. 'ss' showing ``N = 27``.
There one certified solve and its margin suffice when the optimum waits: the
state stays ``x0^1``, the loop is periodic from step 1. It also certifies
loops that move beyond ``N = 14``, at :data:`MOVING_HORIZONS` (the time per
loop grows about 1.4x per horizon; p*-step MPC needs only a few solves per
loop); ``--certify-long`` adds the disputed loops that take longer
(:data:`LONG_RUN_HORIZONS`).

Fig. 'ss' from ``x0^2`` and ``x0^3`` (:data:`SS_CHECKS`) is the paper's loop
checked against the certified MPC
(:func:`finite_empc.continuous.verify_closed_loop`): its inputs, recovered
from the printed states (``x(t+1) = A x(t) + B u(t)``, least squares) and
projected into ``U``, give the candidate loop from its printed first state
(:func:`paper_loop_start`); each of its states up to the cycle (or its first
few, for a loop that does not repeat) gets a certified ``N = 27`` optimum and
tie margin.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..errors import InfeasibleError
from ..models import oscillator_initial_states
from ..mpc import PAPER_SCHEMES
from ._text import number, spans
from .data import PAPER_P_STAR, PAPER_SS_HORIZON, PAPER_T0, paper_by_horizon, paper_series

if TYPE_CHECKING:
    from .run import Run

__all__ = ["CERTIFY_HORIZONS", "CertifiedLoop", "LONG_HORIZONS", "LONG_RUN_HORIZONS", "PAPER_PRECISION",
           "MOVING_HORIZONS", "CERTIFY_STEPS", "SS_CHECKS", "TIE_DISTANCE", "TIE_TOLERANCE", "CertifiedStudy",
           "certified_oscillator", "certified_section", "certified_tasks", "loop_verdict", "paper_loop_inputs",
           "paper_loop_start"]

#: Horizons of the certified loops (p*-step MPC from p* = 6 on).
CERTIFY_HORIZONS = range(2, 15)
#: Further horizons per scheme: the paper's claim (i), undiscounted MPC waits at x0^1 for N >= 15 with [N]_{p*} = 3
#: (Fig. 'ss' is N = 27).
LONG_HORIZONS = {"undiscounted": (15, 21, 27)}
#: Further horizons of loops that move, per scheme (searches get TIME_LIMIT). Measured (session 12, two loops at
#: a time, each with its tie margins): LDE N = 15..18 in 43, 57, 86, 125 s; p*-step N = 15..21 in 6-37 s (N = 22
#: and 24: a search ends at its time limit, gaps 9e-4 and 0.03); undiscounted N = 16..19 in 47, 154, 140, 211 s
#: (N = 20: not done after 9 min). Chosen to keep --certify under 30 min; undiscounted N = 19 is one where the
#: refined local loop differed from the paper. Session 13: the p*-step margins cover the whole applied block (4 p*
#: half-box searches per solve instead of 4): N = 15..21 in 30, 27, 23, 35, 39, 101, 175 s, all still determined;
#: N = 21 left out for the time. Session 14: with them the --certify run took 40 min 52 s (the loops 20.6 min, these
#: 12 loops 1,187 of the loops' 2,421 CPU seconds), so they moved to --certify-long (every one confirms the paper and
#: our refined local loop). Session 16: with the tie margins started from the optimum's tree (session 15) they took
#: 415 CPU s and are back in --certify (the whole run 20 min 53 s).
MOVING_HORIZONS = {"linear": (15, 16), "pstep": tuple(range(15, 21)), "undiscounted": (16, 17, 19)}
#: Disputed loops (the refined local J^tr off the paper's) too long for the 30 min of --certify, run with
#: ``--certify-long`` (their searches get LONG_TIME_LIMIT). Measured (session 13, one core, beside other work):
#: undiscounted N = 20 in 766 s (a complete tie tree of 7 branches), N = 23 in 1137 s (one near-tie, 2 distinct J^tr
#: 2e-7 apart); both confirm the refined local loop, not the paper. Session 16 (tie margins from the optimum's tree):
#: 394 s and 469 s, the same tie trees; the --certify-long run 32 min 40 s (session 17, with l^20: 443 s and 540 s,
#: the run 47 min 12 s). Session 19: undiscounted N = 29 in 4,059 s on one core (the other busy most of the time), with
#: LONG_MAX_NODES (its step 6 needs 115,405 nodes, 515 s; every other search under 300 s): every step and the one
#: tie branch certified, J^tr 2.675823753 and 2.675823968, our refined local loop's, not the paper's 2.639058.
LONG_RUN_HORIZONS = {"undiscounted": (20, 23, 29)}
#: The paper's J^tr agrees with a certified one within this, relative (it prints 4 significant digits).
PAPER_PRECISION = 5e-4
#: Closed-loop steps (J^tr needs T <= 30; the loop stops early once periodic).
CERTIFY_STEPS = 36
#: Tie margins: plans whose first input is this far (max norm) from the optimum's ...
TIE_DISTANCE = 1e-3
#: ... must cost at least this much more, else the step is undetermined.
TIE_TOLERANCE = 1e-6
#: Tie branches followed per loop, over the whole tie tree (the range of J^tr over both branches at every
#: undetermined step when the tree is complete; a partial range otherwise). Measured: undiscounted N = 7 needs 107
#: (complete, 126 s); every other loop of N <= 14 at most 26.
FOLLOW_TIES = 128
#: Seconds per certified solve.
TIME_LIMIT = 60.0
#: ... and at the horizons of LONG_HORIZONS (measured at N = 27 with the other core busy: the optimum 207 s, the
#: margin 740 s for its two half-boxes; N = 21: 34 s and 183 s; N = 15: 7 s and 15 s; session 11, node LPs
#: warm-started: the whole loops N = 15, 21, 27 in 8, 36, 166 s).
LONG_TIME_LIMIT = 900.0
#: Nodes per certified search at those horizons (elsewhere closed_loop's default, 100,000). Measured (session 19):
#: undiscounted N = 29's step 6 needs 115,405 nodes (515 s); with 100,000 it stopped at gap 6.5e-3 (sessions 18, 19).
LONG_MAX_NODES = 400_000
#: Fig. 'ss': the initial states whose printed loop (undiscounted, N = 27) is checked against the certified MPC, each
#: with the number of its inputs checked (None: up to its cycle). From x0^2 the paper's loop is trapped in a
#: 6-periodic orbit around x0^1 (the grid and local loops reach the optimal orbit). Measured in a --certify run
#: (session 11, warm-started node LPs): 89-422 s per state (optimum and margin), all six states agree, the loop is
#: confirmed (session 10: 180-1186 s, step 5's optimum at gap 0.10 after LONG_TIME_LIMIT; session 15: 37-147 s per
#: state). From x0^3 the paper's loop "finds the optimal orbit": it approaches it along near-optimal 6-cycles that
#: drift by about 8e-8 per lap and never repeats, so its first 12 inputs are checked (the approach, 6 steps, and a
#: lap); it starts at its printed first state, 4.5e-3 from the text's x0^3 = 2 x0^2 - x0^1.
SS_CHECKS = {"x0^2": None, "x0^3": 12}
#: What the paper says of its Fig. 'ss' loop from each initial state, and what the other loops do there.
_SS_CLAIMS = {"x0^2": ("trapped", "; the grid and local loops, which reach the optimal orbit, are not the MPC's"),
              "x0^3": ("finds the optimal orbit", "")}
#: ... at the paper's horizon of Fig. 'ss'.
SS_HORIZON = PAPER_SS_HORIZON

_WORK: dict = {}


class CertifiedLoop(NamedTuple):
    """One certified closed loop of the study (:func:`certified_oscillator`); ``worst_gap`` and ``certified`` are
    over the loop and all its tie branches."""

    transient: float  # J^tr of the MPC's own loop
    excess: float  # J_av - l*
    worst_gap: float | None
    undetermined: tuple  # steps whose tie margin is below TIE_TOLERANCE
    certified: bool  # every step of every branch certified
    solves: int
    periodic_from: int | None
    seconds: float
    tree: tuple  # (least J^tr, largest J^tr, tie branches followed, tie tree complete, the tree's distinct J^tr)
    least_margin: float | None  # the least proven tie margin over the loop's steps
    leaves_at: int | None  # the step whose input leaves x0^1; None: stays there
    failure: str | None = None  # why the loop could not be certified (an exact infeasibility), else None
    determined_margin: float | None = None  # the least proven tie margin over the steps without a near-tie


def _task(task):
    name, N = task
    from ..continuous import closed_loop, oscillator_model
    from ..continuous.certify import DEFAULT_MAX_NODES

    disc, apply = _WORK["schemes"][name]
    t = time.perf_counter()
    model = oscillator_model()
    long = N in (*LONG_HORIZONS.get(name, ()), *LONG_RUN_HORIZONS.get(name, ()))
    limit, nodes = (LONG_TIME_LIMIT, LONG_MAX_NODES) if long else (TIME_LIMIT, DEFAULT_MAX_NODES)
    try:
        cl = closed_loop(model, "x0^1", N, disc, CERTIFY_STEPS, apply=apply, solver="global",
                         check_ties=True, tie_distance=TIE_DISTANCE, tie_tolerance=TIE_TOLERANCE, stop_periodic=1e-10,
                         time_limit=limit, max_nodes=nodes, l_star=_WORK["l_star"], shift=True,
                         follow_ties=FOLLOW_TIES)
    except InfeasibleError as e:  # one loop that cannot be certified must not end the study
        nan = float("nan")
        return CertifiedLoop(nan, nan, None, (), False, 0, None, time.perf_counter() - t, (nan, nan, 0, False, ()),
                             None, None, failure=str(e))
    jav = cl.average_cost(PAPER_P_STAR) - _WORK["l_star"]
    lo, hi = cl.transient_range(PAPER_T0, PAPER_P_STAR)
    tree = (cl, *cl.branches)  # a verdict on the tree needs every step of every branch certified
    gaps = [b.worst_gap for b in tree if b.worst_gap is not None]
    values = tuple(sorted({round(b.transient_performance(PAPER_T0, PAPER_P_STAR), 12) for b in tree}))
    margins = [r.margin for r in cl.records if r.margin is not None]
    determined = [r.margin for r in cl.records if r.margin is not None and r.determined]
    away = np.flatnonzero(np.abs(cl.states - model.initial_states["x0^1"]).max(axis=1) > 1e-9)
    leaves_at = int(away[0]) - 1 if len(away) else None  # the step whose input leaves x0^1; None: stays there
    return CertifiedLoop(cl.transient_performance(PAPER_T0, PAPER_P_STAR), jav, max(gaps) if gaps else None,
                         tuple(cl.undetermined), all(r.certified for b in tree for r in b.records), len(cl.records),
                         cl.periodic_from, time.perf_counter() - t,
                         (lo, hi, len(cl.branches), cl.tie_tree_complete, values),
                         min(margins) if margins else None, leaves_at,
                         determined_margin=min(determined) if determined else None)


def loop_verdict(r: CertifiedLoop, paper: float | None) -> tuple:
    """``(kind, words)``: what a certified loop says about the paper's ``J^tr``.

    ``kind`` is ``"confirms"`` or ``"differs"`` (every step certified and
    determined, or every near-tie of the tie tree followed: then the tree's
    ``J^tr`` values count), ``"undetermined"``, ``"uncertified"`` or
    ``"no paper value"``. The paper's ``J^tr`` agrees within
    :data:`PAPER_PRECISION` relative (it prints 4 significant digits).
    """
    lo, hi, nb, complete, values = r.tree
    if r.failure:
        return "uncertified", f"not certified: {r.failure}"
    if not r.certified:
        return "uncertified", "not every step certified (of the loop or of a tie branch)"
    if paper is None:
        return "no paper value", ("undetermined at step " + str(r.undetermined[0]) if r.undetermined else
                                  "determined (no paper value)")
    tol = PAPER_PRECISION * max(1.0, abs(paper))
    if r.undetermined and complete:
        match = any(abs(x - paper) <= tol for x in values)
        steps = f"{', '.join(map(str, r.undetermined[:4]))}{', ...' if len(r.undetermined) > 4 else ''}"
        return ("confirms" if match else "differs"), (
            f"near-ties at steps {steps}; complete tie tree ({nb} branch{'es' if nb != 1 else ''}, "
            f"{len(values)} distinct J^tr in [{lo:.4f}, {hi:.4f}]): "
            + ("one of them is the paper's: confirms the paper" if match else
               "none is the paper's: the paper's loop is none of the MPC's optimal loops found"))
    if r.undetermined:
        words = f"undetermined at step {r.undetermined[0]}"
        if nb:
            inside = lo - tol <= paper <= hi + tol
            words += (f"; J^tr in [{lo:.4f}, {hi:.4f}] over the loop and {nb} tie branch{'es' if nb > 1 else ''}"
                      + (", the paper's inside" if inside else ", the paper's outside (a partial range)"))
        return "undetermined", words
    if abs(r.transient - paper) <= tol:
        return "confirms", "confirms the paper"
    return "differs", f"differs from the paper by {r.transient - paper:+.2e}: the paper's loop is not the optimal MPC"


@dataclass(frozen=True)
class CertifiedStudy:
    """What :func:`certified_oscillator` found: per ``(scheme, N)`` the certified loop and the paper's values."""

    l_star: float
    l_star_bound: float
    elapsed: float
    ss_checks: dict  # initial state name -> LoopCheck of the paper's Fig. 'ss' loop
    results: dict  # (scheme, N) -> CertifiedLoop
    paper_tp: dict
    paper_aap: dict


def paper_loop_start(start: str) -> np.ndarray:
    """The first printed state of the paper's Fig. 'ss' loop from ``start`` (from ``"x0^3"`` it is ``(0.1 + 0.6/pi,
    0.3/pi)``, not the text's ``x0^3 = 2 x0^2 - x0^1 = (0.2 + 0.3/pi, 0.3/pi)``)."""
    xs, ys = paper_series("ss")["from_" + start.replace("^", "_")]
    return np.array([xs[0], ys[0]])


def paper_loop_inputs(model, start: str) -> np.ndarray:
    """The inputs of the paper's Fig. 'ss' loop from ``start`` (``"x0^2"``): ``B u(t) = x(t+1) - A x(t)`` solved by
    least squares from its printed states (not projected; the paper prints ``u = (-0.10000001, 0.10000001)``)."""
    xs, ys = paper_series("ss")["from_" + start.replace("^", "_")]
    X = np.column_stack([xs, ys])
    s = model.structure
    rhs = X[1:].T - s.A @ X[:-1].T
    return np.linalg.lstsq(s.B, rhs, rcond=None)[0].T


def certified_tasks(schemes: dict, long: bool) -> tuple:
    """``(tasks, extra)``: the ``(scheme, N)`` loops of the study, longest horizon first, and the horizons beyond
    ``N = 14`` other than the claim's: :data:`MOVING_HORIZONS` and, with ``long`` (``--certify-long``),
    :data:`LONG_RUN_HORIZONS`."""
    tasks = [(name, N) for name in schemes for N in CERTIFY_HORIZONS if N >= schemes[name][1]]
    tasks += [(name, N) for name, Ns in LONG_HORIZONS.items() for N in Ns]
    extra = {}
    for name, Ns in (*MOVING_HORIZONS.items(), *(LONG_RUN_HORIZONS.items() if long else ())):
        extra[name] = tuple(sorted({*extra.get(name, ()), *Ns}))
    tasks += [(name, N) for name, Ns in extra.items() for N in Ns if (name, N) not in tasks]
    tasks.sort(key=lambda t: -t[1])
    return tasks, extra


def certified_oscillator(run: Run) -> CertifiedStudy:
    """Certified loops of the three schemes from x0^1 (``tp_aap_certified.csv``)."""
    from ..continuous import optimal_periodic_orbit, oscillator_model
    from ..models import OSCILLATOR_REFINED_ORBIT

    t0 = time.perf_counter()
    orbit = optimal_periodic_orbit(oscillator_model(), PAPER_P_STAR, solver="global", seeds=[OSCILLATOR_REFINED_ORBIT])
    schemes = {name: (disc, PAPER_P_STAR if apply == "p*" else apply) for name, disc, apply in PAPER_SCHEMES}
    tasks, extra = certified_tasks(schemes, bool(run.settings.get("certify_long")))
    jobs = run.workers(len(tasks))
    longer = ", ".join(f"{name} N = {spans(Ns)}" for name, Ns in (*LONG_HORIZONS.items(), *extra.items()))
    run.say(f"certified closed loops: {len(tasks)} loops (N = {CERTIFY_HORIZONS.start}..{CERTIFY_HORIZONS.stop - 1}"
            f"{'; ' + longer if longer else ''}; every step and its tie margin certified) on {jobs} process(es)")
    _WORK.update(schemes=schemes, l_star=orbit.l_star)
    try:
        out = dict(zip(tasks, run.map(_task, tasks, jobs, "certified closed loops", "loops")))
    finally:
        _WORK.clear()
    checks = {}
    for start, count in SS_CHECKS.items():
        from ..continuous import verify_closed_loop

        since = time.perf_counter()
        run.say(f"Fig. 'ss' from {start}: the paper's loop against the certified MPC (N = {SS_HORIZON}), "
                "one certified optimum and tie margin per state up to its cycle"
                + (f" or its first {count} states" if count else ""))
        model = oscillator_model()
        check = verify_closed_loop(model, paper_loop_start(start), SS_HORIZON, "undiscounted",
                                   paper_loop_inputs(model, start)[:count],
                                   tie_distance=TIE_DISTANCE, tie_tolerance=TIE_TOLERANCE, time_limit=LONG_TIME_LIMIT,
                                   progress=lambda k, n: run.progress(f"Fig. 'ss' from {start}", k, n, since, "states"))
        checks[start] = check
        run.write_csv(f"ss_certified_{start.replace('^', '')}.csv",
                      ["step", "x1", "x2", "u1_candidate", "u2_candidate", "u1_certified", "u2_certified", "distance",
                       "value", "gap", "margin", "determined", "verdict", "nodes", "seconds"],
                      [(c.step, *c.state, *c.input, *c.first_input, c.distance, c.value, c.gap, c.margin, c.determined,
                        c.verdict, c.nodes, c.seconds) for c in check.steps])
    tp, aap = paper_by_horizon("tp"), paper_by_horizon("aap")
    rows = []
    for (name, N), v in sorted(out.items()):
        rows.append((name, N, v.transient, tp[name].get(N), v.excess, aap[name].get(N), v.worst_gap,
                     " ".join(map(str, v.undetermined)), v.certified, v.solves, v.periodic_from, v.seconds, *v.tree[:4],
                     " ".join(map(repr, v.tree[4])), v.least_margin, v.leaves_at, v.determined_margin))
    run.write_csv("tp_aap_certified.csv", ["scheme", "N", "Jtr_certified", "Jtr_paper", "Jav_minus_lstar_certified",
                                           "Jav_paper", "worst_gap", "undetermined_steps", "all_certified", "solves",
                                           "periodic_from", "seconds", "Jtr_branches_min", "Jtr_branches_max",
                                           "tie_branches", "tie_tree_complete", "Jtr_tree_values", "least_margin",
                                           "leaves_x0_at", "least_determined_margin"],
                  rows)
    return CertifiedStudy(l_star=orbit.l_star, l_star_bound=orbit.bound, elapsed=time.perf_counter() - t0,
                          ss_checks=checks, results=out, paper_tp=tp, paper_aap=aap)


def _claimed(N: int) -> bool:
    """Whether the paper's claim (i) covers horizon ``N``: ``N >= 15`` and ``[N]_{p*} = 3``."""
    return N >= 15 and N % PAPER_P_STAR == 3


def certified_section(f: CertifiedStudy) -> tuple:
    """``(differences, markdown)``: the certified closed loops (``paper --certify``) against Figs. 'tp' and 'aap'."""
    from ..continuous.certify import DEFAULT_MAX_NODES

    lines, diffs = [], []
    long_run = {name: [N for N in Ns if (name, N) in f.results] for name, Ns in LONG_RUN_HORIZONS.items()}
    long_run = {name: Ns for name, Ns in long_run.items() if Ns}
    moving = {name: [N for N in Ns if (name, N) in f.results] for name, Ns in MOVING_HORIZONS.items()}
    moving = {name: Ns for name, Ns in moving.items() if Ns}
    for (name, N), v in sorted(f.results.items()):
        ptr, pav = f.paper_tp[name].get(N), f.paper_aap[name].get(N)
        kind, verdict = loop_verdict(v, ptr)
        if kind == "differs":
            lo, hi = v.tree[:2]
            diffs.append(f"Fig. 'tp', {name} N = {N} (certified, every near-tie followed): J^tr in [{lo:.6f}, {hi:.6f}] "
                         f"over the tie tree, the paper {ptr:.6f}." if v.undetermined else
                         f"Fig. 'tp', {name} N = {N} (certified, determined at every step): J^tr = {v.transient:.6f}, "
                         f"the paper {ptr:.6f}.")
        if v.leaves_at is None:
            verdict += "; stays at x0^1"
        lines.append(f"| {name} | {N} | {v.transient:.6f} | {number(ptr)} | {v.excess:.3e} | {number(pav)} | "
                     f"{'-' if v.worst_gap is None else f'{v.worst_gap:.1e}'} | {verdict} | {v.solves} | "
                     f"{'-' if v.periodic_from is None else v.periodic_from} | {v.seconds:.0f} |")
    claim = {N: v for (name, N), v in f.results.items() if name == "undiscounted" and _claimed(N)}
    if claim:
        # held: every step certified and determined, never leaves; failed: certified and determined up to leaving
        held = sorted(N for N, v in claim.items() if v.certified and not v.undetermined and v.leaves_at is None)
        failed = sorted(N for N, v in claim.items()
                        if v.certified and v.leaves_at is not None and all(t > v.leaves_at for t in v.undetermined))
        open_ = sorted(set(claim) - set(held) - set(failed))
        diffs.append("Fig. 'ss' from x0^1 and the paper's claim (i) (undiscounted MPC waits at x0^1 for N >= 15 with "
                     f"[N]_{PAPER_P_STAR} = 3), certified: "
                     + "; ".join(part for part in (
                         f"none at N = {', '.join(map(str, held))}: the optimum waits, every plan leaving costs more, "
                         "the loop stays at x0^1, as the paper says" if held else "",
                         f"it fails at N = {', '.join(map(str, failed))}: the certified MPC leaves x0^1" if failed else "",
                         f"undetermined at N = {', '.join(map(str, open_))}" if open_ else "") if part) + ".")
    ss = []
    for start, c in f.ss_checks.items():
        claim, others = _SS_CLAIMS.get(start, ("", ""))
        claim = f" ({claim})" if claim else ""
        confirmed = (f"the paper's loop is the certified MPC loop: confirms the paper{claim}{others}"
                     if c.periodic_from is not None else
                     f"the certified MPC applies the paper's input at each of the {len(c.steps)} states checked (the "
                     f"paper's loop does not repeat; later states not checked): confirms the paper there{claim}")
        ties = [st for st in c.steps if st.verdict == "near-tie"]
        many = "s" if len(ties) > 1 else ""
        margins = ", ".join(f"{st.margin:.1e}" for st in ties)
        far = max(st.distance for st in c.steps)
        consistent = ((f"the paper's input starts a certified optimal plan at every state up to its cycle: the "
                       f"paper's loop is an MPC loop{claim}" if c.periodic_from is not None else
                       f"the paper's input starts a certified optimal plan at each of the {len(c.steps)} states "
                       f"checked (the paper's loop does not repeat; later states not checked): the paper's loop is an "
                       f"MPC loop there{claim}")
                      + f", not proven the only one: near-tie{many} at step{many} "
                      f"{', '.join(str(st.step) for st in ties)} (the proven margin{many} of plans {TIE_DISTANCE:g} "
                      f"away only {margins}), where an MPC "
                      f"with another tie-break may leave it; at all {len(c.steps)} states the certified optimum's "
                      f"first input is the paper's to {far:.1e}: confirms the paper")
        words = {"confirmed": confirmed, "consistent": consistent,
                 "refuted": f"the certified MPC leaves the paper's loop at step {c.decided_at}: the paper's loop is not "
                            "the MPC's",
                 "undetermined": f"undetermined at step {c.decided_at}"}[c.verdict]
        if c.verdict == "undetermined":
            bad, why = c.steps[c.decided_at], []
            if not bad.certified:
                why.append(f"its optimum not certified, gap {bad.gap:.1e}")
            if not bad.determined:
                why.append("its tie margin not proven" if bad.margin is None else
                           f"a near-tie: the proven margin of plans {TIE_DISTANCE:g} away is only {bad.margin:.1e}")
            elif not bad.certified:
                why.append(f"every plan {TIE_DISTANCE:g} from the paper's input still costs more than a known one")
            words += f" ({'; '.join(why) or 'its first input between match and tie distance'})"
            if c.decided_at:
                words += f"; the certified MPC applies the paper's input at steps 0..{c.decided_at - 1}"
            if all(st.certified for st in c.steps) and far <= TIE_DISTANCE:
                open_steps = ", ".join(str(st.step) for st in c.steps if st.verdict == "undetermined")
                words += (f"; at all {len(c.steps)} states the certified optimum's first input is the paper's to "
                          f"{far:.1e} (undetermined steps {open_steps})")
        x0 = c.states[0]
        named = oscillator_initial_states().get(start)
        off = float(np.abs(x0 - named).max()) if named is not None else 0.0
        where = "" if off <= 1e-12 else (f"; the paper's printed loop starts at ({x0[0]:.7f}, {x0[1]:.7f}), {off:.1e} "
                                         f"from {start} = ({named[0]:.7f}, {named[1]:.7f}) of the text")
        n = len(c.steps)
        at = f"its {n} states up to the cycle" if c.periodic_from is not None else f"its first {n} states"
        diffs.append(f"Fig. 'ss' from {start}, certified (undiscounted N = {c.horizon}, the paper's loop checked at "
                     f"{at}): {words}{where}.")
        ss.append(f"- Fig. 'ss' from {start} (`ss_certified_{start.replace('^', '')}.csv`): {c.summary()}; the paper's "
                  f"inputs moved by {c.projection:.1e} into U.")
    return diffs, (
        "## Certified continuous closed loops (`--certify`)\n\n"
        f"Every MPC step a certified global optimum (gap <= 1e-9, bound proven in exact arithmetic) and every "
        f"step's tie margin certified (plans whose first input is {TIE_DISTANCE:g} away must cost {TIE_TOLERANCE:g} "
        f"more, else the step is undetermined: then up to {FOLLOW_TIES} tie branches are followed (the near-tie "
        f"plan's first input, then MPC again, forking again), and a verdict is given on the tree's J^tr values only "
        f"when every undetermined step of the tree was followed (one near-tie plan per step: further tied inputs, if "
        f"any, are not searched for); J^tr agrees with the paper when within {PAPER_PRECISION:g} "
        f"relative, its printed precision). Beyond N = {CERTIFY_HORIZONS.stop - 1}: the paper's claim (i), "
        + ", ".join(f"{name} N = {spans(Ns)}" for name, Ns in LONG_HORIZONS.items())
        + f" (the searches get {LONG_TIME_LIMIT:.0f} s and {LONG_MAX_NODES:,} nodes instead of {TIME_LIMIT:.0f} s "
          f"and {DEFAULT_MAX_NODES:,})"
        + ("" if not moving else "; loops that move, " + ", ".join(
            f"{name} N = {spans(Ns)}" for name, Ns in moving.items()))
        + ("" if not long_run else "; with `--certify-long` also " + ", ".join(
            f"{name} N = {spans(Ns)}" for name, Ns in long_run.items())
            + f" ({LONG_TIME_LIMIT:.0f} s and {LONG_MAX_NODES:,} nodes per search)")
        + f". {CERTIFY_STEPS} steps from x0^1 "
        "(or until "
        f"periodic to 1e-10, then the cycle), J^tr against the certified l* = {f.l_star:.10f} (bound "
        f"{f.l_star_bound:.10f}). Time {f.elapsed:.0f} s.\n\n"
        "| scheme | N | J^tr | paper | J_av - l* | paper | worst gap | verdict | solves | periodic from | s |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|\n" + "\n".join(lines) + "\n"
        + ("\n" + "\n".join(ss) + "\n" if ss else ""))
