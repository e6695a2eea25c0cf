"""Discount functions: the weights ``w_n(k)`` of the horizon-``n`` cost.

The cost of an input sequence of length ``n`` is (eq. (costfct) with ``T = N = n``)

    J_n(x, u) = sum_{k=0}^{n-1} w_n(k) l(x_u(k, x), u(k)).

Available discounts:

* ``"linear"`` (:func:`linear`): ``w_n(k) = (n - k)/n``, the paper's
  ``beta_N`` (eq. (beta)).
* ``"undiscounted"`` (:func:`undiscounted`): ``w_n(k) = 1``.
* ``"exponential:b"`` (:func:`exponential` ``(b)``): ``w_n(k) = b**k`` with ``b > 0``.

Every family is a factory returning a :class:`Discount`; every public
function takes any of these forms and normalises it once
(:func:`as_discount`).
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

from dataclasses import dataclass, field
from fractions import Fraction
from typing import Callable

from .arithmetic import Arithmetic, check_number

__all__ = ["Discount", "linear", "undiscounted", "exponential", "weights", "as_discount"]


@dataclass(frozen=True)
class Discount:
    """A discount function ``w_n(k)``.

    Use :func:`linear`, :func:`undiscounted`, :func:`exponential` or
    :func:`weights` (or a string, see :func:`as_discount`) rather than this constructor.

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
            return arith.ratio(n - k, n)
        if self.kind == "undiscounted":
            return arith.one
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
        one = arith.one
        if self.kind == "linear":
            return n * one, one, arith.ratio(n)  # a_n = n: an int (exact) or a float
        if self.kind == "undiscounted":
            return one, one, arith.ratio(1)
        if self.kind == "exponential":
            b = arith.number(self.base, f"exponential discount base b={self.base!r}")
            return one, b, arith.ratio(1)
        raise ValueError(f"discount {self.name} is not recursive")


_LINEAR = Discount("linear", "linear")
_UNDISCOUNTED = Discount("undiscounted", "undiscounted")


def linear() -> Discount:
    """The paper's linear discount ``beta_N(k) = (N - k)/N`` (eq. (beta)).

    ``discount="linear"``, ``discount=linear`` and ``discount=linear()`` are
    the same.
    """
    return _LINEAR


def undiscounted() -> Discount:
    """No discount, ``w_N(k) = 1``: the standard economic MPC cost ``J_N^1``.

    ``discount="undiscounted"``, ``discount=undiscounted`` and
    ``discount=undiscounted()`` are the same.
    """
    return _UNDISCOUNTED


def exponential(b) -> Discount:
    """Exponential discount ``w_N(k) = b**k`` with ``b > 0``.

    In exact mode pass ``b`` as an int or ``Fraction`` (e.g. ``Fraction(9, 10)``);
    the string form is ``"exponential:9/10"``.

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
    """General time-varying discount from a callable ``w(N, k)``, ``0 <= k < N``.

    Each horizon needs its own backward pass. Example: undiscounted in the
    first half of the horizon and linear in the second,

    >>> from fractions import Fraction
    >>> half = weights(lambda n, k: 1 if 2 * k < n else Fraction(2 * (n - k), n), name="half-linear")
    """
    if not callable(w) or w in _FAMILIES.values():
        raise TypeError(f"weights(w): expected a callable w(N, k), got {w!r}")
    return Discount(name or getattr(w, "__name__", "custom"), "custom", func=w)


#: The named families: name -> factory. A family without parameters may be
#: given by its name or its factory; one with parameters as ``"name:args"``.
_FAMILIES = {"linear": linear, "undiscounted": undiscounted, "exponential": exponential}
_NEEDS = {"exponential": "a base b > 0, e.g. 'exponential:9/10' or exponential(Fraction(9, 10))"}
_FORMS = "'linear', 'undiscounted', 'exponential:B' (e.g. 'exponential:9/10'), a Discount or a callable w(N, k)"


def _parse_number(text: str, what: str):

    try:
        return int(text) if text.strip().lstrip("+-").isdigit() else Fraction(text.strip())
    except (ValueError, ZeroDivisionError):
        raise ValueError(f"{what}: {text!r} is not a number (an int, a fraction p/q or a decimal)") from None


def as_discount(spec) -> Discount:
    """Normalise a discount given in any of its forms, once, at the door of every public function.

    Forms: a :class:`Discount`; a name ``"linear"`` or ``"undiscounted"``; a
    family with its parameter as ``"exponential:9/10"`` (parameters are read
    exactly: ``"0.9"`` is ``Fraction(9, 10)``); a parameter-free factory
    (``linear``, ``undiscounted``); any other callable ``w(N, k)``
    (:func:`weights`).

    Raises
    ------
    ValueError
        For an unknown name, or a family given without its parameter (e.g.
        ``"exponential"``), naming what is missing.
    TypeError
        For anything else.

    Examples
    --------
    >>> as_discount("exponential:9/10")
    Discount(exponential(9/10))
    >>> as_discount("exponential")
    Traceback (most recent call last):
    ...
    ValueError: discount 'exponential' needs a base b > 0, e.g. 'exponential:9/10' or exponential(Fraction(9, 10))
    """
    if isinstance(spec, Discount):
        return spec
    if isinstance(spec, str):
        name, sep, args = spec.partition(":")
        name = name.strip()
        if name not in _FAMILIES:
            raise ValueError(f"unknown discount {spec!r}: expected {_FORMS}")
        if name in _NEEDS:
            if not sep or not args.strip():
                raise ValueError(f"discount {spec!r} needs {_NEEDS[name]}")
            return _FAMILIES[name](_parse_number(args, f"discount {spec!r}"))
        if sep:
            raise ValueError(f"discount {spec!r}: {name!r} takes no parameter")
        return _FAMILIES[name]()
    for name, factory in _FAMILIES.items():
        if spec is factory:
            if name in _NEEDS:
                raise ValueError(f"discount {name} needs {_NEEDS[name]}")
            return factory()
    if callable(spec):
        return weights(spec)
    raise TypeError(f"discount {spec!r}: expected {_FORMS}")
