"""The run harness of :func:`reproduce`: settings, output folder, progress, CSV and PNG files, parallel map.

:func:`reproduce` runs the steps of :data:`FIGURES` in order on one
:class:`Run`; each step writes its files through the run and returns what
it found, and :func:`finite_empc.paper.report.write_report` turns the
findings into ``REPORT.md``.
"""

from __future__ import annotations

import csv
import io
import multiprocessing
import os
import sys
import time
from fractions import Fraction
from pathlib import Path

import numpy as np

from .._args import check_choice
from .data import PAPER_HORIZONS, PAPER_P_STAR
from .discounts import discount_study
from .growth import fig_conv_speed
from .motivating import fig_motiv_exmp
from .oscillator import PERIOD_LIMITS, fig_optimal_period_length, grid_convergence, oscillator_study
from .report import write_report

__all__ = ["QUALITY", "FIGURES", "PROGRESS_EVERY", "CERTIFY_PERIODS", "CERTIFY_LONG_PERIODS", "Run",
           "certified_periods", "reproduce"]

#: Grid settings per quality. ``aligned``: add the refined continuous orbit's
#: coordinates to the grid axes (``harmonic_oscillator(orbit_points=True)``),
#: so that the optimal orbit is a grid cycle and ``l*_grid = l*`` up to the
#: refinement's accuracy. ``refine``: horizons per scheme of the refined
#: continuous closed loops (:func:`finite_empc.continuous.closed_loop`;
#: p*-step MPC needs ``N >= p*``).
QUALITY = {
    "quick": dict(spacing=0.048, aligned=False, period_spacing=0.048, max_period=24, growth=(1e-8, 1.15),
                  certified_periods=(1, 2, 3, 6),
                  convergence=(), growth_max_N=1000,
                  refine=dict(linear=(15, 18, 24), pstep=(13,), undiscounted=(9, 27))),
    "default": dict(spacing=0.01, aligned=True, period_spacing=0.03, max_period=100, growth=(1e-9, 1.06),
                    certified_periods=range(1, 9),
                    convergence=(0.048, 0.02, 0.01), growth_max_N=10000,
                    refine=dict(linear=PAPER_HORIZONS, pstep=range(PAPER_P_STAR, PAPER_HORIZONS.stop),
                                undiscounted=PAPER_HORIZONS)),
    "fine": dict(spacing=0.0052, aligned=True, period_spacing=0.03, max_period=100, growth=(1e-10, 1.03),
                 certified_periods=range(1, 15),
                 convergence=(0.048, 0.02, 0.01, 0.0052), growth_max_N=10000,
                 refine=dict(linear=PAPER_HORIZONS, pstep=range(PAPER_P_STAR, PAPER_HORIZONS.stop),
                               undiscounted=PAPER_HORIZONS)),
}

#: The periods whose ``l^p`` ``--certify`` certifies (Fig. 'optimal_period_length'): 1..14 and 16..19. Measured
#: (session 11, warm-started node LPs, limit 180 s, both cores busy): p = 16, 17, 19 certified in 144-188 s; p = 15
#: and 20 ended at gaps 3.0e-3 and 1.5e-2, so they are left to the local values.
CERTIFY_PERIODS = (*range(1, 15), 16, 17, 18, 19)
#: ... and with ``certify_long`` also these, the periods of their own limits
#: (:data:`~finite_empc.paper.oscillator.PERIOD_LIMITS`): p = 15 (certified in 280 s in session 16) and p = 20
#: (1,108 s, session 17) need more than the 240 s of :data:`finite_empc.paper.oscillator.PERIOD_TIME_LIMIT` and
#: 100,000 nodes.
CERTIFY_LONG_PERIODS = tuple(sorted(PERIOD_LIMITS))



def certified_periods(certify_long: bool) -> tuple:
    """The periods whose ``l^p`` ``--certify`` certifies: :data:`CERTIFY_PERIODS`, with ``certify_long``
    (``--certify-long``) also :data:`CERTIFY_LONG_PERIODS`, in increasing order."""
    return tuple(sorted({*CERTIFY_PERIODS, *(CERTIFY_LONG_PERIODS if certify_long else ())}))


#: The steps of :func:`reproduce`, in the report's order.
FIGURES = [fig_motiv_exmp, fig_optimal_period_length, oscillator_study, fig_conv_speed, grid_convergence,
           discount_study]

#: Seconds between two progress lines of one loop (the last line is always written).
PROGRESS_EVERY = 10.0


