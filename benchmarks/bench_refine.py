"""Benchmark: refined continuous closed loops (:func:`finite_empc.continuous.refine.refine_closed_loop`).

On the oscillator's default grid (spacing 0.01 with the refined orbit's
points), one LDE-MPC closed loop from ``x0^1`` (42 steps, the paper run's
seeds: horizons ``N-6..N+6`` and ``6, 12, ..., 48`` at the first step) per
horizon, timed three ways in the same run:

* as shipped: BLAS limited to one thread during the solves (threadpoolctl);
* baseline: BLAS threads unrestricted, machine otherwise idle;
* baseline under load: BLAS threads unrestricted while a CPU-bound process
  occupies another core (the situation of the paper run, which uses one
  worker process per core).

Prints wall time, local solves and SLSQP iterations, and ``J^tr`` next to the
paper's value (the three must agree). Run as
``python3 benchmarks/bench_refine.py [--horizons 15 30 45]``. Not run by pytest.
"""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing
import time

import finite_empc.continuous.refine as refine
from finite_empc import optimal_orbit, solve
from finite_empc.models import harmonic_oscillator, oscillator_initial_states
from finite_empc.paper import paper_series


def busy(stop):
    x = 0
    while not stop.is_set():
        for _ in range(100_000):
            x += 1


def run_loops(s, x1, sol, ref, horizons, tp):
    out = []
    for N in horizons:
        t = time.perf_counter()
        cl = refine.refine_closed_loop(s, x1, horizon=N, steps=42, solution=sol, l_star=ref, spread=6,
                                       horizons=range(6, 51, 6), spread_steps=1)
        out.append((N, time.perf_counter() - t, cl.solves, cl.iterations, cl.transient_performance(25), tp[N]))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--horizons", type=int, nargs="+", default=[15, 30, 45])
    args = ap.parse_args(argv)
    s = harmonic_oscillator(0.01)
    x1 = oscillator_initial_states()["x0^1"]
    ref = refine.refine_orbit(s, optimal_orbit(s, reachable_from=s.locate(x1)))
    sol = solve(s, max(args.horizons) + 6, "linear")
    tp = dict(zip(map(int, paper_series("tp")["linear"][0]), paper_series("tp")["linear"][1]))
    print(f"{s}; refined l* = {ref.l_star:.10f}")

    shipped = run_loops(s, x1, sol, ref, args.horizons, tp)
    limit = refine._one_blas_thread
    refine._one_blas_thread = contextlib.nullcontext
    try:
        idle = run_loops(s, x1, sol, ref, args.horizons, tp)
        stop = multiprocessing.Event()
        hog = multiprocessing.Process(target=busy, args=(stop,), daemon=True)
        hog.start()
        try:
            loaded = run_loops(s, x1, sol, ref, args.horizons, tp)
        finally:
            stop.set()
            hog.join()
    finally:
        refine._one_blas_thread = limit
    print(f"{'N':>3} {'shipped s':>10} {'idle, threaded s':>17} {'loaded, threaded s':>19} {'solves':>7} "
          f"{'iterations':>10} {'J^tr':>10} {'paper':>10}")
    for a, b, c in zip(shipped, idle, loaded):
        print(f"{a[0]:3d} {a[1]:10.2f} {b[1]:17.2f} {c[1]:19.2f} {a[2]:7d} {a[3]:10d} {a[4]:10.7f} {a[5]:10.7f}"
              + ("" if abs(a[4] - b[4]) < 1e-9 and abs(a[4] - c[4]) < 1e-9 else "  (variants disagree)"))
    tot = [sum(r[1] for r in v) for v in (shipped, idle, loaded)]
    print(f"total: shipped {tot[0]:.1f} s, threaded idle {tot[1]:.1f} s ({tot[1] / tot[0]:.1f}x), "
          f"threaded under load {tot[2]:.1f} s ({tot[2] / tot[0]:.1f}x)")


if __name__ == "__main__":
    main()
