"""Discount functions: the weights ``w_n(k)`` of the horizon-``n`` cost.

The cost of an input sequence of length ``n`` is (eq. (costfct) with ``T = N = n``)

    J_n(x, u) = sum_{k=0}^{n-1} w_n(k) l(x_u(k, x), u(k)).

Available discounts:

* ``"linear"`` (:data:`linear`): ``w_n(k) = (n - k)/n``, the paper's
  ``beta_N`` (eq. (beta)).
* ``"undiscounted"`` (:data:`undiscounted`): ``w_n(k) = 1``.
* :func:`exponential` ``(b)``: ``w_n(k) = b**k`` with ``b > 0``.
* :func:`weights` ``(w)`` or any callable ``w(n, k)``: general time-varying
  weights.

The first three are *recursive*: ``G_n = min_u [a_n l(x, u) + c_n G_{n-1}(f(x, u))]``
and ``V_n = G_n / d_n`` with scalars ``(a_n, c_n, d_n)`` (for the linear
discount ``G_n = n V_n``, ``a_n = n``, ``c_n = d_n`` as in Lemma 'Dynamic
programming principle'), so one backward sweep gives every horizon ``1..N``.
A general callable has no such recursion: each horizon gets its own backward
pass of ``n`` steps (``O(N^2)`` steps for all horizons up to ``N``).
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Callable

from .arithmetic import Arithmetic, check_number

__all__ = ["Discount", "linear", "undiscounted", "exponential", "weights", "as_discount"]


@dataclass(frozen=True)
class Discount:
    """A discount function ``w_n(k)``.

    Use :data:`linear`, :data:`undiscounted`, :func:`exponential` or
    :func:`weights` rather than this constructor.

    Attributes
    ----------
    name : str
        ``"linear"``, ``"undiscounted"``, ``"exponential(b)"`` or a custom name.
    recursive : bool
        Whether one backward sweep serves every horizon.
    """

    name: str
    kind: str
    base: object = None
    func: Callable | None = field(default=None, compare=False)

    @property
    def recursive(self) -> bool:
        return self.kind != "custom"

    def __repr__(self):
        return f"Discount({self.name})"

    def weight(self, n: int, k: int, arith: Arithmetic):
        """``w_n(k)`` in the number mode ``arith``.

        Raises
        ------
        TypeError, ValueError
            If a custom weight is not a finite real number, or is a float while
            the system is exact.
        """
        if self.kind == "linear":
            return Fraction(n - k, n) if arith.exact else (n - k) / n
        if self.kind == "undiscounted":
            return 1 if arith.exact else 1.0
        if self.kind == "exponential":
            b = arith.number(self.base, f"exponential discount base b={self.base!r}")
            return b**k
        return arith.number(self.func(n, k), f"weight w({n}, {k}) of discount {self.name}")

    def recursion(self, n: int, arith: Arithmetic):
        """``(a_n, c_n, d_n)`` of the recursion ``G_n = min [a_n l + c_n G_{n-1}(f)]``, ``V_n = G_n/d_n``.

        Raises
        ------
        ValueError
            For a custom (non-recursive) discount.
        """
        one = 1 if arith.exact else 1.0
        if self.kind == "linear":
            return (n if arith.exact else float(n)), one, (Fraction(n) if arith.exact else float(n))
        if self.kind == "undiscounted":
            return one, one, (Fraction(1) if arith.exact else 1.0)
        if self.kind == "exponential":
            b = arith.number(self.base, f"exponential discount base b={self.base!r}")
            return one, b, (Fraction(1) if arith.exact else 1.0)
        raise ValueError(f"discount {self.name} is not recursive")


#: The paper's linear discount ``beta_N(k) = (N - k)/N`` (eq. (beta)).
linear = Discount("linear", "linear")
#: No discount, ``w_n(k) = 1``: the standard economic MPC cost ``J_N^1``.
undiscounted = Discount("undiscounted", "undiscounted")


def exponential(b) -> Discount:
    """Exponential discount ``w_n(k) = b**k`` with ``b > 0``.

    In exact mode pass ``b`` as an int or ``Fraction`` (e.g. ``Fraction(9, 10)``).

    Raises
    ------
    ValueError, TypeError
        If ``b`` is not a real number ``> 0``.
    """
    check_number(b, f"exponential discount base b={b!r}")
    if not b > 0:
        raise ValueError(f"exponential discount base b={b!r}: expected b > 0")
    return Discount(f"exponential({b})", "exponential", base=b)


def weights(w: Callable[[int, int], object], name: str | None = None) -> Discount:
    """General time-varying discount from a callable ``w(n, k)``, ``0 <= k < n``.

    Each horizon needs its own backward pass. Example: undiscounted in the
    first half of the horizon and linear in the second,

    >>> from fractions import Fraction
    >>> half = weights(lambda n, k: 1 if 2 * k < n else Fraction(2 * (n - k), n), name="half-linear")
    """
    if not callable(w):
        raise TypeError(f"weights(w): expected a callable w(n, k), got {type(w).__name__}")
    return Discount(name or getattr(w, "__name__", "custom"), "custom", func=w)


def as_discount(spec) -> Discount:
    """Normalise ``"linear"``, ``"undiscounted"``, a :class:`Discount` or a callable.

    Raises
    ------
    ValueError
        For an unknown name.
    TypeError
        For anything else.
    """
    if isinstance(spec, Discount):
        return spec
    if isinstance(spec, str):
        named = {"linear": linear, "undiscounted": undiscounted}
        if spec not in named:
            raise ValueError(f"unknown discount {spec!r}: expected 'linear', 'undiscounted', exponential(b) or a callable w(n, k)")
        return named[spec]
    if callable(spec):
        return weights(spec)
    raise TypeError(f"discount {spec!r}: expected 'linear', 'undiscounted', a Discount or a callable w(n, k)")


def check_horizon(n, what: str = "horizon") -> int:
    """Return ``n`` if it is an int ``>= 1``, else raise (bools rejected)."""
    if isinstance(n, bool) or not isinstance(n, numbers.Integral):
        raise TypeError(f"{what}={n!r}: expected an int >= 1")
    if n < 1:
        raise ValueError(f"{what}={n!r}: expected an int >= 1")
    return int(n)
