"""Asymptotic statements as per-horizon tables: candidate solution, average performance, practical stability.

Lemma 'Almost optimal candidate solution', Theorem 'Asymptotic average
performance' and Theorem 'Practical asymptotic stability' say that some
``delta(N)`` tends to 0 (``delta in L``). A finite computation tables the
empirical ``delta(N)`` per horizon (:class:`HorizonReport`) and reports the
horizon from which the tabled value is 0 (within the tie tolerance in float
mode) over the range.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._args import check_choice, check_horizons, check_positive, resolve_l_star
from ..arithmetic import isfinite
from ..discount import linear
from ..dissipativity import rotated_cost
from ..dp import Solution, solve
from ..mpc import closed_loop
from ..system import FiniteSystem
from ._common import (
    argmax,
    feedback_moves,
    pair_distance,
    require_solution,
    states_index,
)

__all__ = ["HorizonValue", "HorizonReport", "StabilityReport", "almost_optimal_candidate", "average_performance",
           "practical_stability"]


@dataclass(frozen=True)
class HorizonValue:
    """One horizon's worst case: ``value`` attained at ``state``."""

    horizon: int
    value: object
    state: object


@dataclass(frozen=True)
class HorizonReport:
    """An empirical ``delta(N)`` per horizon.

    Attributes
    ----------
    statement : str
    rows : tuple of HorizonValue
        Per horizon ``N``: the largest value over the states and a state attaining it.
    zero_from : int or None
        Least tabled ``N`` from which every tabled value is ``<= 0`` (float
        mode: within the tie tolerance; None if the last one is positive): the
        finite part of "``delta(N) -> 0``". Values that alternate with the
        parity of ``N`` (period ``p* > 1``) can make the last tabled horizon
        alone count; a ``zero_from`` equal to the last tabled horizon is weak
        evidence.

    ``report[N]`` is the value tabled for horizon ``N``.
    """

    statement: str
    rows: tuple
    zero_from: int | None

    @property
    def values(self) -> tuple:
        """The tabled values, in horizon order."""
        return tuple(r.value for r in self.rows)

    @property
    def horizons(self) -> tuple:
        return tuple(r.horizon for r in self.rows)

    def __getitem__(self, horizon):
        for r in self.rows:
            if r.horizon == horizon:
                return r.value
        raise KeyError(f"horizon {horizon} is not tabled (tabled: {self.horizons[0]}..{self.horizons[-1]})")


@dataclass(frozen=True)
class StabilityReport:
    """Theorem 'Practical asymptotic stability' evaluated; see :func:`practical_stability`.

    Attributes
    ----------
    delta_1 : HorizonReport
        Empirical ``delta_1(N) = max_x [V~_N(f(x, mu_N(x))) - V~_N(x) + l~(x, mu_N(x))]``
        (eq. (prac_lyap_decr2)).
    stable : tuple of bool
        Per horizon: every closed loop from the checked states ends on the
        orbit's transitions (distance ``<= eps``) and, from the orbit's states,
        never leaves them: practical asymptotic stability (Definition
        'Practical asymptotic stability') w.r.t. any ``eps(N) < 1`` on a plain
        system.
    stable_from : int or None
        Least tabled ``N`` from which every tabled horizon is stable.
    failures : tuple
        Per unstable horizon, a witness ``(N, x, reason)``.
    horizons : tuple of int
    eps : float
    """

    delta_1: HorizonReport
    stable: tuple
    stable_from: int | None
    failures: tuple
    horizons: tuple
    eps: float


def _holds_from(flags, horizons):
    """The least tabled horizon from which every flag is true (None if the last one is false)."""
    k = len(flags)
    while k > 0 and flags[k - 1]:
        k -= 1
    return horizons[k] if k < len(horizons) else None


def _report(statement, rows, arith) -> HorizonReport:
    zero = [bool(arith.is_le(r.value, 0)) for r in rows]
    return HorizonReport(statement, tuple(rows), _holds_from(zero, [r.horizon for r in rows]))


def _feasible_states(solution, horizons, states):
    """Indices of ``states``, by default of every state with a finite ``V_N`` for each of ``horizons``."""
    system = solution.system
    if states is not None:
        return states_index(system, states)
    feasible = np.ones(system.n_states, dtype=bool)
    for N in horizons:
        feasible &= isfinite(solution.values(N))
    return np.flatnonzero(feasible)


