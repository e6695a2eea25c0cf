"""Argument checks shared by every public function (private).

One home for the integer, choice and tolerance validators and for resolving
``l*`` from a number or an orbit, so that every function reports bad input in
the same words: the offending parameter, its value and what was expected.
"""

from __future__ import annotations

import math
import numbers

__all__ = ["check_int", "check_bool", "check_horizon", "check_count", "check_choice", "check_positive", "check_horizons",
           "resolve_l_star", "storage_values", "TIES"]

#: The values of every "first optimal choice or all of them" switch (``ties=``).
TIES = ("first", "all")


def check_int(value, what: str, lo: int | None = None, error=ValueError) -> int:
    """Return ``value`` as an int if it is an integer ``>= lo``; bools are refused.

    Raises ``TypeError`` for a non-integer (``error`` if it is not ``ValueError``)
    and ``error`` (default ``ValueError``) below ``lo``.
    """
    expected = "an int" if lo is None else f"an int >= {lo}"
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise (TypeError if error is ValueError else error)(f"{what}={value!r}: expected {expected}")
    if lo is not None and value < lo:
        raise error(f"{what}={value!r}: expected {expected}")
    return int(value)


def check_bool(value, what: str, allow_none: bool = False, error=ValueError):
    """``value`` if it is True or False (or None with ``allow_none``), else ``error``; ints are refused."""
    if value is None and allow_none:
        return value
    if not isinstance(value, bool):
        raise error(f"{what}={value!r}: expected True or False" + (" or None" if allow_none else ""))
    return value


def check_horizon(value, what: str = "horizon") -> int:
    """An int ``>= 1`` (a horizon, a period, a number of applied inputs)."""
    return check_int(value, what, 1)


def check_count(value, what: str) -> int:
    """An int ``>= 0`` (a number of steps, a time)."""
    return check_int(value, what, 0)


def check_choice(value, what: str, choices=TIES):
    """``value`` if it is one of ``choices``, else ``ValueError`` listing them."""
    if not isinstance(value, str) or value not in choices:
        listed = ", ".join(repr(c) for c in choices[:-1]) + f" or {choices[-1]!r}" if len(choices) > 1 else repr(choices[0])
        raise ValueError(f"{what}={value!r}: expected {listed}")
    return value


def check_positive(value, what: str):
    """A finite real number ``> 0`` (bools refused)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not value > 0 or not math.isfinite(value):
        raise ValueError(f"{what}={value!r}: expected a finite number > 0")
    return value


def check_horizons(horizons, solved: int, lo: int = 1, hi: int | None = None) -> list:
    """A non-empty list of horizons in ``lo..hi`` (default ``1..solved``); ``None`` gives the whole range."""
    hi = solved if hi is None else hi
    if horizons is None:
        if hi < lo:
            raise ValueError(f"this check needs horizons up to at least {lo + solved - hi}; "
                             f"the solution has horizon {solved}")
        return list(range(lo, hi + 1))
    out = []
    for n in horizons:
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < lo:
            raise ValueError(f"horizon {n!r} in horizons: expected an int >= {lo}")
        if n > hi:
            raise ValueError(f"horizon {n} in horizons exceeds the largest usable horizon {hi} of the solution "
                             f"(solved to horizon {solved})")
        out.append(int(n))
    if not out:
        raise ValueError("horizons is empty")
    return out


def resolve_l_star(arithmetic, l_star, orbit=None):
    """``(l*, p*)`` from a number, an object with ``.l_star`` and ``.period`` (an Orbit), or ``orbit``.

    ``l_star=None`` takes both from ``orbit`` (``ValueError`` if that is None
    too); a plain number gives ``p* = None``. ``l*`` is returned in the
    system's number mode (a float refused in exact mode).
    """
    source = orbit if l_star is None else l_star
    if source is None:
        raise ValueError("l* is unknown: pass l_star= (a number or an Orbit) or an orbit")
    period = None
    if hasattr(source, "l_star"):
        period = getattr(source, "period", None)
        source = source.l_star
    return arithmetic.output(arithmetic.number(source, f"l_star={source!r}")), (None if period is None else int(period))


def storage_values(system, storage):
    """``lambda`` per state index (an array of the system's dtype) from a dict ``{state: lambda}`` or an object
    with such a ``.storage`` (a ``StorageCertificate``, a planted example).

    Raises ``TypeError`` for anything else and ``ValueError`` naming a state without a value.
    """
    if storage is not None and not isinstance(storage, dict) and hasattr(storage, "storage"):
        storage = storage.storage
    if not isinstance(storage, dict):
        raise TypeError(f"storage: expected a dict {{state: lambda(state)}} or an object with .storage, "
                        f"got {type(storage).__name__}")
    arith = system.arithmetic
    vals = []
    for x in system.states:
        if x not in storage:
            raise ValueError(f"storage has no value for state {x!r}")
        vals.append(arith.number(storage[x], f"storage value lambda({x!r})"))
    return arith.array(vals)
