"""Benchmark: a certified lower bound on every l^p (polynomial storage) against the periodic branch and bound.

Issue 13 (certified global optima, Fig. 'optimal_period_length'). For
Example 'Harmonic oscillator':

(a) ``storage_function(model, orbit, coefficients=oscillator_storage_coefficients(),
    tolerance=OSCILLATOR_STORAGE_TOLERANCE)``: the proof alone of the stored
    degree-6 storage (boxes, leaves, seconds, bound, gap); it bounds ``l^p``
    for **every** ``p``.
(b) ``--fit``: the same from scratch (cutting-plane rounds, seconds), at
    ``--fit-tolerance`` (default 5e-11, the stored fit's).
(c) Baseline, same run: ``optimal_periodic_orbit(model, p, solver="global")``
    for ``p`` in ``--periods`` (default 6 and 12), each bounding one period.

Run: ``python benchmarks/bench_storage.py [--fit] [--periods 6 12]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from finite_empc.continuous import optimal_periodic_orbit, oscillator_model
from finite_empc.continuous.storage import (OSCILLATOR_STORAGE_TOLERANCE, oscillator_storage_coefficients,
                                            storage_function)
from finite_empc.models import OSCILLATOR_REFINED_ORBIT


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fit", action="store_true", help="also fit the storage from scratch (minutes)")
    ap.add_argument("--fit-tolerance", type=float, default=5e-11)
    ap.add_argument("--periods", type=int, nargs="*", default=[6, 12])
    ap.add_argument("--time-limit", type=float, default=120.0)
    a = ap.parse_args(argv)
    m = oscillator_model()
    orbit = optimal_periodic_orbit(m, 6, seeds=[OSCILLATOR_REFINED_ORBIT])
    t = time.perf_counter()
    st = storage_function(m, orbit, coefficients=oscillator_storage_coefficients(),
                          tolerance=OSCILLATOR_STORAGE_TOLERANCE)
    print(f"(a) stored storage proven: bound {st.bound:.13f}, exact 6-orbit {st.l_star:.13f}, gap {st.gap:.2e}, "
          f"certified {st.certified}; {st.boxes:,} boxes, {st.leaves:,} leaves, {time.perf_counter() - t:.1f} s")
    if a.fit:
        t = time.perf_counter()
        fit = storage_function(m, orbit, tolerance=a.fit_tolerance,
                               progress=lambda i, margin, status: print(f"    round {i}: margin {margin:.4f}, {status}",
                                                                        flush=True))
        print(f"(b) fitted from scratch: {fit.rounds} rounds, bound {fit.bound:.13f}, gap {fit.gap:.2e}, certified "
              f"{fit.certified}, {time.perf_counter() - t:.1f} s")
    for p in a.periods:
        t = time.perf_counter()
        seeds = [np.vstack([OSCILLATOR_REFINED_ORBIT] * (p // 6))] if p % 6 == 0 else None
        o = optimal_periodic_orbit(m, p, solver="global", seeds=seeds, time_limit=a.time_limit)
        print(f"(c) baseline, periodic branch and bound p = {p}: bound {o.bound:.13f}, gap {o.gap:.2e}, certified "
              f"{o.certified}, {o.nodes:,} nodes, {time.perf_counter() - t:.1f} s")


if __name__ == "__main__":
    main()
