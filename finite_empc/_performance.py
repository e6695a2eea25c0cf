"""Closed-loop performance measures, each formula's one home (private).

Used by finite closed loops (:class:`finite_empc.mpc.ClosedLoop`) and by
continuous ones (:mod:`finite_empc.continuous`):

* ``J_T(x0, mu) = sum_{t<T} l(x(t), u(t))`` of an *eventually periodic* cost
  sequence (transient ``lead[:t0]``, then ``lead[t0:t0+P]`` repeated), for any
  ``T`` (:func:`accumulated_cost`);
* the transient performance of Example 'Harmonic oscillator', point (iii),
  ``J^tr = (1/p) sum_{T=T0}^{T0+p-1} (J_T - T l*)`` (:func:`transient_performance`;
  the paper uses ``T0 = 25``, ``p = p* = 6``);
* ``J_inf^av``: the mean stage cost over the limit cycle (:func:`average_cost`).
"""

from __future__ import annotations

from ._args import check_count, check_horizon

__all__ = ["accumulated_cost", "average_cost", "transient_performance"]


def accumulated_cost(arithmetic, lead, t0: int, period: int, T: int):
    """``J_T``: the sum of the first ``T`` terms of ``lead`` continued with period ``period`` from ``t0``.

    ``lead`` holds at least ``t0 + period`` costs; for ``T <= len(lead)`` only
    ``lead`` is summed (a loop that is not known to be periodic passes
    ``period = 0`` and may then only ask for ``T <= len(lead)``).
    """
    T = check_count(T, "T")
    if T <= len(lead):
        return arithmetic.output(arithmetic.total(lead[:T]))
    if period <= 0:
        raise ValueError(f"T={T} exceeds the {len(lead)} simulated steps and the loop is not known to be periodic")
    q, r = divmod(T - t0, period)
    cycle = lead[t0:t0 + period]
    total = arithmetic.total(lead[:t0]) + q * arithmetic.total(cycle) + arithmetic.total(cycle[:r])
    return arithmetic.output(total)


def transient_performance(arithmetic, accumulated, l_star, T0: int = 25, p: int = 6):
    """``J^tr = (1/p) sum_{T=T0}^{T0+p-1} (J_T - T l*)`` with ``J_T = accumulated(T)``."""
    T0 = check_count(T0, "T0")
    p = check_horizon(p, "p")
    terms = [accumulated(T) - T * l_star for T in range(T0, T0 + p)]
    return arithmetic.output(arithmetic.divide(arithmetic.total(terms), p))


def average_cost(arithmetic, cycle_costs):
    """``J_inf^av``: the mean of one lap of limit-cycle stage costs."""
    return arithmetic.mean(cycle_costs)
