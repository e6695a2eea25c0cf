"""The paper's lemmas and theorems, evaluated exactly on a finite system.

Each function evaluates one statement of Schwenkel et al. on a given system
and returns a small frozen report (does it hold, the worst case, the state and
horizon attaining it) instead of a bare bool. In exact mode every number is an
``int``/``Fraction`` and every comparison is exact; in float mode comparisons
use the system's tie tolerance (:mod:`finite_empc.arithmetic`).

=============================================  =====================================================
function                                        statement of the paper
=============================================  =====================================================
:func:`turnpike_count`                          ``Q_eps^beta(N, x)``, Definition 'Weak turnpike property'
:func:`weak_turnpike_bound`                     Lemma 'Bounded rotated cost => weak turnpikes'
:func:`strong_turnpike_constant`                ``max_N (N - Q)``, the classical turnpike (commented remark in Example 'Harmonic oscillator')
:func:`rotated_cost_functional`                 Lemma 'Rotated cost functional', eq. (rcf)
:func:`dynamic_programming_principle`           Lemma 'Dynamic programming principle', eq. (dpp)
:func:`uniform_bound`                           Lemma 'Uniform bound from reachability'
:func:`recursive_feasibility`                   Theorem 'Weak turnpike property', Corollary 'Recursive feasibility', eq. (Xpi)
:func:`almost_optimal_candidate`                Lemma 'Almost optimal candidate solution', eq. (V_N_diff)
:func:`average_performance`                     Theorem 'Asymptotic average performance', eq. (performance)
:func:`practical_stability`                     Theorem 'Practical asymptotic stability', eq. (prac_lyap_decr2)
=============================================  =====================================================

**Distance to the orbit.** ``||(x, u)||_Pi`` (Definition 'Optimal periodic
orbit') is, on a plain system, the discrete metric: 0 for the orbit's
transitions ``Pi(k)``, 1 for every other transition (so any ``eps < 1``
counts exactly the points on the orbit). On a gridded system
(``system.points`` not None) it is the Euclidean distance of
``(x, u)`` to the nearest ``Pi(k)``, from the state coordinates and, where the
system provides them (``system.input_values()``), the input coordinates; a
system without input coordinates uses the state part only. Every function
also takes ``distance=``, an array with ``||(x, u)||_Pi`` per CSR position.

**Orbit, storage, l*.** ``orbit`` is anything with ``.states`` and
``.inputs`` (an :class:`finite_empc.orbits.Orbit`, a
:class:`finite_empc.strategies.PlantedOrbit`); ``l*`` is ``orbit.l_star``
unless ``l_star=`` is given; ``storage`` is a dict ``{state: lambda}`` or an
object with such a ``.storage`` dict (the certificate of
:func:`finite_empc.dissipativity.storage_function`, a
:class:`~finite_empc.strategies.DissipativeExample`).

**Finite horizon ranges.** Statements "for all N >= N0" are checked for
``N0 <= N <= solution.horizon``; asymptotic statements (``delta in L``) are
reported as per-horizon tables, with the horizon from which the tabled value
is 0 within the range.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from .arithmetic import isfinite
from .discount import linear
from .dissipativity import local_controllability_steps, orbit_distance, orbit_positions
from .dp import Solution, cost, row_min, solve, trajectory
from .system import FiniteSystem

__all__ = [
    "TurnpikeCount",
    "WeakTurnpikeReport",
    "StrongTurnpikeReport",
    "IdentityReport",
    "UniformBoundReport",
    "FeasibilityReport",
    "HorizonValue",
    "HorizonReport",
    "StabilityReport",
    "turnpike_count",
    "weak_turnpike_bound",
    "strong_turnpike_constant",
    "rotated_cost_functional",
    "dynamic_programming_principle",
    "uniform_bound",
    "recursive_feasibility",
    "almost_optimal_candidate",
    "average_performance",
    "practical_stability",
    "orbit_pair_distance",
    "local_controllability_steps",
    "rotated_costs",
    "steps_to_orbit",
]


# ============================================================ reports
@dataclass(frozen=True)
class TurnpikeCount:
    """``Q_eps^beta(N, x)`` of Definition 'Weak turnpike property'; see :func:`turnpike_count`.

    Attributes
    ----------
    state, horizon, eps
        ``x``, ``N`` and ``eps``.
    count : int
        ``Q`` on the first-listed optimal open loop (the one of
        :meth:`~finite_empc.dp.Solution.open_loop`).
    worst_count : int
        Least ``Q`` over *all* optimal open loops of horizon ``N`` from ``x``.
    states, inputs : tuple
        The first-listed optimal open loop (``N + 1`` states, ``N`` inputs).
    worst_states, worst_inputs : tuple
        An optimal open loop attaining ``worst_count`` (the first-listed one among those).
    """

    state: object
    horizon: int
    eps: float
    count: int
    worst_count: int
    states: tuple
    inputs: tuple
    worst_states: tuple
    worst_inputs: tuple


@dataclass(frozen=True)
class WeakTurnpikeReport:
    """Lemma 'Bounded rotated cost => weak turnpikes' checked; see :func:`weak_turnpike_bound`.

    The claim per optimal open loop ``u`` of horizon ``N`` from ``x``, with
    ``C = J~_N(x, u)`` and ``Q = Q_eps(N, x)``:
    ``N - Q <= sqrt(2 N C / m)``, checked exactly as ``(N - Q)^2 m <= 2 N C``.

    Attributes
    ----------
    holds : bool
    eps : float
    margin : number
        ``m``: least rotated cost of a transition at distance ``> eps`` from
        the orbit (the value of ``alpha(eps)`` that a finite system allows;
        ``inf`` when there is none, and then ``N - Q = 0``).
    ties : str
        ``"first"`` (first-listed optimal open loops) or ``"all"`` (every optimal open loop).
    state, horizon : object, int
        Where the ratio ``(N - Q) / sqrt(2 N C / m)`` is largest.
    outside : int
        ``N - Q`` there.
    rotated_cost : number
        ``C`` there.
    bound : float
        ``sqrt(2 N C / m)`` there (``nan`` when ``m <= 0``, ``m = inf`` or ``C < 0``).
    ratio : float
        ``(N - Q) / bound`` there (``<= 1`` iff the bound holds; 0 when ``N = Q``).
    checked : int
        Number of (state, horizon[, Q]) cases checked.
    """

    holds: bool
    eps: float
    margin: object
    ties: str
    state: object
    horizon: int
    outside: int
    rotated_cost: object
    bound: float
    ratio: float
    checked: int


@dataclass(frozen=True)
class StrongTurnpikeReport:
    """``max_N max_x (N - Q_eps(N, x))`` over a horizon range; see :func:`strong_turnpike_constant`.

    Attributes
    ----------
    constant : int
        The largest ``N - Q`` seen.
    state, horizon
        Where it is attained (first such horizon, first such state).
    per_horizon : tuple of int
        ``max_x (N - Q_eps(N, x))`` for each horizon in ``horizons``.
    horizons : tuple of int
    last_increase : int
        The last horizon at which the running maximum increased (a constant
        bound is plausible when this is well inside the range; a finite
        computation cannot decide boundedness).
    eps : float
    ties : str
    """

    constant: int
    state: object
    horizon: int
    per_horizon: tuple
    horizons: tuple
    last_increase: int
    eps: float
    ties: str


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


@dataclass(frozen=True)
class UniformBoundReport:
    """Lemma 'Uniform bound from reachability' checked; see :func:`uniform_bound`.

    ``V_N(x) - (N+1)/2 l* + lambda(x) + bar_lambda <= C(M(x))`` with
    ``C(M) = M (l_max - l*) + 2 bar_lambda + (l* - l_min) p*`` (the cost shift of
    Remark 'wlog_ell_nn').

    Attributes
    ----------
    holds : bool
    slack : number
        Largest ``lhs - C(M(x))`` (``<= 0`` iff the bound holds).
    state, horizon
        Where.
    lhs, bound : number
        The two sides there.
    steps : dict
        ``M(x)``: least number of steps from ``x`` to a state of the orbit
        (``None`` where the orbit is unreachable; such states are not checked).
    l_star, l_min, l_max, bar_lambda : number
        ``l*`` (unshifted), ``min l``, ``max l``, ``max |lambda|``.
    shifted_mean_cost : number
        ``l* - l_min``, the ``l*`` of the shifted cost ``l - l_min >= 0``.
    checked : int
    """

    holds: bool
    slack: object
    state: object
    horizon: int
    lhs: object
    bound: object
    steps: dict
    l_star: object
    l_min: object
    l_max: object
    bar_lambda: object
    shifted_mean_cost: object
    checked: int


@dataclass(frozen=True)
class FeasibilityReport:
    """Theorem 'Weak turnpike property' / Corollary 'Recursive feasibility'; see :func:`recursive_feasibility`.

    Attributes
    ----------
    C : number
        The level of ``X_pi(C, N0)`` (eq. (Xpi)).
    C_M_prime : number
        ``C(M')``; the theorem needs ``C > C(M')``.
    premise : bool
        ``C > C(M')``.
    M_prime, M_second : int
        ``M'`` and ``M''`` used (``C_0 = C(M'' + M')`` is the default ``C``).
    horizons : tuple of int
        ``N0`` candidates ``1..N_max`` (``N_max = solution.horizon``).
    invariant : tuple of bool
        Per ``N0``: is ``X_pi(C, N0)`` (computed over ``N0..N_max``)
        positively invariant under ``mu_N^beta`` for every ``N`` in ``N0..N_max``?
    least_N0 : int or None
        The least such ``N0`` (None if none in the range).
    members : tuple
        ``X_pi(C, least_N0)`` (empty if ``least_N0`` is None).
    initial_contained : bool
        Whether the initial states ``X_0`` lie in ``X_pi(C, least_N0)`` (the Corollary).
    violation : tuple or None
        For ``N0 = least_N0 - 1`` (or ``N_max`` when none is invariant): a
        witness ``(x, N, f(x, mu_N(x)))`` leaving the set.
    ties : str
        ``"first"`` (the first-listed feedback) or ``"all"`` (every optimal first input).
    """

    C: object
    C_M_prime: object
    premise: bool
    M_prime: int
    M_second: int
    horizons: tuple
    invariant: tuple
    least_N0: int | None
    members: tuple
    initial_contained: bool
    violation: tuple | None
    ties: str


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
        Least tabled ``N`` from which every tabled value is ``<= 0`` (None if
        the last one is positive): the finite part of "``delta(N) -> 0``".
        Values that alternate with the parity of ``N`` (period ``p* > 1``) can
        make the last tabled horizon alone count; a ``zero_from`` equal to
        the last tabled horizon is weak evidence.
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

    def __getitem__(self, N):
        for r in self.rows:
            if r.horizon == N:
                return r.value
        raise KeyError(f"horizon {N} is not tabled (tabled: {self.horizons[0]}..{self.horizons[-1]})")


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


# ============================================================ helpers
def _require_solution(solution, linear_only=True, what="solution"):
    if not isinstance(solution, Solution):
        raise TypeError(f"{what}: expected a finite_empc.dp.Solution, got {type(solution).__name__}")
    if linear_only and solution.discount != linear():
        raise ValueError(f"{what} uses discount {solution.discount.name}; this statement is about the "
                         "linear discount beta_N (solve(system, N, 'linear'))")
    return solution


def _horizons(solution, horizons, lo=1, hi=None):
    hi = solution.horizon if hi is None else hi
    if horizons is None:
        if hi < lo:
            raise ValueError(f"this check needs horizons up to at least {lo + solution.horizon - hi}; "
                             f"the solution has horizon {solution.horizon}")
        return list(range(lo, hi + 1))
    out = []
    for n in horizons:
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < lo:
            raise ValueError(f"horizon {n!r} in horizons: expected an int >= {lo}")
        if n > hi:
            raise ValueError(f"horizon {n} in horizons exceeds the largest usable horizon {hi} of the solution "
                             f"(solved to N={solution.horizon})")
        out.append(int(n))
    if not out:
        raise ValueError("horizons is empty")
    return out


def orbit_pair_distance(system: FiniteSystem, orbit) -> np.ndarray:
    """``||(x, u)||_Pi`` per CSR position (Definition 'Optimal periodic orbit').

    :func:`finite_empc.dissipativity.orbit_distance` (``inputs="auto"``), for
    an :class:`~finite_empc.orbits.Orbit` or any orbit object (e.g. a planted
    one): plain systems use the discrete metric (0 on the orbit's
    transitions, 1 elsewhere), gridded systems the Euclidean distance of the
    state coordinates and, where every input label is a number (or a tuple of
    numbers), of the input labels, to the nearest ``Pi(k)``.

    Examples
    --------
    >>> from finite_empc.models import motivating_example
    >>> from finite_empc.strategies import PlantedOrbit
    >>> s = motivating_example()
    >>> orbit_pair_distance(s, PlantedOrbit((0, 1), (1, 0), (2, 3), 0, 2, True)).tolist()
    [1.0, 1.0, 0.0, 0.0]
    """
    return orbit_distance(system, orbit)


def _distance(system, orbit, distance):
    if distance is None:
        return orbit_pair_distance(system, orbit)
    d = np.asarray(distance, dtype=float)
    if d.shape != (system.n_transitions,):
        raise ValueError(f"distance must have one entry per transition, shape ({system.n_transitions},), got {d.shape}")
    return d


def _check_eps(eps):
    if isinstance(eps, bool) or not isinstance(eps, numbers.Real) or not eps > 0 or not math.isfinite(eps):
        raise ValueError(f"eps={eps!r}: expected a finite number > 0")
    return eps


def _resolve_l_star(system, orbit, l_star):
    if l_star is None:
        l_star = getattr(orbit, "l_star", None)
        if l_star is None:
            raise ValueError("l* is unknown: pass l_star= or an orbit with .l_star")
    return system.arithmetic.number(l_star, f"l_star={l_star!r}")


def _l_star(system, l_star):
    """``l*`` from a number or an object with ``.l_star`` (an Orbit)."""
    if hasattr(l_star, "l_star"):
        l_star = l_star.l_star
    return system.arithmetic.number(l_star, f"l_star={l_star!r}")


def _storage(system, storage) -> np.ndarray:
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


def rotated_costs(system: FiniteSystem, l_star, storage) -> np.ndarray:
    """``l~(x, u) = l(x, u) - l* + lambda(x) - lambda(f(x, u))`` per CSR position (eq. (rot_cost)).

    Parameters
    ----------
    system : FiniteSystem
    l_star : number
        ``l*``.
    storage : dict or object with ``.storage``
        ``lambda`` per state.

    Returns
    -------
    ndarray
        Object array (exact) or float64, one entry per CSR position.

    Raises
    ------
    ValueError, TypeError
        A state without a storage value; a float in exact mode.

    Examples
    --------
    >>> from fractions import Fraction
    >>> from finite_empc.models import motivating_example
    >>> s = motivating_example()
    >>> [str(v) for v in rotated_costs(s, Fraction(3, 4), {-1: 0, 0: 0, 1: Fraction(-3, 4)})]
    ['1/4', '1/4', '0', '0']
    """
    arith = system.arithmetic
    l_star = arith.number(l_star, f"l_star={l_star!r}")
    lam = _storage(system, storage)
    return system.costs - l_star + np.take(lam, system.tails) - np.take(lam, system.heads)


def steps_to_orbit(system: FiniteSystem, orbit) -> np.ndarray:
    """Least number of steps from each state to a state of the orbit (``-1``: unreachable).

    ``M(x)`` of Lemma 'Uniform bound from reachability' (reachable in ``M``
    steps implies reachable in exactly ``M' >= M`` steps by following the
    orbit). A backward breadth-first search, vectorised over frontiers.

    Parameters
    ----------
    system : FiniteSystem
    orbit : Orbit or PlantedOrbit

    Returns
    -------
    ndarray of int, shape (n_states,)

    Examples
    --------
    >>> from finite_empc.models import motivating_example
    >>> from finite_empc.strategies import PlantedOrbit
    >>> steps_to_orbit(motivating_example(), PlantedOrbit((0, 1), (1, 0), (2, 3), 0, 2, True)).tolist()
    [1, 0, 0]
    """
    pos = orbit_positions(system, orbit)
    steps = np.full(system.n_states, -1, dtype=np.intp)
    targets = np.unique(system.tails[list(pos)])
    steps[targets] = 0
    reached = steps >= 0
    k = 0
    while True:
        k += 1
        hit = reached[system.heads] & ~reached[system.tails]
        new = np.unique(system.tails[hit])
        if len(new) == 0:
            return steps
        steps[new] = k
        reached[new] = True


def _first_paths(solution, n):
    """Per step k, per state: CSR position of the first-listed optimal open loop (-1 if infeasible)."""
    system = solution.system
    cur = np.arange(system.n_states)
    ok = np.ones(system.n_states, dtype=bool)
    out = np.empty((n, system.n_states), dtype=np.intp)
    for k in range(n):
        pol = solution.policy(n, k)
        p = np.where(ok, pol[cur], -1)
        ok &= p >= 0
        p[~ok] = -1
        out[k] = p
        cur = np.where(ok, system.heads[np.maximum(p, 0)], cur)
    return out, ok


def _min_near_dp(solution, n, near):
    """Least number of near points over all optimal open loops, per state; tables per step."""
    system = solution.system
    big = n + 1
    best = np.zeros(system.n_states, dtype=np.intp)
    tables, masks = [best], []
    for k in range(n - 1, -1, -1):
        mask = solution.optimal_mask(n, k)
        cand = near.astype(np.intp) + best[system.heads]
        cand[~mask] = big
        best = np.minimum(row_min(system, cand, big), big)
        tables.append(best)
        masks.append(mask)
    return tables[::-1], masks[::-1]


def _weights(arith, n):
    return [linear().weight(n, k, arith) for k in range(n)]


def _states_index(system, states):
    if states is None:
        return np.arange(system.n_states)
    return np.asarray([system.index(x) for x in states], dtype=np.intp)


# ============================================================ turnpikes
def turnpike_count(solution: Solution, orbit, x, n: int, eps, *, distance=None) -> TurnpikeCount:
    """``Q_eps^beta(N, x)``: how many points of the optimal open loop lie within ``eps`` of the orbit.

    Definition 'Weak turnpike property': ``Q = #{k in 0..N-1 : ||(x_u(k, x), u(k))||_Pi <= eps}``
    for the optimal input sequence ``u = u_{N,x}``. The count is given for the
    first-listed optimal open loop (:meth:`~finite_empc.dp.Solution.open_loop`)
    and, as ``worst_count``, the least count over every optimal open loop (a
    dynamic program over the optimal moves of every step). Works for any
    discount of the solution.

    Parameters
    ----------
    solution : Solution
    orbit : Orbit or PlantedOrbit
        ``Pi*``.
    x : state label
    n : int
        Horizon ``N <= solution.horizon``.
    eps : float
        ``eps > 0``; on a plain system any ``eps < 1`` counts the points on the orbit.
    distance : array, optional
        ``||(x, u)||_Pi`` per CSR position (default :func:`orbit_pair_distance`).

    Returns
    -------
    TurnpikeCount

    Raises
    ------
    ValueError
        Unknown state, horizon out of range, ``eps <= 0``, an orbit that is not
        an orbit of the system, or an infeasible problem at ``x``.

    Examples
    --------
    >>> from finite_empc import solve
    >>> from finite_empc.models import motivating_example
    >>> from finite_empc.strategies import PlantedOrbit
    >>> s = motivating_example()
    >>> orbit = PlantedOrbit((0, 1), (1, 0), (2, 3), 0, 2, True)
    >>> r = turnpike_count(solve(s, 5, "undiscounted"), orbit, -1, 5, 0.5)
    >>> r.count, r.states
    (3, (-1, -1, 0, 1, 0, 1))
    """
    _require_solution(solution, linear_only=False)
    system = solution.system
    eps = _check_eps(eps)
    n = solution._check_n(n)
    i = system.index(x)
    near = _distance(system, orbit, distance) <= eps
    states, inputs = solution.open_loop(x, n)
    paths, ok = _first_paths(solution, n)
    count = int(near[paths[:, i]].sum())
    tables, masks = _min_near_dp(solution, n, near)
    # reconstruct the first-listed open loop attaining the least count
    cur, ws, wi = i, [system.states[i]], []
    for k in range(n):
        lo, hi = system.indptr[cur], system.indptr[cur + 1]
        target = tables[k][cur]
        for p in range(lo, hi):
            if masks[k][p] and int(near[p]) + tables[k + 1][system.heads[p]] == target:
                break
        wi.append(system.inputs[p])
        cur = int(system.heads[p])
        ws.append(system.states[cur])
    return TurnpikeCount(state=x, horizon=n, eps=eps, count=count, worst_count=int(tables[0][i]),
                         states=states, inputs=inputs, worst_states=tuple(ws), worst_inputs=tuple(wi))


def _margin(system, rot, dist, eps):
    far = dist > eps
    if not far.any():
        return math.inf
    return system.arithmetic.output(rot[far].min())


def weak_turnpike_bound(solution: Solution, orbit, storage, eps, *, horizons=None, states=None, l_star=None,
                        ties: str = "first", distance=None) -> WeakTurnpikeReport:
    """Check Lemma 'Bounded rotated cost => weak turnpikes' on every optimal open loop.

    For each horizon ``N`` and state ``x`` (and each optimal open loop ``u``):
    with ``C = J~_N^beta(x, u)`` (the rotated cost of the sequence itself,
    eq. (rot_cost) weighted by ``beta_N``) and ``m`` the least rotated cost at
    distance ``> eps`` from the orbit, the lemma's proof gives
    ``(N - Q)^2 m / (2N) <= C``, i.e. ``N - Q <= sqrt(2 N C / m)``. Checked
    exactly as ``(N - Q)^2 m <= 2 N C``.

    Parameters
    ----------
    solution : Solution
        Linear discount.
    orbit, storage, l_star
        ``Pi*``, ``lambda``, ``l*`` (module docstring).
    eps : float
    horizons : iterable of int, optional
        Default ``1..solution.horizon``.
    states : iterable, optional
        Default: every state with a feasible problem.
    ties : {"first", "all"}
        ``"first"``: the first-listed optimal open loop; ``"all"``: every
        optimal open loop, via a dynamic program that keeps, per state, step
        and number of near points, the least rotated tail cost (``O(N^2 E)``
        per horizon).
    distance : array, optional

    Returns
    -------
    WeakTurnpikeReport

    Examples
    --------
    >>> from fractions import Fraction
    >>> from finite_empc import solve
    >>> from finite_empc.models import motivating_example
    >>> from finite_empc.strategies import PlantedOrbit
    >>> s = motivating_example()
    >>> orbit = PlantedOrbit((0, 1), (1, 0), (2, 3), Fraction(3, 4), 2, True)
    >>> r = weak_turnpike_bound(solve(s, 12), orbit, {-1: 0, 0: 0, 1: Fraction(-3, 4)}, 0.5)
    >>> r.holds, r.margin, r.outside
    (True, Fraction(1, 4), 1)
    """
    _require_solution(solution)
    if ties not in ("first", "all"):
        raise ValueError(f"ties={ties!r}: expected 'first' or 'all'")
    system = solution.system
    arith = system.arithmetic
    eps = _check_eps(eps)
    l_star = _resolve_l_star(system, orbit, l_star)
    rot = rotated_costs(system, l_star, storage)
    dist = _distance(system, orbit, distance)
    near = dist <= eps
    m = _margin(system, rot, dist, eps)
    idx = _states_index(system, states)
    worst = None  # (ratio, state index, N, outside, C)
    holds, checked = True, 0
    usable = m != math.inf and m > 0
    for n in _horizons(solution, horizons):
        w = _weights(arith, n)
        if ties == "first":
            paths, ok = _first_paths(solution, n)
            Q = near[paths].sum(axis=0)
            C = arith.zeros(system.n_states)
            for k in range(n):
                C = C + w[k] * rot[paths[k]]
            sel = idx[ok[idx]]
            cs_state, cs_out, cs_C = sel, (n - Q[sel]).astype(np.intp), C[sel]
        else:
            T = _pareto_dp(solution, n, near, rot, w)[idx]  # (len(idx), n + 1)
            fin = isfinite(T.ravel()).reshape(T.shape)
            rows, qs = np.nonzero(fin)
            cs_state, cs_out, cs_C = idx[rows], (n - qs).astype(np.intp), T[rows, qs]
        if len(cs_state) == 0:
            continue
        checked += len(cs_state)
        inside = cs_out == 0
        if usable:
            lhs = (cs_out * cs_out).astype(object if arith.exact else float) * m
            ok = inside | arith.is_le(lhs, 2 * n * cs_C)
            Cf = np.asarray(cs_C, dtype=float)
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(inside, 0.0, np.where(Cf > 0, cs_out / np.sqrt(2 * n * np.maximum(Cf, 0) / float(m)),
                                                       np.inf))
        else:  # no margin: the lemma's premise fails; only N = Q passes
            ok = inside
            ratio = np.where(inside, 0.0, np.inf)
        holds &= bool(ok.all())
        k = int(np.argmax(ratio))
        if worst is None or ratio[k] > worst[0]:
            worst = (float(ratio[k]), int(cs_state[k]), n, int(cs_out[k]), cs_C[k])
    if worst is None:
        raise ValueError("no feasible (state, horizon) to check")
    ratio, i, n, out, c = worst
    bound = math.sqrt(2 * n * float(c) / float(m)) if (m != math.inf and m > 0 and c >= 0) else math.nan
    return WeakTurnpikeReport(holds=bool(holds), eps=eps, margin=m, ties=ties,
                              state=system.states[i], horizon=n, outside=out, rotated_cost=arith.output(c),
                              bound=bound, ratio=ratio, checked=checked)


def _pareto_dp(solution, n, near, rot, w):
    """Least rotated cost ``J~`` over optimal open loops, per state and number ``q`` of near points.

    Returns an array of shape ``(n_states, n + 1)`` (``inf`` where no optimal
    open loop has exactly ``q`` near points).
    """
    system = solution.system
    arith = system.arithmetic
    S, E = system.n_states, system.n_transitions
    T = np.empty((S, n + 1), dtype=arith.dtype)
    T[...] = math.inf
    T[:, 0] = arith.zeros(S)
    inf_col = np.empty((E, 1), dtype=arith.dtype)
    inf_col[...] = math.inf
    for k in range(n - 1, -1, -1):
        mask = solution.optimal_mask(n, k)
        nxt = T[system.heads]
        shifted = np.hstack([inf_col, nxt[:, :-1]])
        cand = np.where(near[:, None], shifted, nxt) + (w[k] * rot)[:, None]
        cand[~mask] = math.inf
        T = row_min(system, cand, math.inf)
    return T


def strong_turnpike_constant(solution: Solution, orbit, eps, *, horizons=None, states=None,
                             ties: str = "first", distance=None) -> StrongTurnpikeReport:
    """The classical turnpike constant ``max_N max_x (N - Q_eps(N, x))`` over a horizon range.

    The commented remark after Example 'Harmonic oscillator' observes that in
    the paper's examples ``N - Q`` stays bounded (the strong turnpike), not only
    ``O(sqrt N)`` (Definition 'Weak turnpike property'). A finite horizon
    range cannot decide boundedness; :attr:`StrongTurnpikeReport.last_increase`
    and ``per_horizon`` show the trend. Works for any discount.

    Parameters
    ----------
    solution : Solution
    orbit : Orbit or PlantedOrbit
    eps : float
    horizons, states : optional
        Default: all horizons of the solution; the states that reach the
        orbit (others have ``N - Q = N``) and have a feasible problem.
    ties : {"first", "all"}
        Count on the first-listed optimal open loop, or the worst over all of them.
    distance : array, optional

    Returns
    -------
    StrongTurnpikeReport

    Examples
    --------
    >>> from finite_empc import solve
    >>> from finite_empc.models import motivating_example
    >>> from finite_empc.strategies import PlantedOrbit
    >>> s = motivating_example()
    >>> orbit = PlantedOrbit((0, 1), (1, 0), (2, 3), 0, 2, True)
    >>> strong_turnpike_constant(solve(s, 9, "undiscounted"), orbit, 0.5).per_horizon
    (1, 1, 2, 1, 2, 1, 2, 1, 2)
    """
    _require_solution(solution, linear_only=False)
    if ties not in ("first", "all"):
        raise ValueError(f"ties={ties!r}: expected 'first' or 'all'")
    system = solution.system
    eps = _check_eps(eps)
    near = _distance(system, orbit, distance) <= eps
    if states is None:  # states that cannot reach the orbit have N - Q = N trivially
        idx = np.flatnonzero(steps_to_orbit(system, orbit) >= 0)
    else:
        idx = _states_index(system, states)
    hs = _horizons(solution, horizons)
    per, best = [], None
    last_increase = hs[0]
    for n in hs:
        if ties == "first":
            paths, ok = _first_paths(solution, n)
            out = n - near[paths].sum(axis=0)
        else:
            tables, _ = _min_near_dp(solution, n, near)
            ok = tables[0] <= n
            out = n - tables[0]
        sel = [i for i in idx if ok[i]]
        if not sel:
            per.append(0)
            continue
        j = max(sel, key=lambda i: (out[i], -i))
        v = int(out[j])
        per.append(v)
        if best is None or v > best[0]:
            if best is not None:
                last_increase = n
            best = (v, j, n)
    if best is None:
        raise ValueError("no feasible (state, horizon) to check")
    return StrongTurnpikeReport(constant=best[0], state=system.states[best[1]], horizon=best[2],
                                per_horizon=tuple(per), horizons=tuple(hs), last_increase=last_increase,
                                eps=eps, ties=ties)


# ============================================================ identities
def _argmax(values) -> int:
    """Index of the first largest entry (object arrays of Fraction/inf too)."""
    best = 0
    for k in range(1, len(values)):
        if values[k] > values[best]:
            best = k
    return best if len(values) else -1


def rotated_cost_functional(system: FiniteSystem, x, inputs, l_star, storage) -> IdentityReport:
    """Lemma 'Rotated cost functional', eq. (rcf), for one input sequence.

    ``J~_N(x, u) = J_N(x, u) - (N+1)/2 l* + lambda(x) - (1/N) sum_{k=1}^N lambda(x_u(k, x))``
    with ``N = len(inputs)``, both sides computed independently: the left from
    the rotated stage costs (eq. (rot_cost)) weighted by ``beta_N``, the right
    from :func:`finite_empc.dp.cost` and the trajectory.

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
    l_star = arith.number(l_star, f"l_star={l_star!r}")
    lam = _storage(system, storage)
    states, _ = trajectory(system, x, inputs)
    rot = rotated_costs(system, l_star, storage)
    lhs = arith.zeros(1)[0]
    for k, u in enumerate(inputs):
        lhs = lhs + linear().weight(N, k, arith) * rot[system.position_of(states[k], u)]
    J = cost(system, x, inputs, "linear")
    half = Fraction(N + 1, 2) if arith.exact else (N + 1) / 2
    tail = sum((lam[system.index(s)] for s in states[1:]), arith.zeros(1)[0])
    rhs = J - half * l_star + lam[system.index(x)] - tail / N
    lhs, rhs = arith.output(lhs), arith.output(rhs)
    return IdentityReport(statement="Lemma 'Rotated cost functional', eq. (rcf)", holds=bool(arith.is_close(lhs, rhs)),
                          lhs=lhs, rhs=rhs, difference=lhs - rhs, state=x, horizon=N, checked=1)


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
    _require_solution(solution)
    if ties not in ("first", "all"):
        raise ValueError(f"ties={ties!r}: expected 'first' or 'all'")
    system = solution.system
    arith = system.arithmetic
    deg = np.diff(system.indptr)
    holds, checked, worst = True, 0, None
    for N in _horizons(solution, horizons):
        V = solution.values(N)
        prev = solution.values(N - 1) if N > 1 else arith.zeros(system.n_states)
        c = Fraction(N - 1, N) if arith.exact else (N - 1) / N
        cand = system.costs + c * np.take(prev, system.heads)
        Vrep = np.repeat(V, deg)
        both = isfinite(Vrep) & isfinite(cand)
        if ties == "all":
            opt = solution.optimal_mask(N)
        else:
            pol = solution.policy(N)
            opt = np.zeros(system.n_transitions, dtype=bool)
            opt[pol[pol >= 0]] = True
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
            p = _argmax(score)
            if score[p] != -1 and (worst is None or score[p] > worst[0]):
                worst = (score[p], Vrep[p], cand[p], diff[p], system.states[system.tails[p]], N)
    if worst is None:
        raise ValueError("no feasible transition to check")
    _, lhs, rhs, diff, x, N = worst
    out = arith.output
    return IdentityReport(statement="Lemma 'Dynamic programming principle', eq. (dpp)", holds=bool(holds),
                          lhs=out(lhs), rhs=out(rhs), difference=diff if isinstance(diff, float) and math.isinf(diff)
                          else out(diff), state=x, horizon=N, checked=checked)


