"""Fig. 'fig_motiv_exmp': the motivating example, exactly (:func:`motivating_comparison`)."""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING

from ..dp import cost
from ..models import motivating_example
from .data import paper_table

if TYPE_CHECKING:
    from .run import Run

__all__ = ["MotivatingRow", "motivating_comparison", "MotivatingFigure", "fig_motiv_exmp"]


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


@dataclass(frozen=True)
class MotivatingFigure:
    """What :func:`fig_motiv_exmp` found (the report's section, :mod:`finite_empc.paper.report`).

    Attributes
    ----------
    rows : tuple of MotivatingRow
        ``N = 1..50``.
    dev_linear, dev_undiscounted : float
        Largest deviation from the paper's printed numbers.
    go_at_once : bool
        Going to the orbit at once is strictly better with the linear discount for every ``N >= 2``.
    undiscounted_even : bool
        ... and undiscounted exactly for even ``N``.
    """

    rows: tuple
    dev_linear: float
    dev_undiscounted: float
    go_at_once: bool
    undiscounted_even: bool


def fig_motiv_exmp(run: Run) -> MotivatingFigure:
    """Fig. 'fig_motiv_exmp' into ``run``: ``fig_motiv_exmp.csv`` and the PNGs (a step of :func:`reproduce`)."""
    run.say("Fig. fig_motiv_exmp: motivating example, exact")
    rows = motivating_comparison()
    run.write_csv("fig_motiv_exmp.csv", ["N", "linear", "linear_float", "paper_linear", "undiscounted", "paper_undiscounted"],
                  [(r.N, r.linear, float(r.linear), r.paper_linear, r.undiscounted, r.paper_undiscounted) for r in rows])
    if run.plt is not None:
        from ..plot import plot_motivating, plot_system

        run.save(plot_motivating(rows), "fig_motiv_exmp.png")
        run.save(plot_system(motivating_example()), "motivating_system.png")
    return MotivatingFigure(
        rows=tuple(rows),
        dev_linear=max(abs(float(r.linear) - r.paper_linear) for r in rows),
        dev_undiscounted=max(abs(float(r.undiscounted) - r.paper_undiscounted) for r in rows),
        go_at_once=all((r.linear < 0) for r in rows if r.N > 1),
        undiscounted_even=all((r.undiscounted < 0) == (r.N % 2 == 0) for r in rows if r.N > 1))
