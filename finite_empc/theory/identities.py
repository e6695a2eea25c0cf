"""Exact identities: the rotated cost functional (eq. (rcf)) and the dynamic programming principle (eq. (dpp)).

Both are equalities the paper's proofs rest on; on a finite system they are
checked exactly (float mode: within the tie tolerance), the left and right
sides computed independently of each other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._args import check_choice, check_horizons, resolve_l_star, storage_values
from ..arithmetic import isfinite
from ..dissipativity import rotated_cost
from ..dp import Solution, cost, trajectory
from ..system import FiniteSystem
from ._common import argmax, feedback_moves, require_solution, weights

__all__ = ["IdentityReport", "rotated_cost_functional", "dynamic_programming_principle"]


@dataclass(frozen=True)
class IdentityReport:
    """An identity checked exactly (float mode: within the tie tolerance).

    Attributes
    ----------
    statement : str
    holds : bool
    lhs, rhs : number
        The two sides at the worst case (largest ``|lhs - rhs|``).
    difference : number
        ``lhs - rhs`` there.
    state, horizon
        Where.
    checked : int
        Number of cases checked.
    """

    statement: str
    holds: bool
    lhs: object
    rhs: object
    difference: object
    state: object
    horizon: int
    checked: int


def rotated_cost_functional(system: FiniteSystem, state, inputs, l_star, storage) -> IdentityReport:
    """Lemma 'Rotated cost functional', eq. (rcf), for one input sequence.

    ``J~_N(x, u) = J_N(x, u) - (N+1)/2 l* + lambda(x) - (1/N) sum_{k=1}^N lambda(x_u(k, x))``
    with ``x = state`` and ``N = len(inputs)``, both sides computed
    independently: the left from the rotated stage costs
    (:func:`finite_empc.dissipativity.rotated_cost`, eq. (rot_cost)) weighted
    by ``beta_N``, the right from :func:`finite_empc.dp.cost` and the trajectory.

    Parameters
    ----------
    system : FiniteSystem
    state : state label
        ``x``.
    inputs : sequence
        ``u(0), ..., u(N-1)``.
    l_star : number or Orbit
        ``l*``.
    storage : dict or object with ``.storage``
        ``lambda``.

    Returns
    -------
    IdentityReport

    Raises
    ------
    ValueError
        Empty or infeasible ``inputs``; unknown state; missing storage values.

    Examples
    --------
    >>> from fractions import Fraction
    >>> from finite_empc.models import motivating_example
    >>> r = rotated_cost_functional(motivating_example(), -1, [-1, 0, 1], Fraction(3, 4),
    ...                             {-1: 0, 0: 0, 1: Fraction(-3, 4)})
    >>> r.holds, r.lhs
    (True, Fraction(5, 12))
    """
    inputs = list(inputs)
    N = len(inputs)
    if N == 0:
        raise ValueError("inputs is empty: the rotated cost functional needs N >= 1 inputs")
    arith = system.arithmetic
    l_star, _ = resolve_l_star(arith, l_star)
    lam = storage_values(system, storage)
    states, _ = trajectory(system, state, inputs)
    rot = rotated_cost(system, l_star, storage)
    w = weights(arith, N)
    lhs = arith.total(w[k] * rot[system.position_of(states[k], u)] for k, u in enumerate(inputs))
    J = cost(system, state, inputs, "linear")
    tail = arith.total(lam[system.index(s)] for s in states[1:])
    rhs = J - arith.divide(N + 1, 2) * l_star + lam[system.index(state)] - arith.divide(tail, N)
    lhs, rhs = arith.output(lhs), arith.output(rhs)
    return IdentityReport(statement="Lemma 'Rotated cost functional', eq. (rcf)", holds=bool(arith.is_close(lhs, rhs)),
                          lhs=lhs, rhs=rhs, difference=lhs - rhs, state=state, horizon=N, checked=1)


def dynamic_programming_principle(solution: Solution, *, horizons=None, ties: str = "all") -> IdentityReport:
    """Lemma 'Dynamic programming principle', eq. (dpp), at every state and horizon.

    ``V_N(x) = l(x, mu_N(x)) + (N-1)/N V_{N-1}(f(x, mu_N(x)))`` (``V_0 = 0``)
    for the optimal first input ``mu_N(x)``, and no first input does better:
    ``V_N(x) <= l(x, u) + (N-1)/N V_{N-1}(f(x, u))`` for every feasible ``u``.
    Uses the reported value functions :meth:`~finite_empc.dp.Solution.values`
    (offset and renormalised tables recombined) and checks them against each
    other exactly; states with ``V_N = inf`` must have no finite candidate.

    Parameters
    ----------
    solution : Solution
        Linear discount.
    horizons : iterable of int, optional
        Default ``1..solution.horizon``.
    ties : {"first", "all"}
        Check equality at the first-listed optimal input only, or at every
        input the solution marks optimal.

    Returns
    -------
    IdentityReport
        Worst case: the largest ``|V_N(x) - candidate|`` over the checked
        optimal moves, or a move that beats ``V_N``.

    Examples
    --------
    >>> from finite_empc import solve
    >>> from finite_empc.models import motivating_example
    >>> dynamic_programming_principle(solve(motivating_example(), 10)).holds
    True
    """
    require_solution(solution)
    ties = check_choice(ties, "ties")
    system = solution.system
    arith = system.arithmetic
    deg = np.diff(system.indptr)
    holds, checked, worst = True, 0, None
    for N in check_horizons(horizons, solution.horizon):
        V = solution.values(N)
        prev = solution.values(N - 1) if N > 1 else arith.zeros(system.n_states)
        cand = system.costs + arith.divide(N - 1, N) * np.take(prev, system.heads)
        Vrep = np.repeat(V, deg)
        both = isfinite(Vrep) & isfinite(cand)
        opt = np.zeros(system.n_transitions, dtype=bool)
        opt[feedback_moves(solution, N, ties)] = True
        diff = np.empty(system.n_transitions, dtype=arith.dtype)
        diff[...] = math.inf
        diff[both] = Vrep[both] - cand[both]
        close = np.zeros(system.n_transitions, dtype=bool)
        close[both] = arith.is_close(Vrep[both], cand[both])
        le = np.zeros(system.n_transitions, dtype=bool)
        le[both] = arith.is_le(Vrep[both], cand[both])
        # an optimal move attains V_N; any other finite move must not beat it (V_N = inf: no finite move at all)
        ok = np.where(opt, both & close, ~isfinite(cand) | (both & (le | close)))
        holds &= bool(ok.all())
        checked += int(opt.sum())
        score = np.empty(system.n_transitions, dtype=object)
        score[:] = -1
        score[opt] = [abs(d) for d in diff[opt]]
        bad = ~ok & ~opt
        score[bad] = [abs(d) for d in diff[bad]]
        if system.n_transitions:
            p = argmax(score)
            if score[p] != -1 and (worst is None or score[p] > worst[0]):
                worst = (score[p], Vrep[p], cand[p], diff[p], system.states[system.tails[p]], N)
    if worst is None:
        raise ValueError("no feasible transition to check")
    _, lhs, rhs, diff, x, N = worst
    out = arith.output
    return IdentityReport(statement="Lemma 'Dynamic programming principle', eq. (dpp)", holds=bool(holds),
                          lhs=out(lhs), rhs=out(rhs), difference=diff if isinstance(diff, float) and math.isinf(diff)
                          else out(diff), state=x, horizon=N, checked=checked)
