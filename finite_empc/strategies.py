"""Hypothesis strategies: random finite systems, and systems satisfying the paper's assumptions.

Two public strategies for property-based tests:

* :func:`finite_systems` draws arbitrary :class:`~finite_empc.system.FiniteSystem` s
  with options for the size, the out-degree, the number type, dead ends,
  parallel transitions (two inputs to the same next state), self-loops and
  strong connectivity.
* :func:`dissipative_systems` draws systems that satisfy, *by construction*,
  the assumptions of the paper (Schwenkel et al.): an orbit ``Pi*`` of the
  given period is planted together with a storage function ``lambda`` and
  rotated stage costs ``l~ >= margin > 0`` off the orbit and ``l~ = 0`` on it;
  the stage cost is ``l(x, u) = l* + l~(x, u) - lambda(x) + lambda(f(x, u))``,
  i.e. eq. (rot_cost) solved for ``l``. So Assumption 'Strict dissipativity'
  holds with ``alpha(s) = margin * min(s, 1)`` for the discrete distance, the
  planted orbit is an optimal periodic orbit (Definition 'Optimal periodic
  orbit') with mean cost ``l*``, and every state reaches it (Assumption
  'Finite-time reachability'); on a finite system with the discrete distance,
  Assumption 'Local controllability' holds with ``M' = p*`` (follow the orbit).

Both shrink towards few states, few transitions and simple costs (small
integers), and towards the identity labelling. Exact mode (``int`` /
``Fraction``) is the default.

Examples
--------
A property test over systems satisfying the paper's assumptions:

>>> from hypothesis import given, settings
>>> from finite_empc.strategies import dissipative_systems
>>> @settings(max_examples=5, database=None)
... @given(dissipative_systems(period=2, max_states=4))
... def test_orbit_cost(example):
...     orbit = example.orbit
...     costs = [example.system.costs[p] for p in orbit.positions]
...     assert sum(costs) == orbit.period * example.l_star
>>> test_orbit_cost()
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
from hypothesis import assume
from hypothesis import strategies as st
from hypothesis.errors import InvalidArgument

from ._args import check_bool, check_int
from .dp import solve
from .system import FiniteSystem

__all__ = ["finite_systems", "dissipative_systems", "DissipativeExample", "PlantedOrbit", "has_unique_optimal_moves"]

#: Denominator of the tie-breaking perturbations of :func:`dissipative_systems` (a prime).
PERTURBATION_DENOMINATOR = 997


def _check_int(value, name, lo=None):
    return check_int(value, name, lo, error=InvalidArgument)


def _check_bool(value, name, allow_none=False):
    return check_bool(value, name, allow_none, error=InvalidArgument)


def finite_systems(*, min_states: int = 1, max_states: int = 5, min_out_degree: int | None = None,
                   max_out_degree: int = 3, exact: bool | None = True, costs=None, min_cost=0, max_cost=10,
                   max_denominator: int = 1, dead_ends: bool = False, parallel: bool = True,
                   self_loops: bool = True, strongly_connected: bool = False):
    """Strategy for random :class:`~finite_empc.system.FiniteSystem` s.

    States are the ints ``0..n-1`` (``system.index(i) == i``); the inputs of a
    state are the ints ``0..d-1`` in their listed order.

    Parameters
    ----------
    min_states, max_states : int
        Range of the number of states ``n``.
    min_out_degree, max_out_degree : int
        Range of the number of transitions per state. ``min_out_degree``
        defaults to 0 when ``dead_ends`` is true, else 1. Without parallel
        transitions a state has at most as many transitions as it has
        possible next states.
    exact : bool or None
        ``True``: exact costs (``int``, or ``Fraction`` when
        ``max_denominator > 1``); ``False``: float costs; ``None``: drawn.
    costs : strategy, optional
        Strategy for one stage cost; overrides ``min_cost``, ``max_cost``,
        ``max_denominator`` (``exact`` then still decides the mode: a float
        drawn for an exact system is converted to the ``Fraction`` of its
        binary value).
    min_cost, max_cost : int or Fraction
        Range of the stage costs.
    max_denominator : int
        Exact mode: largest denominator of a ``Fraction`` cost (1: integers).
    dead_ends : bool
        Whether states without any transition are allowed.
    parallel : bool
        Whether two inputs of a state may lead to the same next state.
    self_loops : bool
        Whether a transition ``x -> x`` is allowed.
    strongly_connected : bool
        ``True`` requires every state to reach every other state (a random
        Hamiltonian cycle is included, at a random place in each row);
        ``False`` does not require it (the system may still be).

    Returns
    -------
    SearchStrategy of FiniteSystem
        Shrinks towards ``min_states`` states, ``min_out_degree``
        transitions per state, costs near 0 and the identity cycle.

    Raises
    ------
    hypothesis.errors.InvalidArgument
        For impossible or inconsistent options (e.g. ``self_loops=False``
        with one state and no dead ends).

    Examples
    --------
    >>> from hypothesis import find
    >>> s = find(finite_systems(max_states=6, strongly_connected=True), lambda s: s.n_states >= 3)
    >>> s.n_states, s.n_transitions
    (3, 3)
    """
    _check_int(min_states, "min_states", 1)
    _check_int(max_states, "max_states", 1)
    if max_states < min_states:
        raise InvalidArgument(f"max_states={max_states} < min_states={min_states}")
    for name, v in (("dead_ends", dead_ends), ("parallel", parallel), ("self_loops", self_loops),
                    ("strongly_connected", strongly_connected)):
        _check_bool(v, name)
    _check_bool(exact, "exact", allow_none=True)
    if min_out_degree is None:
        min_out_degree = 0 if (dead_ends and not strongly_connected) else 1
    _check_int(min_out_degree, "min_out_degree", 0)
    _check_int(max_out_degree, "max_out_degree", 1)
    if max_out_degree < min_out_degree:
        raise InvalidArgument(f"max_out_degree={max_out_degree} < min_out_degree={min_out_degree}")
    if not dead_ends and min_out_degree < 1:
        raise InvalidArgument("dead_ends=False needs min_out_degree >= 1")
    if strongly_connected and min_out_degree < 1:
        raise InvalidArgument("strongly_connected=True needs min_out_degree >= 1 (a strongly connected system has no dead ends)")
    if not self_loops and min_out_degree >= 1 and min_states < 2:
        raise InvalidArgument("self_loops=False without dead ends needs min_states >= 2")
    if not parallel and not self_loops and min_out_degree > min_states - 1:
        raise InvalidArgument(f"min_out_degree={min_out_degree} needs at least {min_out_degree + 1} states "
                              "without parallel transitions and self-loops")
    if not parallel and min_out_degree > min_states:
        raise InvalidArgument(f"min_out_degree={min_out_degree} needs at least {min_out_degree} states "
                              "without parallel transitions")
    _check_int(max_denominator, "max_denominator", 1)
    if costs is None:
        if not min_cost <= max_cost:
            raise InvalidArgument(f"min_cost={min_cost!r} > max_cost={max_cost!r}")
    return _finite_systems(min_states, max_states, min_out_degree, max_out_degree, exact, costs, min_cost,
                           max_cost, max_denominator, parallel, self_loops, strongly_connected)


def _cost_strategy(exact: bool, min_cost, max_cost, max_denominator):
    if exact:
        if max_denominator == 1 and float(min_cost).is_integer() and float(max_cost).is_integer():
            return st.integers(math.ceil(min_cost), math.floor(max_cost))
        return st.fractions(Fraction(min_cost), Fraction(max_cost), max_denominator=max_denominator)
    return st.floats(float(min_cost), float(max_cost), allow_nan=False, allow_infinity=False)


@st.composite
def _finite_systems(draw, min_states, max_states, min_out_degree, max_out_degree, exact, costs, min_cost,
                    max_cost, max_denominator, parallel, self_loops, strongly_connected):
    n = draw(st.integers(min_states, max_states))
    if exact is None:
        exact = draw(st.booleans())
    cost_st = costs if costs is not None else _cost_strategy(exact, min_cost, max_cost, max_denominator)
    successor = None
    if strongly_connected and n > 1:
        cycle = draw(st.permutations(range(n)))
        successor = {cycle[k]: cycle[(k + 1) % n] for k in range(n)}
    elif strongly_connected:
        successor = {0: 0}
    transitions = []
    for i in range(n):
        targets = [j for j in range(n) if self_loops or j != i]
        forced = [] if successor is None else [successor[i]]
        pool = targets if parallel else [j for j in targets if j not in forced]
        cap = max_out_degree - len(forced) if parallel else min(max_out_degree - len(forced), len(pool))
        lo = max(min_out_degree - len(forced), 0)
        if lo > cap:
            raise InvalidArgument(f"state {i} of a {n}-state system cannot have {min_out_degree} transitions "
                                  f"with parallel={parallel}, self_loops={self_loops}")
        extra = draw(st.lists(st.sampled_from(pool), min_size=lo, max_size=max(cap, lo), unique=not parallel)) \
            if pool else []
        heads = list(extra)
        if forced:
            heads.insert(draw(st.integers(0, len(heads))), forced[0])
        for u, j in enumerate(heads):
            transitions.append((i, u, j, draw(cost_st)))
    if not transitions:
        # every state drew no transition (dead ends allowed): give state 0 one so the system is not empty
        j = 0 if self_loops or n == 1 else 1
        transitions.append((0, 0, j, draw(cost_st)))
    return FiniteSystem.from_transitions(transitions, states=list(range(n)), exact=exact)


@dataclass(frozen=True)
class PlantedOrbit:
    """The orbit planted by :func:`dissipative_systems` (Definition 'Optimal periodic orbit').

    Attributes
    ----------
    states : tuple
        ``Pi*_X(0), ..., Pi*_X(p-1)``.
    inputs : tuple
        ``Pi*_U(0), ..., Pi*_U(p-1)``; ``f(states[k], inputs[k]) = states[(k+1) % p]``.
    positions : tuple of int
        CSR positions of the orbit's transitions in ``example.system``.
    l_star : int, Fraction or float
        ``l*``, the average stage cost along the orbit (eq. (ellstar)).
    period : int
        ``p*``.
    minimal : bool
        Whether the orbit's states are pairwise distinct.
    """

    states: tuple
    inputs: tuple
    positions: tuple
    l_star: object
    period: int
    minimal: bool


@dataclass(frozen=True)
class DissipativeExample:
    """One system drawn by :func:`dissipative_systems`, with the quantities planted in it.

    Attributes
    ----------
    system : FiniteSystem
    orbit : PlantedOrbit
        The planted optimal orbit ``Pi*``.
    l_star : int, Fraction or float
        ``l*``.
    storage : dict
        ``lambda(x)`` per state label (Assumption 'Strict dissipativity').
    rotated_cost : dict
        ``l~(x, u)`` per ``(state, input)`` (eq. (rot_cost)): 0 on the orbit,
        ``>= margin`` elsewhere.
    margin : int, Fraction or float
        Least rotated cost off the orbit (``inf`` if every transition is on it).
    bar_lambda : int, Fraction or float
        ``max_x |lambda(x)|``.
    unique_up_to : int
        With ``ties=False``: every linearly discounted problem of horizon
        ``1..unique_up_to`` has exactly one optimal input at every state and
        step (checked with :func:`has_unique_optimal_moves`); 0 otherwise.
    """

    system: FiniteSystem
    orbit: PlantedOrbit
    l_star: object
    storage: dict
    rotated_cost: dict
    margin: object
    bar_lambda: object
    unique_up_to: int


def has_unique_optimal_moves(system: FiniteSystem, horizon: int, discounts=("linear",)) -> bool:
    """Whether every state has exactly one optimal first input for every horizon ``1..horizon``.

    For the linear discount (and the undiscounted and exponential ones) the
    decision at step ``k`` of the horizon-``n`` problem is the first decision
    of the horizon-``(n-k)`` problem, so this means every optimal open-loop
    trajectory of every horizon up to ``horizon`` is unique. States whose
    problem is infeasible (no optimal input) count as unique.

    Parameters
    ----------
    system : FiniteSystem
    horizon : int
        Largest horizon checked.
    discounts : iterable
        Discounts (names or :class:`~finite_empc.discount.Discount`) to check;
        each must be recursive for the statement about whole open loops.

    Returns
    -------
    bool

    Examples
    --------
    >>> from finite_empc.models import motivating_example
    >>> has_unique_optimal_moves(motivating_example(), 5)  # x = -1 ties for N = 1
    False
    """
    deg = np.diff(system.indptr)
    rows = np.flatnonzero(deg > 0)
    for d in discounts:
        sol = solve(system, horizon, d)
        for n in range(1, horizon + 1):
            mask = sol.optimal_mask(n, 0).astype(np.intp)
            counts = np.add.reduceat(mask, system.indptr[rows])
            if np.any(counts > 1):
                return False
    return True


def dissipative_systems(period=None, *, min_states: int | None = None, max_states: int = 5,
                        max_out_degree: int = 3, exact: bool = True, ties: bool = False, minimal: bool = True,
                        l_star=None, max_rotated_cost: int = 4, max_storage: int = 3,
                        parallel: bool = True, self_loops: bool = True, unique_up_to: int = 12):
    """Strategy for systems satisfying the paper's assumptions, with the planted ``Pi*``, ``l*``, ``lambda``.

    Construction (all exact; ``exact=False`` converts the final costs to
    float): the orbit ``Pi*`` with ``p = period`` transitions is planted with
    rotated cost ``l~ = 0`` on its transitions; every other transition gets
    ``l~ >= 1`` (so the margin of Assumption 'Strict dissipativity' is
    ``>= 1``); a storage ``lambda`` with ``|lambda| <= max_storage (+1)``
    is drawn per state, and the stage cost is set to
    ``l(x, u) = l* + l~(x, u) - lambda(x) + lambda(f(x, u))`` (eq. (rot_cost)).
    Every state off the orbit gets a transition to a state drawn earlier, so
    every state reaches the orbit; no state is a dead end.

    Guarantees: the planted orbit is an optimal periodic orbit with mean cost
    ``l*``; with ``minimal=True`` its states are distinct, so it is the unique
    optimal orbit up to phase (the paper, after Definition 'Optimal periodic
    orbit'), and every other cycle has mean cost ``> l*``.

    Parameters
    ----------
    period : int or None
        ``p*``; ``None`` draws it from ``1..3`` (``2..3`` when ``minimal=False``).
    min_states, max_states : int
        Number of states (at least the orbit's distinct states).
    max_out_degree : int
        Extra random transitions per state are drawn up to this degree (the
        planted orbit and reachability transitions always exist, so a state
        can exceed it by one).
    exact : bool
        Exact (``int``/``Fraction``) or float costs.
    ties : bool
        ``False`` (default): the rotated costs and the storage get small
        pseudo-random perturbations ``k / 997`` (from one drawn seed) and the
        system is kept only if every linearly discounted OCP of horizon
        ``1..unique_up_to`` has a unique optimal input at every state and step
        (redrawn a few times, then rejected with ``assume``). So the
        first-listed rule never matters on these horizons. With
        ``minimal=False`` ties can be inherent (two alike sub-cycles); such a
        system is kept and reports ``unique_up_to == 0``. ``True``: integer
        costs without perturbation and, where drawn, parallel copies of a
        transition with the same cost, so exact ties do occur.
    minimal : bool
        ``False`` plants a non-minimal orbit: two cycles through one shared
        state (a figure 8 when both are longer than 1), ``period >= 2``
        transitions on ``period - 1`` distinct states. Each of the two cycles
        is then an optimal orbit too.
    l_star : int, Fraction or None
        ``l*``; ``None`` draws an int in ``-3..3`` (shrinking to 0).
    max_rotated_cost, max_storage : int
        Ranges of the integer parts of ``l~`` (``1..max_rotated_cost``) and of
        ``lambda`` (``-max_storage..max_storage``).
    parallel, self_loops : bool
        Whether extra transitions may duplicate a next state / be self-loops.
    unique_up_to : int
        Horizon range of the uniqueness check (``ties=False``).

    Returns
    -------
    SearchStrategy of DissipativeExample
        With ``.system``, ``.orbit``, ``.l_star``, ``.storage``,
        ``.rotated_cost``, ``.margin``, ``.bar_lambda``.

    Raises
    ------
    hypothesis.errors.InvalidArgument
        For inconsistent options (e.g. ``max_states`` below the orbit's size).

    Examples
    --------
    >>> from hypothesis import find
    >>> ex = find(dissipative_systems(period=2), lambda ex: True)
    >>> ex.orbit.period, ex.l_star, ex.system.n_states
    (2, 0, 2)
    """
    if period is not None:
        _check_int(period, "period", 2 if minimal is False else 1)
    for name, v in (("exact", exact), ("ties", ties), ("minimal", minimal), ("parallel", parallel),
                    ("self_loops", self_loops)):
        _check_bool(v, name)
    _check_int(max_states, "max_states", 1)
    _check_int(max_out_degree, "max_out_degree", 1)
    _check_int(max_rotated_cost, "max_rotated_cost", 1)
    _check_int(max_storage, "max_storage", 0)
    _check_int(unique_up_to, "unique_up_to", 1)
    smallest = 1 if period is None else (period if minimal else period - 1)
    if min_states is not None:
        _check_int(min_states, "min_states", 1)
        smallest = max(smallest, min_states)
    if max_states < smallest:
        raise InvalidArgument(f"max_states={max_states} is below the {smallest} states the orbit (or min_states) needs")
    if l_star is not None:
        if isinstance(l_star, (bool, float)) or not isinstance(l_star, (int, Fraction)):
            raise InvalidArgument(f"l_star={l_star!r}: expected an int or a Fraction")
    return _dissipative_systems(period, min_states, max_states, max_out_degree, exact, ties, minimal, l_star,
                                max_rotated_cost, max_storage, parallel, self_loops, unique_up_to)


@st.composite
def _dissipative_systems(draw, period, min_states, max_states, max_out_degree, exact, ties, minimal, l_star,
                         max_rotated_cost, max_storage, parallel, self_loops, unique_up_to):
    if period is None:
        lo = 1 if minimal else 2
        period = draw(st.integers(lo, max(lo, min(3, max_states if minimal else max_states + 1))))
    q = period if minimal else period - 1  # distinct orbit states
    n = draw(st.integers(max(q, min_states or 1), max_states))
    # internal indices 0..q-1 are the orbit states; labels come from a permutation (shrinks to identity)
    labels = draw(st.permutations(range(n)))
    if minimal:
        walk = list(range(q))
    else:
        a = draw(st.integers(1, period - 1))  # first cycle: 0, 1, ..., a-1; second: 0, a, ..., q-1
        walk = list(range(a)) + [0] + list(range(a, q))
    orbit_heads = {}  # internal state -> [(next state, walk index k)] along the orbit
    for k, s in enumerate(walk):
        orbit_heads.setdefault(s, []).append((walk[(k + 1) % period], k))
    lstar = draw(st.integers(-3, 3)) if l_star is None else l_star
    storage_int = [draw(st.integers(-max_storage, max_storage)) for _ in range(n)]

    rows = []  # per internal state: list of (head, kind) with kind ("orbit", k) / "reach" / "extra" / "copy"
    for i in range(n):
        row = [(j, ("orbit", k)) for j, k in orbit_heads.get(i, [])]
        if i >= q:
            row.append((draw(st.integers(0, i - 1)), "reach"))
        pool = [j for j in range(n) if self_loops or j != i]
        if not parallel:
            pool = [j for j in pool if all(j != h for h, _ in row)]
        room = max(0, max_out_degree - len(row))
        extra = draw(st.lists(st.sampled_from(pool), max_size=room, unique=not parallel)) if pool and room else []
        for j in extra:
            row.insert(draw(st.integers(0, len(row))), (j, "extra"))
        rows.append(row)
    rot_int = [[0 if kind[0] == "orbit" else draw(st.integers(1, max_rotated_cost)) for _, kind in row] for row in rows]
    if ties:
        # parallel copies with equal cost: exact ties wherever such a move is optimal
        for i, row in enumerate(rows):
            if row and draw(st.booleans()):
                k = draw(st.integers(0, len(row) - 1))
                if row[k][1][0] != "orbit":
                    row.append((row[k][0], "copy"))
                    rot_int[i].append(rot_int[i][k])

    D = PERTURBATION_DENOMINATOR
    attempts = 1 if ties else 4
    for attempt in range(attempts):
        if ties:
            rot = rot_int
            lam = storage_int
        else:
            seed = draw(st.integers(1, 10**6))
            rng = random.Random(seed)
            rot = [[Fraction(0) if kind[0] == "orbit" else r + Fraction(rng.randrange(1, D), D)
                    for (_, kind), r in zip(row, rr)] for row, rr in zip(rows, rot_int)]
            lam = [v + Fraction(rng.randrange(0, D), D) for v in storage_int]
        transitions, rotated, positions = [], {}, {}
        for i, row in enumerate(rows):
            x = labels[i]
            for u, ((j, kind), r) in enumerate(zip(row, rot[i])):
                y = labels[j]
                c = lstar + r - lam[i] + lam[j]
                transitions.append((x, u, y, c if exact else float(c)))
                rotated[(x, u)] = r if exact else float(r)
                if kind[0] == "orbit":
                    positions[kind[1]] = (x, u)
        system = FiniteSystem.from_transitions(transitions, states=list(range(n)), exact=exact)
        unique = not ties and has_unique_optimal_moves(system, unique_up_to)
        if ties or unique:
            break
    else:
        # a non-minimal orbit can tie inherently (e.g. two self-loops at its shared state): keep it
        assume(not minimal)
    orbit_states, orbit_inputs, orbit_pos = [], [], []
    for k in range(period):
        x, u = positions[k]
        orbit_states.append(x)
        orbit_inputs.append(u)
        orbit_pos.append(system.position_of(x, u))
    conv = (lambda v: v) if exact else float
    storage = {labels[i]: conv(lam[i]) for i in range(n)}
    off = [v for (x, u), v in rotated.items() if system.position_of(x, u) not in set(orbit_pos)]
    orbit = PlantedOrbit(tuple(orbit_states), tuple(orbit_inputs), tuple(orbit_pos), conv(lstar), period, minimal)
    return DissipativeExample(system=system, orbit=orbit, l_star=conv(lstar), storage=storage,
                              rotated_cost=rotated, margin=min(off) if off else math.inf,
                              bar_lambda=max(abs(v) for v in storage.values()),
                              unique_up_to=unique_up_to if unique else 0)
