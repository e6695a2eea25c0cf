"""Reproduction of the paper's figures, next to the paper's printed numbers.

The paper's numbers are copied from its figure files into
``finite_empc/paper_data/*.csv`` (each file names its source).

So far: Fig. 'fig_motiv_exmp' (:func:`motivating_comparison`), exact.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from fractions import Fraction
from importlib import resources

from .dp import cost
from .models import motivating_example

__all__ = ["paper_table", "motivating_comparison", "MotivatingRow"]


def paper_table(name: str) -> list[dict]:
    """The paper's numbers for figure ``name`` (e.g. ``"fig_motiv_exmp"``) as rows of floats."""
    text = resources.files("finite_empc").joinpath("paper_data", f"{name}.csv").read_text()
    lines = [ln for ln in text.splitlines() if ln and not ln.startswith("#")]
    return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(lines)]


@dataclass(frozen=True)
class MotivatingRow:
    """One horizon of Fig. 'fig_motiv_exmp': ``J_N(x0, u1) - J_N(x0, u2)`` for both costs."""

    N: int
    linear: Fraction
    undiscounted: Fraction
    paper_linear: float | None
    paper_undiscounted: float | None


def motivating_comparison(horizons=range(1, 51), eps=Fraction(1, 2)) -> list[MotivatingRow]:
    """Fig. 'fig_motiv_exmp': the two candidate strategies from ``x0 = -1``, exactly.

    ``u1`` goes to the orbit at once (``0, 1, 0, 1, ...``); ``u2`` waits one
    step (``-1, 0, 1, 0, ...``). A negative difference means ``u1`` is better.

    Examples
    --------
    >>> rows = motivating_comparison(range(1, 4))
    >>> [(r.N, r.linear, r.undiscounted) for r in rows]
    [(1, Fraction(0, 1), Fraction(0, 1)), (2, Fraction(-1, 2), Fraction(-1, 1)), (3, Fraction(-1, 6), Fraction(1, 2))]
    """
    system = motivating_example(eps)
    paper = {int(r["N"]): r for r in paper_table("fig_motiv_exmp")} if eps == Fraction(1, 2) else {}
    rows = []
    for N in horizons:
        u1 = [k % 2 for k in range(N)]  # 0, 1, 0, 1, ...
        u2 = [-1] + u1[: N - 1]  # wait, then 0, 1, 0, ...
        diff = {d: cost(system, -1, u1, d) - cost(system, -1, u2, d) for d in ("linear", "undiscounted")}
        p = paper.get(N)
        rows.append(MotivatingRow(N, diff["linear"], diff["undiscounted"],
                                  p["linear"] if p else None, p["undiscounted"] if p else None))
    return rows