def almost_optimal_candidate(solution: Solution, l_star, *, horizons=None, states=None) -> HorizonReport:
    """Empirical ``delta`` of Lemma 'Almost optimal candidate solution', eq. (V_N_diff).

    Per horizon ``N``: ``delta(N) = max_x [V_{N+1}(x) - N/(N+1) V_N(x) - l*]``
    over ``states`` (default: every state with finite values). The lemma
    bounds this by ``delta(N+1)`` of its statement with ``delta in L``
    (``-> 0``); a finite computation gives the table and the horizon from which
    it is ``<= 0`` in the range, if any (typically it decays like ``1/N``
    without reaching 0 when the optimal orbit has ``p* > 1``).

    Parameters
    ----------
    solution : Solution
        Linear discount, horizon ``>= max(horizons) + 1``.
    l_star : number or Orbit
        ``l*``.
    horizons, states : optional
        Default ``1..solution.horizon - 1``; every state.

    Returns
    -------
    HorizonReport

    Examples
    --------
    >>> from fractions import Fraction
    >>> from finite_empc import solve
    >>> from finite_empc.models import motivating_example
    >>> r = almost_optimal_candidate(solve(motivating_example(), 7), Fraction(3, 4))
    >>> [str(v) for v in r.values]
    ['0', '1/4', '0', '3/20', '0', '3/28']
    """
    require_solution(solution)
    system = solution.system
    arith = system.arithmetic
    l_star, _ = resolve_l_star(arith, l_star)
    idx = states_index(system, states)
    rows = []
    for N in check_horizons(horizons, solution.horizon, hi=solution.horizon - 1):
        V, W = solution.values(N), solution.values(N + 1)
        sel = idx[isfinite(V[idx]) & isfinite(W[idx])]
        if len(sel) == 0:
            raise ValueError(f"no state has finite V_{N} and V_{N + 1}")
        d = W[sel] - arith.divide(N, N + 1) * V[sel] - l_star
        k = argmax(d)
        rows.append(HorizonValue(N, arith.output(d[k]), system.states[int(sel[k])]))
    return _report("Lemma 'Almost optimal candidate solution', eq. (V_N_diff): "
                   "max_x V_{N+1}(x) - N/(N+1) V_N(x) - l*", rows, arith)


def average_performance(solution: Solution, l_star, *, horizons=None, states=None,
                        ties: str = "first") -> HorizonReport:
    """Empirical ``delta(N)`` of Theorem 'Asymptotic average performance', eq. (performance).

    Per horizon ``N``: ``max_x J_inf^av(x, mu_N) - l*`` over ``states``
    (default: every state with a feasible problem for all horizons), with the
    exact asymptotic average cost of the closed loop from
    :func:`finite_empc.closed_loop` (its limit cycle). The theorem
    says ``<= delta(N) -> 0``; on a finite system the closed loop typically
    reaches ``Pi*`` for large ``N`` and the value is then exactly 0 -- reported
    as :attr:`HorizonReport.zero_from`. Works for any discount (compare
    LDE-MPC with undiscounted MPC).

    Parameters
    ----------
    solution : Solution
    l_star : number or Orbit
        ``l*``.
    horizons, states : optional
    ties : {"first", "all"}
        ``"all"``: the worst ``J_av`` over every selection of optimal inputs.

    Returns
    -------
    HorizonReport

    Examples
    --------
    >>> from fractions import Fraction
    >>> from finite_empc import solve
    >>> from finite_empc.models import motivating_example
    >>> s = motivating_example()
    >>> [str(v) for v in average_performance(solve(s, 6, "undiscounted"), Fraction(3, 4)).values]
    ['1/4', '0', '1/4', '0', '1/4', '0']
    >>> average_performance(solve(s, 6), Fraction(3, 4)).zero_from  # N = 1 ties at x = -1; first-listed waits
    2
    """
    require_solution(solution, linear_only=False)
    ties = check_choice(ties, "ties")
    system = solution.system
    arith = system.arithmetic
    l_star, _ = resolve_l_star(arith, l_star)
    hs = check_horizons(horizons, solution.horizon)
    idx = _feasible_states(solution, hs, states)
    if len(idx) == 0:
        raise ValueError("no state has a feasible problem for every horizon")
    rows = []
    for N in hs:
        best = None
        for i in idx:
            cl = closed_loop(system, system.states[i], horizon=N, steps=0, solution=solution, l_star=l_star,
                             ties=ties)
            J = cl.selections.worst if ties == "all" else cl.average_cost
            d = J - l_star
            if best is None or d > best[0]:
                best = (d, i)
        rows.append(HorizonValue(N, arith.output(best[0]), system.states[best[1]]))
    return _report("Theorem 'Asymptotic average performance', eq. (performance): max_x J_av(x, mu_N) - l*",
                   rows, arith)


def _rotated_system(system, rot):
    """The system with stage cost ``l~`` (same states, inputs, transitions and number mode)."""
    return FiniteSystem.from_arrays(system.tails.astype(np.intp), system.heads.astype(np.intp), rot,
                                    input=system.inputs, labels=system.states, exact=system.exact,
                                    atol=system.arithmetic.atol, rtol=system.arithmetic.rtol)


