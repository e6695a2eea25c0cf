"""Results of MPC closed loops: :class:`ClosedLoop`, its :class:`LimitCycle`, :class:`SelectionBounds`, :class:`CostSwitch`."""

from __future__ import annotations

from dataclasses import dataclass, field

from .._performance import accumulated_cost, transient_performance
from ..arithmetic import Arithmetic
from ..discount import Discount
from ..dp import Solution
from ..system import FiniteSystem

__all__ = ["ClosedLoop", "CostSwitch", "LimitCycle", "SelectionBounds"]


@dataclass(frozen=True)
class LimitCycle:
    """One lap of the periodic part of a closed loop.

    Attributes
    ----------
    start : int
        Time at which the lap starts (the closed loop's ``transient_length``).
    states, inputs, costs : tuple
        ``period`` states, inputs and stage costs of the lap, from ``start`` on.
    positions : tuple of int
        CSR positions of the lap's transitions.
    """

    start: int
    states: tuple
    inputs: tuple
    costs: tuple
    positions: tuple

    @property
    def period(self) -> int:
        return len(self.states)


@dataclass(frozen=True)
class SelectionBounds:
    """Best and worst asymptotic average cost over every selection of optimal inputs.

    Attributes
    ----------
    best, worst : Fraction or float
        Least and largest ``J_inf^av`` that some selection among the optimal
        inputs (p-step MPC: optimal open-loop blocks) produces from ``x0``.
    best_cycle, worst_cycle : tuple
        States of a cycle attaining them (p-step MPC: the block start states).
    n_states : int
        Number of (block start) states reachable under some selection.
    """

    best: object
    worst: object
    best_cycle: tuple
    worst_cycle: tuple
    n_states: int


@dataclass(frozen=True)
class CostSwitch:
    """An online change of the stage cost at time ``time``.

    From ``time`` on the MPC uses, and the plant incurs, the costs of
    ``system`` (same states and transitions as the original, other costs). A
    p-step scheme drops the rest of its current block and starts new blocks at
    ``time``. ``solution`` may be an existing DP solution of ``system``.
    """

    time: int
    system: FiniteSystem
    solution: Solution | None = None


@dataclass(frozen=True)
class ClosedLoop:
    """An MPC closed loop and its exact asymptotic behaviour; see :func:`closed_loop`.

    Attributes
    ----------
    horizon, apply : int
        ``N`` and the number of inputs applied per solve (1, or ``p`` for p-step MPC).
    discount : Discount
        The discount of the MPC cost.
    states : tuple
        ``steps + 1`` closed-loop states ``x(0) = x0, ..., x(steps)``.
    inputs, costs : tuple
        ``steps`` applied inputs and stage costs ``l(x(t), u(t))``.
    positions : tuple of int
        CSR positions of the applied transitions.
    transient_length : int
        Least ``t0`` with ``(x(t), u(t))`` periodic for ``t >= t0`` (at least the switch time).
    period : int
        Least period of the limit cycle, in steps.
    cycle : LimitCycle
        One lap of the limit cycle, starting at ``transient_length``.
    average_cost : Fraction or float
        ``J_inf^av(x0, mu)``: the exact mean stage cost over the limit cycle.
    l_star : Fraction, float or None
        Reference ``l*`` for the transient performance (eq. (ellstar)).
    optimal_period : int or None
        ``p*`` of the reference orbit (None when ``l*`` was given as a number).
    selections : SelectionBounds or None
        With ``ties="all"``: best and worst ``J_inf^av`` over all selections.
    """

    horizon: int
    discount: Discount
    apply: int
    states: tuple
    inputs: tuple
    costs: tuple
    positions: tuple = field(repr=False)
    transient_length: int
    period: int
    cycle: LimitCycle
    average_cost: object
    l_star: object
    optimal_period: int | None
    selections: SelectionBounds | None
    _lead_costs: tuple = field(repr=False, compare=False)
    _arithmetic: Arithmetic = field(repr=False, compare=False)

    @property
    def steps(self) -> int:
        return len(self.inputs)

    @property
    def excess_average_cost(self):
        """``J_inf^av - l*`` (the quantity of Fig. 'aap')."""
        return self.average_cost - self._need_l_star()

    def _need_l_star(self):
        if self.l_star is None:
            raise ValueError("l* is unknown for this closed loop; pass l_star= to closed_loop")
        return self.l_star

    def accumulated_cost(self, T: int):
        """``J_T(x0, mu) = sum_{t<T} l(x(t), u(t))`` for any ``T >= 0`` (beyond ``steps`` too).

        Raises
        ------
        ValueError, TypeError
            If ``T`` is not an int ``>= 0``.
        """
        return accumulated_cost(self._arithmetic, self._lead_costs, self.transient_length, self.period, T)

    def transient_cost(self, T: int):
        """``J_T(x0, mu) - T l*`` (Example 'Harmonic oscillator', point (iii))."""
        return self.accumulated_cost(T) - T * self._need_l_star()

    def transient_performance(self, T0: int = 25, p: int | None = None):
        """``J^tr = (1/p) sum_{T=T0}^{T0+p-1} (J_T - T l*)``.

        Parameters
        ----------
        T0 : int
            First ``T`` (the paper: 25).
        p : int, optional
            Number of terms, default ``p*`` (the paper: 6, so ``T = 25..30``).

        Raises
        ------
        ValueError
            If ``l*`` is unknown, or ``p`` is not given and ``p*`` is unknown.
        """
        if p is None:
            if self.optimal_period is None:
                raise ValueError("p is unknown: pass p= or give closed_loop an Orbit as l_star")
            p = self.optimal_period
        return transient_performance(self._arithmetic, self.accumulated_cost, self._need_l_star(), T0, p)
