"""Reproduction of the paper's figures, next to the paper's printed numbers.

The paper's numbers are copied from its figure files into
``finite_empc/paper_data/*.csv`` (each file names its source).

So far: Fig. 'fig_motiv_exmp' (:func:`motivating_comparison`), exact.
"""

from __future__ import annotations

import csv
import io
import sys
import time
from dataclasses import dataclass
from fractions import Fraction
from importlib import resources
from pathlib import Path

from .dp import cost
from .models import motivating_example

__all__ = ["paper_table", "paper_series", "motivating_comparison", "MotivatingRow", "reproduce"]


def paper_table(name: str) -> list[dict]:
    """The paper's numbers for figure ``name`` (e.g. ``"aap"``): rows of floats (``series`` stays a string).

    The CSV files in ``finite_empc/paper_data/`` were copied from the paper's
    figure files (``fig_motiv_exmp``, ``optimal_period_length``, ``ss``,
    ``aap``, ``tp``, ``conv_speed``); each names its source on its first line.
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


# ------------------------------------------------------------------ the reproduction
class _Run:
    """Output folder, progress log and the report being written."""

    def __init__(self, out, quality, log):
        self.out = Path(out)
        self.quality = quality
        self.log = log
        self.sections: list[str] = []
        self.files: list[str] = []
        self.t0 = time.perf_counter()
        try:
            from .plot import require_matplotlib

            self.plt = require_matplotlib()
        except ImportError:
            self.plt = None

    def say(self, msg):
        if self.log is not None:
            self.log.write(f"[{time.perf_counter() - self.t0:6.1f} s] {msg}\n")
            self.log.flush()

    def write_csv(self, name, header, rows):
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(header)
        for r in rows:
            w.writerow([_csv_value(v) for v in r])
        (self.out / name).write_text(buf.getvalue())
        self.files.append(name)

    def save(self, ax, name):
        if self.plt is None:
            return
        ax.figure.savefig(self.out / name, dpi=120)
        self.plt.close(ax.figure)
        self.files.append(name)


def _csv_value(v):
    if isinstance(v, Fraction):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    return v


def _fig_motiv_exmp(run: _Run):
    run.say("Fig. fig_motiv_exmp: motivating example, exact")
    rows = motivating_comparison()
    run.write_csv("fig_motiv_exmp.csv", ["N", "linear", "linear_float", "paper_linear", "undiscounted", "paper_undiscounted"],
                  [(r.N, r.linear, float(r.linear), r.paper_linear, r.undiscounted, r.paper_undiscounted) for r in rows])
    if run.plt is not None:
        from .plot import plot_motivating, plot_system

        run.save(plot_motivating(rows), "fig_motiv_exmp.png")
        run.save(plot_system(motivating_example()), "motivating_system.png")
    dev_l = max(abs(float(r.linear) - r.paper_linear) for r in rows)
    dev_u = max(abs(float(r.undiscounted) - r.paper_undiscounted) for r in rows)
    go = all((r.linear < 0) for r in rows if r.N > 1)
    even = all((r.undiscounted < 0) == (r.N % 2 == 0) for r in rows if r.N > 1)
    run.sections.append(
        "## Fig. 'fig_motiv_exmp' (motivating example)\n\n"
        "Exact, from the motivating example (`x+ = u`, eps = 1/2, x0 = -1), N = 1..50, "
        "`J_N(x0,u1) - J_N(x0,u2)`.\n\n"
        f"| quantity | ours | paper |\n|---|---|---|\n"
        f"| linear, N = 3 | {rows[2].linear} | {rows[2].paper_linear} |\n"
        f"| linear, N = 50 | {rows[49].linear} | {rows[49].paper_linear} |\n"
        f"| undiscounted, odd / even N | {rows[2].undiscounted} / {rows[1].undiscounted} | "
        f"{rows[2].paper_undiscounted} / {rows[1].paper_undiscounted} |\n\n"
        f"Largest deviation from the paper's printed numbers over N = 1..50: linear {dev_l:.1e}, "
        f"undiscounted {dev_u:.1e} (the paper prints 15 digits; our values are exact fractions, "
        "closed form `-(N-1)/(4N)` for odd N and `-(N+2)/(4N)` for even N). "
        f"Going to the orbit at once is strictly better with the linear discount for every N >= 2: {go}; "
        f"undiscounted only for even N: {even}. At N = 1 both strategies cost the same.\n"
    )


FIGURES = [_fig_motiv_exmp]


def reproduce(out, quality: str = "default", log=sys.stderr) -> Path:
    """Reproduce the paper's figures into the folder ``out``.

    Writes one CSV per figure, a PNG per figure when matplotlib is installed
    (the ``plot`` extra; without it data only, and the report says so) and
    ``REPORT.md`` with our numbers next to the paper's.

    Parameters
    ----------
    out : path
        Output folder (created).
    quality : {"quick", "default", "fine"}
        Grid resolution of the gridded examples.
    log : file or None
        Progress messages (stderr by default).

    Returns
    -------
    Path
        The path of ``REPORT.md``.
    """
    if quality not in ("quick", "default", "fine"):
        raise ValueError(f"quality={quality!r}: expected 'quick', 'default' or 'fine'")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    run = _Run(out, quality, log)
    for fig in FIGURES:
        fig(run)
    head = [
        "# finite_empc: reproduction of Schwenkel et al., linearly discounted economic MPC\n",
        f"Settings: `{quality}`. Total time {time.perf_counter() - run.t0:.1f} s.",
        "PNG figures were written." if run.plt is not None else
        "matplotlib is not installed (`pip install 'finite_empc[plot]'`): data only, no PNG figures.",
        "",
    ]
    report = out / "REPORT.md"
    report.write_text("\n".join(head) + "\n" + "\n".join(run.sections)
                      + "\n## Files\n\n" + "\n".join(f"- `{f}`" for f in run.files) + "\n")
    run.say(f"wrote {report}")
    return report