def practical_stability(solution: Solution, orbit, storage, *, horizons=None, states=None, l_star=None,
                        eps=0.5, ties: str = "first", distance=None) -> StabilityReport:
    """Theorem 'Practical asymptotic stability': empirical ``delta_1(N)`` and closed-loop stability.

    ``delta_1(N) = max_x [V~_N(y) - V~_N(x) + l~(x, mu_N(x))]``, ``y = f(x, mu_N(x))``,
    is the smallest ``delta_1`` for which the Lyapunov decrease (eq.
    (prac_lyap_decr2)) of the rotated value function ``V~_N`` (the optimal
    value of the horizon-``N`` problem with stage cost ``l~``, solved here on
    the rotated system) holds on ``states``. The theorem (for a minimal
    ``Pi*``) says ``delta_1 in L``; a finite computation gives the table.

    Stability itself, per horizon: every closed loop of ``mu_N`` from
    ``states`` ends in a limit cycle on the orbit (all its transitions within
    ``eps``), and from each state of ``Pi*_X`` the feedback moves along the
    orbit (within ``eps``). On a plain system (discrete distance) and
    ``eps < 1`` this is exactly practical asymptotic stability w.r.t. some
    ``eps(N) < 1`` (Definition 'Practical asymptotic stability': a state on
    the orbit has ``||x||_{Pi_X} = 0``, so its closed loop must stay on the
    orbit's transitions; every other state must reach them and stay).

    Parameters
    ----------
    solution : Solution
        Linear discount.
    orbit, storage, l_star
        ``Pi*``, ``lambda``, ``l*`` (see :mod:`finite_empc.theory`).
    horizons : optional
        Default ``1..solution.horizon``.
    states : iterable, optional
        The set ``S`` (e.g. :attr:`~finite_empc.theory.FeasibilityReport.members`);
        default every state with a feasible problem for every horizon.
    eps : float
    ties : {"first", "all"}
        ``delta_1`` at the first-listed feedback, or the worst over every
        optimal first input (the closed loops follow the first-listed rule).
    distance : array, optional

    Returns
    -------
    StabilityReport

    Examples
    --------
    >>> from fractions import Fraction
    >>> from finite_empc import solve
    >>> from finite_empc.models import motivating_example
    >>> from finite_empc.strategies import PlantedOrbit
    >>> s = motivating_example()
    >>> orbit = PlantedOrbit((0, 1), (1, 0), (2, 3), Fraction(3, 4), 2, True)
    >>> r = practical_stability(solve(s, 6), orbit, {-1: 0, 0: 0, 1: Fraction(-3, 4)})
    >>> r.stable_from, [str(v) for v in r.delta_1.values]
    (2, ['1/4', '0', '0', '0', '0', '0'])
    """
    require_solution(solution)
    ties = check_choice(ties, "ties")
    system = solution.system
    arith = system.arithmetic
    eps = check_positive(eps, "eps")
    l_star, _ = resolve_l_star(arith, l_star, orbit)
    rot = rotated_cost(system, l_star, storage)
    near = pair_distance(system, orbit, distance) <= eps
    hs = check_horizons(horizons, solution.horizon)
    rsol = solve(_rotated_system(system, rot), max(hs), linear())
    idx = _feasible_states(solution, hs, states)
    in_S = np.zeros(system.n_states, dtype=bool)
    in_S[idx] = True
    orbit_states = sorted({system.index(x) for x in orbit.states})
    rows, stable, failures = [], [], []
    for N in hs:
        Vt = rsol.values(N)
        pos = feedback_moves(solution, N, ties)
        pos = pos[in_S[system.tails[pos]]]
        if len(pos) == 0:
            raise ValueError(f"no state has a feasible problem of horizon {N}")
        d = Vt[system.heads[pos]] - Vt[system.tails[pos]] + rot[pos]
        k = argmax(d)
        rows.append(HorizonValue(N, arith.output(d[k]), system.states[int(system.tails[pos[k]])]))
        # stability on the finite system
        pol = solution.policy(N)
        reason = None
        for z in orbit_states:
            if pol[z] < 0 or not near[pol[z]]:
                reason = (N, system.states[z], "the feedback leaves the orbit from its state")
                break
        if reason is None:
            for i in idx:
                cl = closed_loop(system, system.states[i], horizon=N, steps=0, solution=solution, l_star=l_star)
                if not all(near[q] for q in cl.cycle.positions):
                    reason = (N, system.states[i], f"the closed loop ends in a cycle {cl.cycle.states} off the orbit")
                    break
        stable.append(reason is None)
        if reason is not None:
            failures.append(reason)
    d1 = _report("Theorem 'Practical asymptotic stability', eq. (prac_lyap_decr2): "
                 "max_x V~_N(f(x, mu_N(x))) - V~_N(x) + l~(x, mu_N(x))", rows, arith)
    return StabilityReport(delta_1=d1, stable=tuple(stable), stable_from=_holds_from(stable, hs),
                           failures=tuple(failures), horizons=tuple(hs), eps=eps)