# ============================================================ bounds
def _bar_lambda(lam):
    return max(abs(v) for v in lam)


def _shift_data(system):
    """``(l_min, l_max)`` over all transitions (Remark 'wlog_ell_nn', Lemma 'Uniform bound from reachability')."""
    return system.costs.min(), system.costs.max()


def uniform_bound(solution: Solution, orbit, storage, *, horizons=None, l_star=None) -> UniformBoundReport:
    """Lemma 'Uniform bound from reachability' at every state that reaches the orbit.

    ``V_N(x) - (N+1)/2 l* + lambda(x) + bar_lambda <= C(M)`` for all ``N``,
    where ``M = M(x)`` is the least number of steps from ``x`` to a state of
    ``Pi*`` and ``C(M) = M (l_max - l*) + 2 bar_lambda + l* p*``.

    **Cost shift (Remark 'wlog_ell_nn').** The lemma's proof assumes
    ``l >= 0``; the remark justifies it by replacing ``l`` with
    ``l - l_min`` (``l_min = min l``, over all transitions), which leaves the
    minimisers, ``lambda`` and the rotated cost unchanged. Done that way here:
    ``V_N``, ``l*`` and ``l_max`` all shift, the left-hand side and
    ``l_max - l*`` are unchanged, and only the last term of ``C(M)`` becomes
    ``(l* - l_min) p*``. ``bar_lambda = max_x |lambda(x)|`` of the given
    storage (not re-centred).

    Returns
    -------
    UniformBoundReport

    Examples
    --------
    >>> from fractions import Fraction
    >>> from finite_empc import solve
    >>> from finite_empc.models import motivating_example
    >>> from finite_empc.strategies import PlantedOrbit
    >>> s = motivating_example()
    >>> orbit = PlantedOrbit((0, 1), (1, 0), (2, 3), Fraction(3, 4), 2, True)
    >>> r = uniform_bound(solve(s, 20), orbit, {-1: 0, 0: 0, 1: Fraction(-3, 4)})
    >>> r.holds, r.steps[-1], r.shifted_mean_cost
    (True, 1, Fraction(3, 4))
    """
    _require_solution(solution)
    system = solution.system
    arith = system.arithmetic
    l_star = _resolve_l_star(system, orbit, l_star)
    lam = _storage(system, storage)
    p_star = len(orbit.states)
    M = steps_to_orbit(system, orbit)
    l_min, l_max = _shift_data(system)
    bl = _bar_lambda(lam)
    shifted = l_star - l_min
    reach = np.flatnonzero(M >= 0)
    C = {int(i): int(M[i]) * (l_max - l_star) + 2 * bl + shifted * p_star for i in reach}
    Cvec = arith.array([C[int(i)] for i in reach]) if len(reach) else arith.zeros(0)
    holds, checked, worst = True, 0, None
    for N in _horizons(solution, horizons):
        if len(reach) == 0:
            break
        half = Fraction(N + 1, 2) if arith.exact else (N + 1) / 2
        lhs = solution.values(N)[reach] - half * l_star + lam[reach] + bl
        slack = lhs - Cvec
        holds &= bool(arith.is_le(lhs, Cvec).all())
        checked += len(reach)
        k = _argmax(slack)
        if worst is None or slack[k] > worst[0]:
            worst = (slack[k], int(reach[k]), N, lhs[k], Cvec[k])
    if worst is None:
        raise ValueError("no state reaches the orbit")
    slack, i, N, lhs, bound = worst
    out = arith.output
    steps = {x: (int(M[j]) if M[j] >= 0 else None) for j, x in enumerate(system.states)}
    return UniformBoundReport(holds=bool(holds), slack=out(slack), state=system.states[i], horizon=N, lhs=out(lhs),
                              bound=out(bound), steps=steps, l_star=out(l_star), l_min=out(l_min),
                              l_max=out(l_max), bar_lambda=out(bl), shifted_mean_cost=out(shifted), checked=checked)


