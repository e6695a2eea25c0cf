"""Linear underestimators of ``x^3`` on an interval (private): the cuts of the certified global solver.

On ``[lo, hi]`` the convex envelope of ``x^3`` is

* the secant from ``lo`` to ``hi`` if ``hi <= -lo/2`` (in particular if ``hi <= 0``);
* otherwise, for ``lo < 0``, the secant from ``lo`` to the tangent point
  ``t0 = -lo/2`` (it touches the cube there), then the cube on ``[t0, hi]``;
* the cube itself if ``lo >= 0``.

Its outer linearisation is a set of *cuts* ``z >= a + b x``: the secant and
tangents ``3 t^2 x - 2 t^3`` at points ``t`` of the convex part. A cut is
stored by the points that define it (``("tangent", t)`` or ``("secant", p,
q)``, floats), so its exact coefficients are recomputed in exact rationals by
:func:`exact_cut` (``_Q``: ``gmpy2.mpq`` where installed, else ``Fraction``;
the same values), and :func:`cut_is_valid` proves in exact arithmetic that it
lies below ``x^3`` on the interval:

* ``x^3 - (3 t^2 x - 2 t^3) = (x - t)^2 (x + 2 t) >= 0`` for ``x >= -2 t``;
* ``x^3 - secant_{p,q}(x) = (x - p)(x - q)(x + p + q)``, which is ``>= 0`` on
  ``[lo, hi]`` when ``p <= lo`` and either ``q = -p/2`` (then
  ``(x - q)(x + p + q) = (x - q)^2``) or ``hi <= q <= -p/2`` (then
  ``x - q <= 0`` and ``x + p + q <= 2 q + p <= 0``). A cut valid on an
  interval stays valid on its sub-intervals.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

try:  # exact rationals in C for the certificate check (the same values as Fraction, 14x faster per operation)
    from gmpy2 import mpq as _Q
except ImportError:  # pragma: no cover - gmpy2 is in the refine and test extras
    _Q = Fraction

__all__ = ["envelope_cuts", "tangent", "exact_cut", "cut_is_valid", "cut_coefficients", "convex_from",
           "envelope_value"]


def _left(lo: float) -> float:
    """Where the secants of ``[lo, hi]`` start: ``lo``, or the float just below it where ``-lo/2`` is not a
    float (a subnormal ``lo`` with an odd last bit), so that ``-p/2`` is exact and the cuts stay provable."""
    return lo if lo >= 0 or -2 * (-lo / 2) == lo else math.nextafter(lo, -math.inf)


def convex_from(lo: float, hi: float):
    """The start of the convex part of the envelope on ``[lo, hi]`` (``t0 = -lo/2``), or None if it is one secant."""
    if lo >= 0:
        return lo
    t0 = -_left(lo) / 2
    return None if t0 >= hi else t0


def envelope_cuts(lo: float, hi: float, tangents: int = 3) -> list:
    """The secant (if any) and ``tangents`` tangents spread over the convex part of ``[lo, hi]``.

    None on a single point (``lo >= hi``): the bounds ``lo^3 <= z <= hi^3`` fix ``z`` there.
    """
    if hi <= lo:
        return []
    t0, p = convex_from(lo, hi), _left(lo)
    if t0 is None:
        return [("secant", p, hi)]
    cuts = [] if lo >= 0 else [("secant", p, t0)]
    if lo >= 0 or tangents > 0:
        cuts += [("tangent", float(t)) for t in np.unique(np.linspace(t0, hi, max(tangents, 1)))]
    return cuts


def tangent(t: float, lo: float, hi: float):
    """The tangent cut at ``t`` if it is valid on ``[lo, hi]`` and ``t`` lies in the convex part, else None."""
    t0 = convex_from(lo, hi)
    if hi <= lo or t0 is None or not (t0 <= t <= hi):
        return None
    return ("tangent", float(t))


def cut_coefficients(cut) -> tuple:
    """``(a, b)`` of the cut ``z >= a + b x`` in floats (for the LP)."""
    if cut[0] == "tangent":
        t = cut[1]
        return -2.0 * t ** 3, 3.0 * t * t
    p, q = cut[1], cut[2]
    b = q * q + p * q + p * p
    return p ** 3 - b * p, b


def exact_cut(cut) -> tuple:
    """``(a, b)`` of the cut in exact rational arithmetic (from its defining float points)."""
    if cut[0] == "tangent":
        t = _Q(cut[1])
        return -2 * t ** 3, 3 * t * t
    p, q = _Q(cut[1]), _Q(cut[2])
    b = q * q + p * q + p * p
    return p ** 3 - b * p, b


def cut_is_valid(cut, lo: Fraction, hi: Fraction) -> bool:
    """Whether ``a + b x <= x^3`` on ``[lo, hi]``, proven exactly (see the module docstring)."""
    kind = cut[0]
    if kind == "tangent" and len(cut) == 2:
        t = _Q(cut[1])
        return lo >= -2 * t or lo == hi == t
    if kind == "secant" and len(cut) == 3:
        p, q = _Q(cut[1]), _Q(cut[2])
        return p <= lo and p < q and (q == -p / 2 or (q >= hi and 2 * q <= -p))
    return False


def envelope_value(x: float, lo: float, hi: float) -> float:
    """The convex envelope of ``x^3`` on ``[lo, hi]`` at ``x`` (floats; for branching decisions)."""
    t0 = convex_from(lo, hi)
    if t0 is None or x <= t0:
        q = hi if t0 is None else t0
        a, b = cut_coefficients(("secant", lo, q)) if q > lo else (lo ** 3, 0.0)
        return a + b * x
    return x ** 3
