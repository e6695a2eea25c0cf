"""Benchmark: one float-mode DP step of :func:`finite_empc.solve` over a big random system.

Builds a random float system (default 1e5 states, out-degree 100: 1e7
transitions) with :meth:`FiniteSystem.from_arrays`, solves a horizon of 10
(one vectorised backward step per horizon for the linear discount) and prints
the time per DP step and the transitions relaxed per second, next to the
baseline measured in the same run: a straightforward per-transition pure-Python
loop DP step on a smaller system (default 1e5 transitions), scaled per
transition. Target: >= 1e8 transitions per second per DP step on one core.

Run as ``python3 benchmarks/bench_dp.py`` (``--help`` for sizes). Not run by pytest.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from finite_empc import FiniteSystem, solve
from finite_empc.dp import bellman_step, candidates, row_min

TARGET = 1e8


def random_system(n_states: int, degree: int, seed: int) -> FiniteSystem:
    """Random float system: every state has ``degree`` transitions to uniform random states."""
    rng = np.random.default_rng(seed)
    E = n_states * degree
    source = np.repeat(np.arange(n_states, dtype=np.int32), degree)
    target = rng.integers(0, n_states, E, dtype=np.int32)
    cost = rng.random(E)
    inputs = np.tile(np.arange(degree, dtype=np.int32), n_states)  # distinct per state (heads may repeat)
    return FiniteSystem.from_arrays(source, target, cost, input=inputs, exact=False)


def python_loop_step(indptr, heads, costs, a, c, prev):
    """The straightforward baseline: one renormalised Bellman step, one Python iteration per transition."""
    n = len(indptr) - 1
    best = [math.inf] * n
    for i in range(n):
        m = math.inf
        for p in range(indptr[i], indptr[i + 1]):
            v = a * costs[p] + c * prev[heads[p]]
            if v < m:
                m = v
        best[i] = m
    delta = min((b for b in best if b < math.inf), default=0.0)
    return [b - delta for b in best], delta


def timed(f, repeat):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return times


def _cpu_time(f):
    t = time.process_time()
    f()
    return time.process_time() - t


def fmt(times, per=1.0):
    return f"best {min(times) / per * 1e3:8.2f} ms   median {statistics.median(times) / per * 1e3:8.2f} ms"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--states", type=int, default=100_000, help="states of the big system (default 1e5)")
    ap.add_argument("--degree", type=int, default=100, help="out-degree (default 100: 1e7 transitions)")
    ap.add_argument("--horizon", type=int, default=10, help="horizon solved per run (default 10)")
    ap.add_argument("--repeat", type=int, default=5, help="runs of each measurement (default 5)")
    ap.add_argument("--loop-transitions", type=int, default=100_000,
                    help="transitions of the pure-Python baseline system (default 1e5)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    E = args.states * args.degree
    print(f"finite_empc DP benchmark: {args.states:,} states x out-degree {args.degree} = {E:,} transitions, "
          f"float mode, horizon {args.horizon}, {args.repeat} runs each")

    t = time.perf_counter()
    system = random_system(args.states, args.degree, args.seed)
    print(f"build (from_arrays, exact=False): {time.perf_counter() - t:8.3f} s")

    # full solve: time per DP step = solve time / horizon
    cpu = []
    solve_times = timed(lambda: cpu.append(_cpu_time(lambda: solve(system, args.horizon, "linear"))), args.repeat)
    step_best = min(solve_times) / args.horizon
    step_median = statistics.median(solve_times) / args.horizon
    print(f"solve(horizon={args.horizon}) per DP step:     {fmt(solve_times, args.horizon)}   (wall clock)")
    print(f"{'':35s}{fmt(cpu, args.horizon)}   (CPU time of this process)")

    # the kernels alone (scratch buffers reused as in a sweep)
    prev = np.random.default_rng(args.seed + 1).random(system.n_states)
    a, c = 7.0, 1.0  # a linear-discount step (a_n = n, c_n = 1)
    print(f"  bellman_step (blocked)          {fmt(timed(lambda: bellman_step(system, a, c, prev), args.repeat))}")
    print(f"  candidates (whole array)        {fmt(timed(lambda: candidates(system, a, c, prev), args.repeat))}")
    cand = candidates(system, a, c, prev)
    print(f"  row_min (whole array)           {fmt(timed(lambda: row_min(system, cand), args.repeat))}")

    # baseline: per-transition pure-Python loop on a smaller system with the same out-degree
    small_states = max(1, args.loop_transitions // args.degree)
    small = random_system(small_states, args.degree, args.seed + 2)
    indptr, heads, costs = small.indptr.tolist(), small.heads.tolist(), small.costs.tolist()
    sprev = np.random.default_rng(args.seed + 3).random(small.n_states)
    sprev_list = sprev.tolist()
    loop_times = timed(lambda: python_loop_step(indptr, heads, costs, a, c, sprev_list), max(1, min(args.repeat, 3)))
    # same arithmetic, so the vectorised step must agree exactly with the loop
    U_loop, d_loop = python_loop_step(indptr, heads, costs, a, c, sprev_list)
    U_vec, d_vec = bellman_step(small, a, c, sprev)
    assert d_loop == d_vec and np.array_equal(np.asarray(U_loop), U_vec), "vectorised step differs from the loop"
    loop_per_tr = min(loop_times) / small.n_transitions
    loop_per_tr_med = statistics.median(loop_times) / small.n_transitions

    rate_best, rate_median = E / step_best, E / step_median
    cpu_best, cpu_median = E * args.horizon / min(cpu), E * args.horizon / statistics.median(cpu)
    print()
    print(f"{'':34s}{'best':>14s}{'median':>14s}")
    print(f"{'numpy DP step: transitions/s':34s}{rate_best:14.3e}{rate_median:14.3e}")
    print(f"{'  (per CPU second)':34s}{cpu_best:14.3e}{cpu_median:14.3e}")
    print(f"{'numpy DP step: ns/transition':34s}{step_best / E * 1e9:14.3f}{step_median / E * 1e9:14.3f}")
    print(f"{'Python loop: transitions/s':34s}{1 / loop_per_tr:14.3e}{1 / loop_per_tr_med:14.3e}"
          f"   ({small.n_transitions:,} transitions)")
    print(f"{'Python loop: ns/transition':34s}{loop_per_tr * 1e9:14.3f}{loop_per_tr_med * 1e9:14.3f}")
    print(f"{'speed-up (numpy / loop)':34s}{rate_best * loop_per_tr:14.1f}{rate_median * loop_per_tr_med:14.1f}")
    print(f"target >= {TARGET:.0e} transitions/s per DP step: {'met' if rate_best >= TARGET else 'MISSED'} "
          f"(best), {'met' if rate_median >= TARGET else 'MISSED'} (median)")


if __name__ == "__main__":
    main()