def _C_of(M, l_star, l_min, l_max, bl, p_star):
    return M * (l_max - l_star) + 2 * bl + (l_star - l_min) * p_star


def recursive_feasibility(solution: Solution, orbit, storage, *, C=None, initial_states=None, l_star=None,
                          M_prime: int | None = None, ties: str = "first") -> FeasibilityReport:
    """The set ``X_pi(C, N0)`` of eq. (Xpi) and its positive invariance under ``mu_N^beta``.

    Theorem 'Weak turnpike property': for ``C > C(M')`` there is ``N0`` such
    that ``X_pi(C, N0) = {x : V_N(x) - (N+1)/2 l* + lambda(x) + bar_lambda <= C
    for all N >= N0}`` is positively invariant under ``mu_N^beta`` for all
    ``N >= N0``; Corollary 'Recursive feasibility': with ``C_0 = C(M'' + M')``
    the initial states lie in it. On a finite range of horizons
    ``N_max = solution.horizon``, this computes for each ``N0 = 1..N_max`` the
    set over ``N0 <= N <= N_max`` and whether ``f(x, mu_N(x))`` stays in it for
    every member ``x`` and every ``N`` in ``N0..N_max``; it reports the least
    such ``N0``. (Truncation: for ``N0`` near ``N_max`` few horizons constrain
    the set; read the report for the least ``N0``, not the last ones.)

    ``C(M)`` is computed with the cost shift of Remark 'wlog_ell_nn' (see
    :func:`uniform_bound`): ``C(M) = M (l_max - l*) + 2 bar_lambda + (l* - l_min) p*``.

    Parameters
    ----------
    solution : Solution
        Linear discount.
    orbit, storage, l_star
        ``Pi*``, ``lambda``, ``l*``.
    C : number, optional
        Default ``C_0 = C(M'' + M')`` of Corollary 'Recursive feasibility'.
    initial_states : iterable, optional
        ``X_0`` (default: every state that reaches the orbit). ``M''`` is
        ``max(1, max_{x in X_0} M(x))`` (Assumption 'Finite-time reachability'
        asks ``M'' >= 1``).
    M_prime : int, optional
        ``M'`` of Assumption 'Local controllability'. Default
        :func:`local_controllability_steps` (``p*`` for a minimal orbit): on
        a plain system with the discrete distance the assumption (for
        ``kappa < 1``) asks for a walk from each orbit state back to itself
        along the orbit's transitions.
    ties : {"first", "all"}
        ``mu_N`` is the first-listed optimal input, or every optimal first input.

    Returns
    -------
    FeasibilityReport

    Examples
    --------
    >>> from fractions import Fraction
    >>> from finite_empc import solve
    >>> from finite_empc.models import motivating_example
    >>> from finite_empc.strategies import PlantedOrbit
    >>> s = motivating_example()
    >>> orbit = PlantedOrbit((0, 1), (1, 0), (2, 3), Fraction(3, 4), 2, True)
    >>> r = recursive_feasibility(solve(s, 15), orbit, {-1: 0, 0: 0, 1: Fraction(-3, 4)})
    >>> r.least_N0, r.members, r.initial_contained
    (1, (-1, 0, 1), True)
    """
    _require_solution(solution)
    if ties not in ("first", "all"):
        raise ValueError(f"ties={ties!r}: expected 'first' or 'all'")
    system = solution.system
    arith = system.arithmetic
    l_star = _resolve_l_star(system, orbit, l_star)
    lam = _storage(system, storage)
    p_star = len(orbit.states)
    M = steps_to_orbit(system, orbit)
    l_min, l_max = _shift_data(system)
    bl = _bar_lambda(lam)
    X0 = np.flatnonzero(M >= 0) if initial_states is None else _states_index(system, initial_states)
    if len(X0) == 0:
        raise ValueError("no initial state (no state reaches the orbit)")
    if np.any(M[X0] < 0):
        bad = system.states[int(X0[np.flatnonzero(M[X0] < 0)[0]])]
        raise ValueError(f"initial state {bad!r} does not reach the orbit (Assumption 'Finite-time reachability')")
    M2 = max(1, int(M[X0].max()))
    if M_prime is None:
        M_prime = local_controllability_steps(system, orbit)
    if isinstance(M_prime, bool) or not isinstance(M_prime, numbers.Integral) or M_prime < 1:
        raise ValueError(f"M_prime={M_prime!r}: expected an int >= 1")
    M_prime = int(M_prime)
    C_Mp = _C_of(M_prime, l_star, l_min, l_max, bl, p_star)
    if C is None:
        C = _C_of(M2 + M_prime, l_star, l_min, l_max, bl, p_star)
    else:
        C = arith.number(C, f"C={C!r}")
    Nmax = solution.horizon
    # g[N-1, x] = V_N(x) - (N+1)/2 l* + lambda(x) + bar_lambda
    g = []
    for N in range(1, Nmax + 1):
        half = Fraction(N + 1, 2) if arith.exact else (N + 1) / 2
        g.append(solution.values(N) - half * l_star + lam + bl)
    below = np.array([isfinite(row) & arith.is_le(np.where(isfinite(row), row, C), C) for row in g],
                     dtype=bool)  # (Nmax, S)
    # members(N0): below for every N in N0..Nmax (suffix "and")
    suffix = np.logical_and.accumulate(below[::-1], axis=0)[::-1]
    # moves per horizon: CSR positions of mu_N (first-listed) or of every optimal first input
    moves_of = []
    for N in range(1, Nmax + 1):
        if ties == "first":
            pol = solution.policy(N)
            moves_of.append(pol[pol >= 0])
        else:
            moves_of.append(np.flatnonzero(solution.optimal_mask(N)))
    invariant, violations = [], []
    for N0 in range(1, Nmax + 1):
        mem = suffix[N0 - 1]
        witness = None
        for N in range(N0, Nmax + 1):
            pos = moves_of[N - 1]
            leave = pos[mem[system.tails[pos]] & ~mem[system.heads[pos]]]
            if len(leave):
                p = int(leave[0])
                witness = (system.states[system.tails[p]], N, system.states[system.heads[p]])
                break
        invariant.append(witness is None)
        violations.append(witness)
    least = next((k + 1 for k, ok in enumerate(invariant) if ok), None)
    if least is None:
        members, contained, violation = (), False, violations[-1]
    else:
        mem = suffix[least - 1]
        members = tuple(system.states[i] for i in np.flatnonzero(mem))
        contained = bool(mem[X0].all())
        violation = violations[least - 2] if least >= 2 else None
    out = arith.output
    return FeasibilityReport(C=out(C), C_M_prime=out(C_Mp), premise=bool(C > C_Mp), M_prime=M_prime, M_second=M2,
                             horizons=tuple(range(1, Nmax + 1)), invariant=tuple(invariant), least_N0=least,
                             members=members, initial_contained=contained, violation=violation, ties=ties)


