"""Linear underestimators of ``x^3`` on an interval (private): the cuts of the certified global solver.

On ``[lo, hi]`` the convex envelope of ``x^3`` is

* the secant from ``lo`` to ``hi`` if ``hi <= -lo/2`` (in particular if ``hi <= 0``);
* otherwise, for ``lo < 0``, the secant from ``lo`` to the tangent point
  ``t0 = -lo/2`` (it touches the cube there), then the cube on ``[t0, hi]``;
* the cube itself if ``lo >= 0``.

Its outer linearisation is a set of *cuts* ``z >= a + b x``: the secant and
tangents ``3 t^2 x - 2 t^3`` at points ``t`` of the convex part (built, in
floats, by :class:`~finite_empc.continuous._cuts.CutSet`). A cut is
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

from fractions import Fraction

try:  # exact rationals in C for the certificate check (the same values as Fraction, 14x faster per operation)
    from gmpy2 import mpq as _Q
except ImportError:  # pragma: no cover - gmpy2 is in the refine and test extras
    _Q = Fraction

__all__ = ["exact_cut", "cut_is_valid"]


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