class Run:
    """Output folder, settings (``QUALITY[quality]``), progress log and the files written."""

    def __init__(self, out, quality, log):
        self.out = Path(out)
        self.quality = quality
        self.settings = QUALITY[quality]
        self.log = log
        self.files: list[str] = []
        self.t0 = time.perf_counter()
        self._last_progress = -float("inf")
        try:
            from ..plot import require_matplotlib

            self.plt = require_matplotlib()
        except ImportError:
            self.plt = None

    def say(self, msg):
        if self.log is not None:
            self.log.write(f"[{time.perf_counter() - self.t0:6.1f} s] {msg}\n")
            self.log.flush()

    def progress(self, what: str, k: int, n: int, since: float, unit: str = "tasks"):
        """``what: k/n unit, rate unit/s, eta`` (since ``since``).

        On a terminal: a progress bar redrawn in place after every task. Not on
        a terminal (a log file, CI): a plain line at most every
        :data:`PROGRESS_EVERY` s and at ``k = n``.
        """
        now = time.perf_counter()
        rate = k / max(now - since, 1e-9)
        eta = (n - k) / rate if rate > 0 else float("inf")
        text = f"{what}: {k}/{n} {unit}, {rate:.3g} {unit}/s, {eta:.0f} s left"
        if self.log is not None and getattr(self.log, "isatty", lambda: False)():
            width = 24
            bar = "#" * int(width * k / max(n, 1))
            self.log.write(f"\r[{now - self.t0:6.1f} s] [{bar:<{width}}] {text}" + ("\n" if k >= n else ""))
            self.log.flush()
            return
        if k < n and now - self._last_progress < PROGRESS_EVERY:
            return
        self._last_progress = now
        self.say(text)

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

    @staticmethod
    def workers(n_tasks: int) -> int:
        """Worker processes for ``n_tasks`` tasks: one per core, and only where ``fork`` shares the parent's data."""
        if "fork" not in multiprocessing.get_all_start_methods():
            return 1
        return max(1, min(n_tasks, os.cpu_count() or 1))

    def map(self, fn, tasks, jobs: int, what: str, unit: str = "tasks") -> list:
        """``[fn(t) for t in tasks]`` on ``jobs`` forked processes, with progress lines (``what: k/n unit``)."""
        tasks = list(tasks)
        n = len(tasks)
        since = time.perf_counter()
        if jobs <= 1:
            out = []
            for k, task in enumerate(tasks, 1):
                out.append(fn(task))
                self.progress(what, k, n, since, unit)
            return out
        from concurrent.futures import ProcessPoolExecutor, as_completed

        out = [None] * n
        with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("fork")) as ex:
            futures = {ex.submit(fn, task): k for k, task in enumerate(tasks)}
            for done, future in enumerate(as_completed(futures), 1):
                out[futures[future]] = future.result()
                self.progress(what, done, n, since, unit)
        return out


def _csv_value(v):
    """A CSV cell: a Fraction as ``p/q``, a float (numpy's too) as its shortest repr, a numpy scalar as its value."""
    if isinstance(v, Fraction):
        return str(v)
    if isinstance(v, (float, np.floating)):
        return repr(float(v))  # numpy >= 2: repr(np.float64(0.1)) is "np.float64(0.1)"
    if isinstance(v, np.generic):
        return v.item()
    return v


def reproduce(out, quality: str = "default", log=sys.stderr, certify: bool = False,
              certify_long: bool = False) -> Path:
    """Reproduce the paper's figures into the folder ``out``.

    Writes one CSV per figure, a PNG per figure when matplotlib is installed
    (the ``plot`` extra; without it data only, and the report says so) and
    ``REPORT.md`` with our numbers next to the paper's.

    Parameters
    ----------
    out : path
        Output folder (created).
    quality : {"quick", "default", "fine"}
        Grid resolution of the gridded examples (:data:`QUALITY`).
    log : file or None
        Progress messages (stderr by default).
    certify : bool
        Also run the certified continuous closed loops of Figs. 'aap' and
        'tp' (:mod:`finite_empc.paper.certified`: N = 2..14 of the three
        schemes, undiscounted N = 15, 21, 27 for the paper's claim that MPC
        waits at ``x0^1``), the paper's Fig. 'ss' loop from ``x0^2`` checked
        against the certified MPC (and the first 12 states of its loop from
        ``x0^3``), the certified ``l^p`` (:data:`CERTIFY_PERIODS`) and
        the certified discount loops, and the loops that move beyond N = 14
        (:data:`finite_empc.paper.certified.MOVING_HORIZONS`). Measured in
        session 16 on 2 cores: 25 min 24 s, peak 3.0 GB (the ``x0^3`` check
        6.6 min of it; 20 min 53 s and 0.96 GB without it); session 18: 25 min
        51 s, and peak 1.66 GB with its leaner tree nodes.
    certify_long : bool
        With ``certify``: also the certified ``l^15`` and ``l^20``
        (:data:`CERTIFY_LONG_PERIODS`) and the disputed loops that take longer
        (:data:`finite_empc.paper.certified.LONG_RUN_HORIZONS`; undiscounted
        N = 20 and 23 took 394 s and 469 s on one core in session 16, the
        whole run 32 min 40 s; in session 17, with ``l^20`` (1,034 s in the
        run), 47 min 12 s and 5.0 GB, which was ``l^20``'s tree: 3.0 GB since
        session 18).

    Returns
    -------
    Path
        The path of ``REPORT.md``.
    """
    check_choice(quality, "quality", tuple(QUALITY))
    if certify_long and not certify:
        raise ValueError("certify_long=True needs certify=True (the long loops are part of the certified study)")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    run = Run(out, quality, log)
    steps = list(FIGURES)
    if certify:
        from .certified import certified_oscillator
        from .discounts import certified_discounts

        # the storage's stored coefficients are proven again as in the default run: a fit from scratch adds about
        # 5 minutes (measured: 12 rounds, 306 s in a --certify run) and no new bound (benchmarks/bench_storage.py --fit)
        run.settings = {**run.settings, "certified_periods": certified_periods(certify_long),
                        "certify_long": certify_long}
        steps += [certified_oscillator, certified_discounts]
    findings = [step(run) for step in steps]
    report = write_report(run, findings)
    run.say(f"wrote {report}")
    return report