# ============================================================ asymptotic statements
def _zero_from(rows, tol=0):
    k = len(rows)
    while k > 0 and rows[k - 1].value <= tol:
        k -= 1
    return rows[k].horizon if k < len(rows) else None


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
    _require_solution(solution)
    system = solution.system
    arith = system.arithmetic
    l_star = _l_star(system, l_star)
    idx = _states_index(system, states)
    rows = []
    for N in _horizons(solution, horizons, hi=solution.horizon - 1):
        V, W = solution.values(N), solution.values(N + 1)
        c = Fraction(N, N + 1) if arith.exact else N / (N + 1)
        sel = idx[isfinite(V[idx]) & isfinite(W[idx])]
        if len(sel) == 0:
            raise ValueError(f"no state has finite V_{N} and V_{N + 1}")
        d = W[sel] - c * V[sel] - l_star
        k = _argmax(d)
        best = (d[k], int(sel[k]))
        rows.append(HorizonValue(N, arith.output(best[0]), system.states[best[1]]))
    return HorizonReport("Lemma 'Almost optimal candidate solution', eq. (V_N_diff): "
                         "max_x V_{N+1}(x) - N/(N+1) V_N(x) - l*", tuple(rows), _zero_from(rows))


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
    from .mpc import closed_loop

    _require_solution(solution, linear_only=False)
    system = solution.system
    arith = system.arithmetic
    l_star = _l_star(system, l_star)
    hs = _horizons(solution, horizons)
    if states is None:
        feasible = np.ones(system.n_states, dtype=bool)
        for N in hs:
            feasible &= isfinite(solution.values(N))
        idx = np.flatnonzero(feasible)
    else:
        idx = _states_index(system, states)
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
    return HorizonReport("Theorem 'Asymptotic average performance', eq. (performance): max_x J_av(x, mu_N) - l*",
                         tuple(rows), _zero_from(rows))


