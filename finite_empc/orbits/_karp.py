"""Karp's (1978) minimum cycle mean: an independent algorithm for cross-checks (private)."""

from __future__ import annotations

import math

import numpy as np

from ._graph import _Graph

INF = math.inf


def _karp(g: _Graph):
    """Karp's minimum cycle mean on walks *starting* at each state, and a potential.

    ``F_k(v)`` = least cost of a walk of exactly ``k`` transitions from ``v``;
    ``l* = min_v max_{0<=j<n} (F_n(v) - F_j(v)) / (n - j)`` (Karp 1978 on the
    reversed graph); the potential ``lambda(v) = -min_{0<=j<n} (F_j(v) - j l*)``.
    Three sweeps of ``n`` vectorised steps: ``O(n E)`` time, ``O(n)`` memory.
    """
    arith, n = g.arith, g.n
    starts = g.indptr[:-1]

    def step(F):
        return np.minimum.reduceat(g.costs + F[g.heads], starts)

    F = arith.zeros(n)
    for _ in range(n):
        F = step(F)
    Fn = F
    F = arith.zeros(n)
    worst = None
    for j in range(n):
        r = arith.divide(Fn - F, n - j)
        worst = r if worst is None else np.maximum(worst, r)
        F = step(F)
    lstar = worst.min()
    F = arith.zeros(n)
    pot = None
    for j in range(n):
        v = F - lstar * j
        pot = v if pot is None else np.minimum(pot, v)
        F = step(F)
    return lstar, -pot
