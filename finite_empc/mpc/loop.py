"""MPC closed loops without terminal conditions: :func:`closed_loop` (eq. (mpc_cl))."""

from __future__ import annotations

from .._args import check_choice, check_count, check_horizon
from ..dp import Solution
from ..system import FiniteSystem
from ._feedback import (
    _as_switch,
    _Feedback,
    _Oracle,
    _resolve_solution,
    _run,
)
from .results import ClosedLoop

__all__ = ["closed_loop"]


def closed_loop(system: FiniteSystem, x0, *, horizon: int, discount=None, steps: int, apply: int = 1,
                ties: str = "first", solution: Solution | None = None, l_star=None,
                switch=None) -> ClosedLoop:
    """Simulate an MPC scheme without terminal conditions and find its limit cycle exactly.

    Parameters
    ----------
    system : FiniteSystem
    x0 : state label
        Initial state.
    horizon : int
        Prediction horizon ``N >= 1``.
    discount : {"linear", "undiscounted"}, Discount or callable, optional
        ``"linear"`` (LDE-MPC, ``mu_N^beta``) unless ``solution`` is given, whose
        discount is then used.
    steps : int
        Number of closed-loop steps to return (``>= 0``). The asymptotic
        results do not depend on it.
    apply : int
        Inputs applied per solve: 1 (``mu_N``), or ``p <= horizon`` for p-step
        MPC (Müller and Grüne's ``nu_N`` is ``discount="undiscounted", apply=p*``).
    ties : {"first", "all"}
        ``"first"``: the first-listed optimal input (always used for the
        trajectory). ``"all"``: in addition the best and worst ``J_inf^av`` of
        any selection of optimal inputs, in ``result.selections``.
    solution : Solution, optional
        A DP solution of ``system`` with horizon ``>= horizon`` (and ``discount``,
        if given) to reuse; otherwise :func:`~finite_empc.dp.solve` is called once.
    l_star : number or Orbit, optional
        ``l*`` for the transient performance; an Orbit also gives ``p*``.
        Default ``optimal_orbit(system, reachable_from=x0)`` (with a switch: of
        the new system from the state at the switch time).
    switch : (time, other_system[, other_solution]) or CostSwitch, optional
        From ``time`` on, the MPC and the plant use the costs of
        ``other_system`` (same states and transitions). A p-step scheme starts
        new blocks at ``time``. The limit cycle is that of the new loop.

    Returns
    -------
    ClosedLoop

    Raises
    ------
    ValueError
        Unknown ``x0``, ``apply > horizon``, a ``solution`` of another system,
        horizon or discount, an unknown ``ties``, a switch system with
        other transitions, and infeasibility: no feasible input sequence of
        length ``N`` from a state reached at some time (both named).
    TypeError
        For arguments of the wrong type.

    Examples
    --------
    The motivating example from ``x0 = -1``: LDE-MPC reaches the optimal orbit,
    undiscounted MPC with an odd horizon waits forever.

    >>> from finite_empc.models import motivating_example
    >>> s = motivating_example()
    >>> lde = closed_loop(s, -1, horizon=3, discount="linear", steps=5)
    >>> lde.states, lde.average_cost, lde.transient_length, lde.period
    ((-1, 0, 1, 0, 1, 0), Fraction(3, 4), 1, 2)
    >>> closed_loop(s, -1, horizon=3, discount="undiscounted", steps=3).states
    (-1, -1, -1, -1)
    >>> r = closed_loop(s, -1, horizon=1, steps=2, ties="all")
    >>> r.average_cost, r.selections.best, r.selections.worst
    (Fraction(1, 1), Fraction(3, 4), Fraction(1, 1))
    """
    if not isinstance(system, FiniteSystem):
        raise TypeError(f"system: expected a FiniteSystem, got {type(system).__name__}")
    N = check_horizon(horizon)
    steps = check_count(steps, "steps")
    p = check_horizon(apply, "apply")
    if p > N:
        raise ValueError(f"apply={p} exceeds horizon={N}: p-step MPC applies at most N inputs of an open loop")
    check_choice(ties, "ties")
    i0 = system.index(x0)
    sol = _resolve_solution(system, N, discount, solution)
    sw = None if switch is None else _as_switch(switch, system)
    fb = _Feedback(_Oracle(sol), N, p)
    return _run(system, i0, fb, steps, ties, l_star, sw, discount)