def _rotated_system(system, rot):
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
        ``Pi*``, ``lambda``, ``l*``.
    horizons : optional
        Default ``1..solution.horizon``.
    states : iterable, optional
        The set ``S`` (e.g. :attr:`FeasibilityReport.members`); default every
        state with a feasible problem for every horizon.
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
    from .mpc import closed_loop

    _require_solution(solution)
    if ties not in ("first", "all"):
        raise ValueError(f"ties={ties!r}: expected 'first' or 'all'")
    system = solution.system
    arith = system.arithmetic
    eps = _check_eps(eps)
    l_star = _resolve_l_star(system, orbit, l_star)
    rot = rotated_costs(system, l_star, storage)
    near = _distance(system, orbit, distance) <= eps
    hs = _horizons(solution, horizons)
    rsol = solve(_rotated_system(system, rot), max(hs), "linear")
    if states is None:
        feasible = np.ones(system.n_states, dtype=bool)
        for N in hs:
            feasible &= isfinite(solution.values(N))
        idx = np.flatnonzero(feasible)
    else:
        idx = _states_index(system, states)
    orbit_states = sorted({system.index(x) for x in orbit.states})
    rows, stable, failures = [], [], []
    for N in hs:
        Vt = rsol.values(N)
        in_S = np.zeros(system.n_states, dtype=bool)
        in_S[idx] = True
        if ties == "first":
            pol = solution.policy(N)
            pos = pol[pol >= 0]
        else:
            pos = np.flatnonzero(solution.optimal_mask(N))
        pos = pos[in_S[system.tails[pos]]]
        if len(pos) == 0:
            raise ValueError(f"no state has a feasible problem of horizon {N}")
        d = Vt[system.heads[pos]] - Vt[system.tails[pos]] + rot[pos]
        k = _argmax(d)
        best = (d[k], int(system.tails[pos[k]]))
        rows.append(HorizonValue(N, arith.output(best[0]), system.states[best[1]]))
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
    k = len(stable)
    while k > 0 and stable[k - 1]:
        k -= 1
    stable_from = hs[k] if k < len(hs) else None
    d1 = HorizonReport("Theorem 'Practical asymptotic stability', eq. (prac_lyap_decr2): "
                       "max_x V~_N(f(x, mu_N(x))) - V~_N(x) + l~(x, mu_N(x))", tuple(rows), _zero_from(rows))
    return StabilityReport(delta_1=d1, stable=tuple(stable), stable_from=stable_from, failures=tuple(failures),
                           horizons=tuple(hs), eps=eps)
