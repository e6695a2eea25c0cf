"""The paper's numbers: its figure files and the constants of Example 'Harmonic oscillator'.

The figure files' numbers are copied into ``finite_empc/paper_data/*.csv``
(package data of :mod:`finite_empc`; each file names its source on its first
line): ``fig_motiv_exmp``, ``optimal_period_length``, ``ss``, ``aap``, ``tp``,
``conv_speed``.
"""

from __future__ import annotations

import csv
from importlib import resources

__all__ = ["PAPER_LSTAR", "PAPER_P_STAR", "PAPER_T0", "PAPER_HORIZONS", "PAPER_SS_HORIZON", "paper_table", "paper_series",
           "paper_by_horizon"]

#: The paper's l* of Example 'Harmonic oscillator' (mean cost of its orbit in Fig. 'ss').
PAPER_LSTAR = -0.2056157
#: The paper's optimal period length p* of Example 'Harmonic oscillator' (Fig. 'optimal_period_length').
PAPER_P_STAR = 6
#: The transient performance of Example 'Harmonic oscillator', point (iii), averages
#: ``J_T - T l*`` over ``T = PAPER_T0 .. PAPER_T0 + p* - 1`` (25..30).
PAPER_T0 = 25
#: The horizons of Figs. 'aap' and 'tp'.
PAPER_HORIZONS = range(2, 51)
#: The horizon of the undiscounted closed loops of Fig. 'ss'.
PAPER_SS_HORIZON = 27


def paper_table(name: str) -> list[dict]:
    """The paper's numbers for figure ``name`` (e.g. ``"aap"``): rows of floats (``series`` stays a string).

    The CSV files in ``finite_empc/paper_data/`` were copied from the paper's
    figure files (``fig_motiv_exmp``, ``optimal_period_length``, ``ss``,
    ``aap``, ``tp``, ``conv_speed``); each names its source on its first line.

    Examples
    --------
    >>> paper_table("tp")[0]
    {'series': 'undiscounted', 'N': 2.0, 'value': 5.52895539672582}
    """
    text = resources.files("finite_empc").joinpath("paper_data", f"{name}.csv").read_text()
    lines = [ln for ln in text.splitlines() if ln and not ln.startswith("#")]
    return [{k: (v if k == "series" else float(v)) for k, v in row.items()} for row in csv.DictReader(lines)]


def paper_series(name: str) -> dict:
    """The paper's numbers for figure ``name`` grouped by series: ``{series: (xs, ys)}``."""
    out: dict = {}
    for row in paper_table(name):
        keys = [k for k in row if k != "series"]
        xs, ys = out.setdefault(row["series"], ([], []))
        xs.append(row[keys[0]])
        ys.append(row[keys[1]])
    return out


def paper_by_horizon(name: str) -> dict:
    """The paper's numbers for a figure over the horizon: ``{series: {N: value}}`` (Figs. 'aap', 'tp', ...)."""
    return {k: dict(zip(map(int, xs), ys)) for k, (xs, ys) in paper_series(name).items()}
