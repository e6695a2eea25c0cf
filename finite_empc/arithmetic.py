"""Number types: exact (``Fraction``) versus float64, and how ties are decided.

Every algorithm of the library is written once over numpy arrays whose dtype
is either ``float64`` (float mode) or ``object`` holding Python ``int`` and
``fractions.Fraction`` values (exact mode). This module is the one place that
knows the difference:

* **Exact mode** (:attr:`Arithmetic.exact` true). Costs are ints or
  ``Fraction``; sums and products stay exact; two values tie only when they are
  equal. Infeasible values are ``math.inf`` (a float that compares correctly
  with ``Fraction``).
* **Float mode**. Costs are float64. A candidate value ``c`` ties with the best
  value ``m`` of its comparison when ``c <= m + atol + rtol * |m|`` (defaults
  ``atol = rtol = 1e-9``). The same rule is used wherever the library decides
  ties (optimal first inputs, closed-loop feedbacks, critical transitions).

Numbers handed to the library are checked, never silently coerced: a bool, a
complex number, NaN, an infinity or a non-number raises with the offending item
named.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

__all__ = ["Arithmetic", "DEFAULT_ATOL", "DEFAULT_RTOL", "check_number", "is_exact_number"]

#: Default absolute tie tolerance in float mode.
DEFAULT_ATOL = 1e-9
#: Default relative tie tolerance in float mode.
DEFAULT_RTOL = 1e-9

INF = math.inf


def is_exact_number(value) -> bool:
    """Whether ``value`` is an exact real number (int or ``Fraction``, not bool)."""
    if isinstance(value, (bool, np.bool_)):
        return False
    return isinstance(value, (numbers.Integral, Fraction))


def check_number(value, what: str):
    """Return ``value`` if it is a finite real number, else raise.

    Parameters
    ----------
    value : object
        The number to check.
    what : str
        How to name the offending item in the error message, e.g.
        ``"cost of transition ('a', 0, 'b', nan)"``.

    Raises
    ------
    TypeError
        For a bool, a complex number or something that is not a number.
    ValueError
        For NaN or an infinity.
    """
    if isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{what} is a bool ({value!r}); expected a real number (int, Fraction or float)")
    if isinstance(value, numbers.Complex) and not isinstance(value, numbers.Real):
        raise TypeError(f"{what} is complex ({value!r}); expected a real number")
    if not isinstance(value, numbers.Real):
        raise TypeError(f"{what} is {type(value).__name__} ({value!r}); expected a real number (int, Fraction or float)")
    if not is_exact_number(value) and not math.isfinite(value):
        raise ValueError(f"{what} is {value!r}; expected a finite real number")
    return value


@dataclass(frozen=True)
class Arithmetic:
    """The number mode of a system: exact or float64 with a tie tolerance.

    Parameters
    ----------
    exact : bool
        Exact mode (object arrays of int/``Fraction``) or float mode (float64).
    atol, rtol : float
        Float mode only: a candidate ``c`` ties with the best value ``m`` when
        ``c <= m + atol + rtol * |m|``. Ignored in exact mode.
    """

    exact: bool
    atol: float = DEFAULT_ATOL
    rtol: float = DEFAULT_RTOL

    def __post_init__(self):
        for name in ("atol", "rtol"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Real) or not (v >= 0) or not math.isfinite(v):
                raise ValueError(f"tie tolerance {name}={v!r}: expected a finite number >= 0")

    @property
    def dtype(self):
        """``object`` in exact mode, ``float64`` in float mode."""
        return np.dtype(object) if self.exact else np.dtype(np.float64)

    @property
    def zero(self):
        """0 of this mode (the int 0 in exact mode, 0.0 in float mode)."""
        return 0 if self.exact else 0.0

    @property
    def one(self):
        """1 of this mode (the int 1 in exact mode, 1.0 in float mode)."""
        return 1 if self.exact else 1.0

    @property
    def undefined(self):
        """The entry for "not defined here" in a per-transition result: ``None`` (exact) or NaN (float)."""
        return None if self.exact else math.nan

    def ratio(self, p: int, q: int = 1):
        """``p / q`` for ints: ``Fraction(p, q)`` in exact mode, float otherwise."""
        return Fraction(p, q) if self.exact else p / q

    def from_ints(self, values: np.ndarray) -> np.ndarray:
        """An integer array in this mode: Python ints in an object array (exact) or float64."""
        return np.asarray(values).astype(object if self.exact else np.float64)

    def allowance(self, atol: float, rtol: float, scale) -> float:
        """A round-off allowance ``atol + rtol * scale`` in float mode, 0 in exact mode.

        For the algorithms' own documented tolerances (Howard's stopping test,
        the certificates of :mod:`finite_empc.orbits`), next to the system's
        tie tolerance (:meth:`tie_bound`).
        """
        return 0 if self.exact else atol + rtol * float(scale)

    def number(self, value, what: str):
        """Convert one checked scalar to this mode (exact mode refuses floats).

        Raises
        ------
        TypeError
            In exact mode for a float (use ``Fraction`` or ``exact=False``).
        """
        check_number(value, what)
        if self.exact:
            if not is_exact_number(value):
                raise TypeError(
                    f"{what} is the float {value!r} but the system is in exact mode; "
                    f"pass an int or a Fraction (e.g. Fraction('{value}'))"
                )
            return Fraction(value) if not isinstance(value, (int, Fraction)) else value
        return float(value)

    def array(self, values) -> np.ndarray:
        """A 1-D array of this mode's dtype from already checked values."""
        if self.exact:
            out = np.empty(len(values), dtype=object)
            out[:] = list(values)
            return out
        return np.asarray(values, dtype=np.float64)

    def zeros(self, n: int) -> np.ndarray:
        """``n`` zeros of this mode's dtype (Python ints 0 in exact mode)."""
        if self.exact:
            out = np.empty(n, dtype=object)
            out[:] = 0
            return out
        return np.zeros(n)

    def full_inf(self, n: int) -> np.ndarray:
        """``n`` infinities of this mode's dtype."""
        out = np.empty(n, dtype=self.dtype)
        out[:] = INF
        return out

    def tie_bound(self, best):
        """Largest value that still ties with ``best`` (array or scalar).

        Exact mode: ``best`` itself. Float mode: ``best + atol + rtol * |best|``.
        """
        if self.exact:
            return best
        return best + (self.atol + self.rtol * np.abs(best))

    def is_le(self, a, b) -> np.ndarray:
        """Elementwise ``a <= b`` up to the tolerance: ``a <= tie_bound(b)`` (exact: ``a <= b``)."""
        a = np.asarray(a, dtype=self.dtype)
        b = np.asarray(b, dtype=self.dtype)
        with np.errstate(invalid="ignore"):
            return np.asarray(a <= self.tie_bound(b), dtype=bool)

    def is_close(self, a, b) -> np.ndarray:
        """Elementwise ``a == b`` (exact) or ``|a - b| <= atol + rtol max(|a|, |b|)`` (float), finite inputs."""
        a = np.asarray(a, dtype=self.dtype)
        b = np.asarray(b, dtype=self.dtype)
        if self.exact:
            return np.asarray(a == b, dtype=bool)
        return np.asarray(np.abs(a - b) <= self.atol + self.rtol * np.maximum(np.abs(a), np.abs(b)), dtype=bool)

    def is_lt(self, a, b, scale=0.0) -> np.ndarray:
        """Elementwise ``a < b`` beyond the tie tolerance: ``a < b - (atol + rtol (|b| + scale))`` (exact: ``a < b``)."""
        a = np.asarray(a, dtype=self.dtype)
        b = np.asarray(b, dtype=self.dtype)
        if self.exact:
            return np.asarray(a < b, dtype=bool)
        with np.errstate(invalid="ignore"):  # an infinite b keeps its value: inf - inf would be NaN
            return np.asarray(a < np.where(np.isfinite(b), b - (self.atol + self.rtol * (np.abs(b) + scale)), b),
                              dtype=bool)

    def divide(self, num, den):
        """``num / den`` for an integer ``den`` (scalar or array): an exact ``Fraction`` in exact mode.

        ``inf`` stays ``inf``.
        """
        if self.exact:
            if isinstance(num, np.ndarray):
                out = np.empty(num.size, dtype=object)
                out[:] = [Fraction(v) / int(k) if not isinstance(v, float) else v
                          for v, k in zip(num.ravel(), np.broadcast_to(den, num.shape).ravel())]
                return out.reshape(num.shape)
            return num if isinstance(num, float) else Fraction(num) / int(den)
        return num / den

    def total(self, values):
        """The exact (exact mode) or float64 sum of an iterable of this mode's numbers."""
        return sum(values, 0 if self.exact else 0.0)

    def mean(self, values):
        """Mean of a non-empty sequence: ``Fraction`` in exact mode, float otherwise."""
        values = list(values)
        if not values:
            raise ValueError("mean of no values")
        return self.output(self.divide(self.total(values), len(values)))

    def is_tied(self, candidate, best):
        """Elementwise: does ``candidate`` tie with (or beat) ``best``?

        :meth:`is_le`, except that an infinite ``best`` (an infeasible
        comparison) ties with nothing.
        """
        return np.logical_and(self.is_le(candidate, best), _isfinite(np.asarray(best, dtype=self.dtype)))

    def output(self, value):
        """A scalar as returned to users: ``Fraction`` (or ``inf``) / ``float``."""
        if self.exact:
            if isinstance(value, float):  # only inf reaches here
                return value
            return Fraction(value)
        return float(value)

    def output_array(self, values: np.ndarray) -> np.ndarray:
        """An array as returned to users: object array of ``Fraction``/``inf``, or float64."""
        if self.exact:
            out = np.empty(len(values), dtype=object)
            out[:] = [self.output(v) for v in values]
            return out
        return np.asarray(values, dtype=np.float64)


def _isfinite(values) -> np.ndarray:
    values = np.asarray(values)
    if values.dtype == object:
        return np.array([not (isinstance(v, float) and math.isinf(v)) for v in values.ravel()], dtype=bool).reshape(
            values.shape
        )
    return np.isfinite(values)


def isfinite(values) -> np.ndarray:
    """Elementwise finiteness for float64 and exact object arrays."""
    return _isfinite(values)
