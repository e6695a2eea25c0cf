"""The disputed closed loops of Figs. 'tp' and 'aap': grid | local | certified | paper, and who was right.

:func:`disputed_section` collects every closed loop from ``x0^1`` whose
refined local ``J^tr`` (:mod:`finite_empc.paper.refined`) or certified
``J^tr`` (:mod:`finite_empc.paper.certified`, ``paper --certify``) differs
from the paper's, puts the four numbers side by side and ends each with the
certificate's verdict (:func:`~finite_empc.paper.certified.loop_verdict`):
which of the paper and the local loop it confirms, or why it cannot say.
"""

from __future__ import annotations

from ._text import spans
from .certified import LONG_RUN_HORIZONS, PAPER_PRECISION, CertifiedStudy, loop_verdict
from .oscillator import OscillatorStudy

__all__ = ["LOCAL_OFF", "disputed_from", "disputed_section"]

#: A refined local loop is disputed when its J^tr is this far from the paper's (the refined section's threshold).
LOCAL_OFF = 1e-4


def _verdict(loop, local: float | None, paper: float, long_run: bool = False) -> tuple:
    """``(who, words)``, ``who`` one of ``"paper"``, ``"local"``, ``"both"``, ``"not the paper"``, ``"neither"``,
    ``"undetermined"``, ``"uncertified"``, ``"none"``; ``long_run``: a horizon that ``--certify-long`` certifies."""
    if loop is None:
        return "none", ("no certificate in this run (`--certify-long` certifies it)" if long_run else
                        "no certificate: beyond the horizons `--certify` runs")
    kind, words = loop_verdict(loop, paper)
    if kind not in ("confirms", "differs"):
        return kind, words
    if local is None:  # no refined loop at this horizon
        return ("paper", "the paper") if kind == "confirms" else (
            "not the paper", "not the paper: its loop is not the MPC's (no local loop here)")
    values = loop.tree[4] if loop.undetermined else (loop.transient,)
    local_ok = any(abs(local - v) <= PAPER_PRECISION * max(1.0, abs(v)) for v in values)
    if kind == "confirms":
        return ("both", "the paper and the local loop") if local_ok else (
            "paper", "the paper: the local loop took a non-global step")
    return ("local", "the local loop: the paper's loop is not the MPC's") if local_ok else (
        "neither", "neither: the paper's and the local loop are not the MPC's")


def disputed_section(oscillator: OscillatorStudy, certified: CertifiedStudy) -> tuple:
    """``(differences, markdown)``: one row per disputed ``(scheme, N)``, or ``([], "")`` if there is none."""
    refined = oscillator.refined
    local = refined.results if refined is not None else {}
    keys = {k for k, v in local.items() if v[1] is not None and abs(v[0] - v[1]) > LOCAL_OFF}
    schemes = refined.schemes if refined is not None else ("linear", "pstep", "undiscounted")
    rows, who_at = [], {}
    keys |= {(name, N) for (name, N), loop in certified.results.items()
             if loop_verdict(loop, certified.paper_tp[name].get(N))[0] == "differs"}
    for name, N in sorted(keys, key=lambda k: (schemes.index(k[0]) if k[0] in schemes else len(schemes), k[1])):
        paper = certified.paper_tp[name].get(N)
        if paper is None:
            continue
        loop = certified.results.get((name, N))
        mine = local.get((name, N), (None,))[0]
        who, words = _verdict(loop, mine, paper, N in LONG_RUN_HORIZONS.get(name, ()))
        who_at.setdefault(who, {}).setdefault(name, []).append(N)
        if loop is None:
            cert = "-"
        else:
            lo, hi, _, complete, values = loop.tree
            value = (f"[{lo:.6f}, {hi:.6f}] ({len(values)} J^tr)" if loop.undetermined and complete
                     else f"{loop.transient:.6f}")
            if loop.undetermined:  # its least margin is that of a search stopped at a near-tie: that of the others
                k, other = len(loop.undetermined), loop.determined_margin
                margin = (f"near-ties at {k} step{'s' if k > 1 else ''}"
                          + ("" if other is None else f", elsewhere margin >= {other:.1e}"))
            else:
                margin = "margin -" if loop.least_margin is None else f"margin {loop.least_margin:.1e}"
            gap = "-" if loop.worst_gap is None else f"{loop.worst_gap:.1e}"
            cert = f"{value} (gap {gap}, {margin})"
        grid = oscillator.transient.get((name, N))
        rows.append(f"| {name} | {N} | {'-' if grid is None else f'{grid:.6f}'} | "
                    f"{'-' if mine is None else f'{mine:.6f}'} | {cert} | {paper:.6f} | {words} |")
    if not rows:
        return [], ""
    names = {"paper": "the paper", "local": "the local loop", "both": "both the paper and the local loop",
             "not the paper": "not the paper (no local loop)", "neither": "neither",
             "undetermined": "nothing yet (undetermined)", "uncertified": "nothing yet (a step not certified)",
             "none": "nothing (no certificate)"}
    summary = "; ".join(f"{names[w]} at {_by_scheme(who_at[w])}" for w in names if w in who_at)
    diff = (f"Disputed closed loops (local or certified J^tr off the paper's, {len(rows)} loops; the section 'Who was "
            f"right'): the certificate confirms {summary}.")
    return [diff], (
        "## Who was right: the disputed closed loops\n\n"
        f"Every closed loop from x0^1 whose refined local J^tr is more than {LOCAL_OFF:g} from the paper's, or whose "
        "certified J^tr differs from it. Grid: the exact grid loop (against l*_grid); local: the refined loop "
        "(IPOPT from the grid seeds and the shifted previous plan, local optima); certified: every step a certified "
        "global optimum, with the loop's worst gap and least proven tie margin (a range over the tie tree where "
        "near-ties were followed, and how many steps had them). The last column is what the certificate confirms: "
        f"the paper's or the local J^tr when within the paper's printed precision ({PAPER_PRECISION:g} relative) "
        "of the certified one (of one of the tie tree's).\n\n"
        "| scheme | N | grid J^tr | local J^tr | certified J^tr | paper | the certificate confirms |\n"
        "|---|---|---|---|---|---|---|\n" + "\n".join(rows) + "\n")


def disputed_from(findings) -> tuple:
    """:func:`disputed_section` of the grid study and the certified loops among a run's findings, where both ran."""
    grid = next((f for f in findings if isinstance(f, OscillatorStudy)), None)
    certified = next((f for f in findings if isinstance(f, CertifiedStudy)), None)
    return disputed_section(grid, certified) if grid is not None and certified is not None else ([], "")


def _by_scheme(by: dict) -> str:
    """``{"linear": [2, 4], "pstep": [6]}`` -> ``"linear N = 2, 4; pstep N = 6"``."""
    return "; ".join(f"{name} N = {spans(Ns)}" for name, Ns in by.items())
