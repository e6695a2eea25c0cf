"""MPC closed loops without terminal conditions and their exact performance.

The MPC feedback of eq. (mpc_cl) is ``mu_N(x) = u_{N,x}(0)``: at every step
minimise the horizon-``N`` cost ``J_N`` (any discount of
:mod:`finite_empc.discount`; ``mu_N^beta`` for the linear discount ``beta_N``,
``mu_N^1`` undiscounted) from the current state and apply the first optimal
input. The *p-step MPC scheme* of Müller and Grüne (2016) (the paper's
introduction; ``nu_N`` is ``discount="undiscounted", apply=p*``) applies the
first ``p`` inputs of one optimal open-loop sequence before solving again.

**No re-solving.** A :class:`~finite_empc.dp.Solution` already holds every
horizon's optimal moves, so the feedback of horizon ``N`` is the
time-invariant map ``solution.policy(N)`` on the finite state set (the
first-listed optimal transition of every state). It is evaluated here lazily,
only on the states the closed loop visits, with exactly the arithmetic of
:meth:`~finite_empc.dp.Solution.optimal_mask`.

**Exact asymptotics.** A time-invariant map on a finite set is eventually
periodic (for p-step MPC at the level of p-step blocks: the block from ``x``
is the first ``p`` inputs of the first-listed optimal open loop
``solution.open_loop(x, N)``). :func:`closed_loop` follows this functional
graph until a block start repeats, so it knows the transient, the limit cycle
and the asymptotic average performance ``J_inf^av(x0, mu)`` (Section 'Problem
setup') exactly, independent of the number of simulated steps; ``J_T`` is
known for every ``T``. The transient performance of Example 'Harmonic
oscillator', point (iii), is ``J^tr = (1/p) sum_{T=T0}^{T0+p-1} (J_T - T l*)``.

**Ties.** ``ties="first"`` follows the library's first-listed rule.
``ties="all"`` also explores every selection of optimal inputs ("if
non-unique, any" after eq. (mpc_cl)): the best and worst asymptotic average
cost any selection can produce from ``x0`` are the minimum and maximum mean
cycle reachable from ``x0`` on the subgraph of optimal moves (for p-step MPC:
on the graph of optimal p-step blocks), computed with
:func:`finite_empc.orbits.optimal_orbit`.

**Online cost changes.** ``switch=(t, other_system)`` switches the stage cost
at time ``t`` to that of another system with the same states and transitions
(the introduction's argument: LDE-MPC needs no redesign, p*-step MPC needs the
new period). :func:`horizon_sweep` tabulates ``J_av - l*`` and ``J^tr`` over
horizons and schemes from one DP solve per discount (Figures 'aap' and 'tp').
"""

from __future__ import annotations

import math
import numbers
from collections import deque
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from .arithmetic import Arithmetic
from .discount import as_discount, check_horizon
from .dp import Solution, solve
from .orbits import optimal_orbit
from .system import FiniteSystem

__all__ = [
    "ClosedLoop",
    "CostSwitch",
    "LimitCycle",
    "PAPER_SCHEMES",
    "SelectionBounds",
    "closed_loop",
    "horizon_sweep",
]

#: The three schemes compared in Example 'Harmonic oscillator': ``(name, discount, apply)``;
#: ``"p*"`` means the optimal period length.
PAPER_SCHEMES = (
    ("undiscounted", "undiscounted", 1),  # mu_N^1
    ("linear", "linear", 1),  # mu_N^beta (LDE-MPC)
    ("pstep", "undiscounted", "p*"),  # nu_N of Mueller and Gruene (2016)
)


# ------------------------------------------------------------------ results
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
    discount : str
        Name of the discount.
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
    discount: str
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
    _exact: bool = field(repr=False, compare=False)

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
        T = _check_count(T, "T")
        lead = self._lead_costs
        t0, P = self.transient_length, self.period
        zero = 0 if self._exact else 0.0
        if T <= len(lead):
            return _output(self._exact, sum(lead[:T], zero))
        q, r = divmod(T - t0, P)
        cyc = lead[t0:t0 + P]
        total = sum(lead[:t0], zero) + q * sum(cyc, zero) + sum(cyc[:r], zero)
        return _output(self._exact, total)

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
        T0 = _check_count(T0, "T0")
        if p is None:
            if self.optimal_period is None:
                raise ValueError("p is unknown: pass p= or give closed_loop an Orbit as l_star")
            p = self.optimal_period
        p = check_horizon(p, "p")
        total = sum((self.transient_cost(T) for T in range(T0, T0 + p)), 0 if self._exact else 0.0)
        return _output(self._exact, Fraction(total) / p if self._exact else total / p)


# ------------------------------------------------------------------ helpers
def _output(exact: bool, value):
    return Arithmetic(exact).output(value)


def _mean(exact: bool, values):
    values = list(values)
    if exact:
        return Fraction(sum(values, 0)) / len(values)
    return float(sum(values, 0.0)) / len(values)


def _check_count(n, what: str) -> int:
    if isinstance(n, bool) or not isinstance(n, numbers.Integral):
        raise TypeError(f"{what}={n!r}: expected an int >= 0")
    if n < 0:
        raise ValueError(f"{what}={n!r}: expected an int >= 0")
    return int(n)


class _Infeasible(ValueError):
    """No feasible input sequence of length N from a state the closed loop reaches."""


def _infeasible(system, i, t, N):
    return _Infeasible(
        f"closed loop infeasible: no feasible input sequence of length N={N} from state "
        f"{system.states[i]!r} reached at time t={t}"
    )


class _Oracle:
    """Optimal moves of a Solution, evaluated lazily per state and cached.

    For a recursive discount step ``k`` of horizon ``n`` is step 0 of horizon
    ``n - k`` (``Solution.stage``), so every horizon of a sweep shares one cache.
    """

    def __init__(self, solution: Solution):
        self.solution = solution
        self.system = solution.system
        self._cache = {}

    def key(self, n: int, k: int):
        return n - k if self.solution.discount.recursive else (n, k)

    def optimal(self, key, i: int) -> np.ndarray:
        """CSR positions of all optimal moves of state ``i`` at ``key``, in row order."""
        hit = self._cache.get((key, i))
        if hit is not None:
            return hit
        out = self.solution.optimal_positions(i, key, 0) if isinstance(key, int) else self.solution.optimal_positions(i, *key)
        self._cache[(key, i)] = out
        return out


class _Feedback:
    """The (p-step) MPC feedback of horizon ``N``: blocks of ``p`` first-listed optimal moves."""

    def __init__(self, oracle: _Oracle, horizon: int, apply: int):
        self.oracle = oracle
        self.system = oracle.system
        self.N = horizon
        self.p = apply
        self.keys = [oracle.key(horizon, k) for k in range(apply)]

    def block(self, i: int, t: int) -> list:
        heads = self.system.heads
        out = []
        for k, key in enumerate(self.keys):
            pos = self.oracle.optimal(key, i)
            if len(pos) == 0:
                raise _infeasible(self.system, i, t + k, self.N)
            out.append(int(pos[0]))
            i = int(heads[pos[0]])
        return out

    def follow(self, i: int, t: int):
        """Block positions from state ``i`` until a block start repeats.

        Returns ``(positions, t0, P)``: the position sequence is periodic with
        period ``P`` from index ``t0`` on (``len(positions) == t0 + P``).
        """
        heads = self.system.heads
        seen = {}
        positions = []
        while i not in seen:
            seen[i] = len(positions)
            b = self.block(i, t + len(positions))
            positions.extend(b)
            i = int(heads[b[-1]])
        t0 = seen[i]
        return positions, t0, len(positions) - t0

    def phase_sets(self, starts: set, t: int, steps: int) -> set:
        """States reachable after ``steps`` steps from ``starts`` (block phase 0 at time ``t``) under any selection."""
        heads = self.system.heads
        current = frozenset(starts)
        seen = {}
        s = 0
        while s < steps:
            phase = s % self.p
            state_key = (current, phase)
            if state_key in seen:  # the set sequence cycles: jump ahead
                period = s - seen[state_key]
                remaining = (steps - s) % period
                steps = s + remaining
                seen = {}
                if s >= steps:
                    break
            seen[state_key] = s
            nxt = set()
            for i in current:
                pos = self.oracle.optimal(self.keys[phase], i)
                if len(pos) == 0:
                    raise _infeasible(self.system, i, t + s, self.N)
                nxt.update(int(h) for h in heads[pos])
            current = frozenset(nxt)
            s += 1
        return set(current)

    def block_graph(self, starts: dict):
        """Graph of optimal p-step blocks reachable from ``starts`` (state -> time).

        Returns ``(nodes, src, dst, cmin, cmax)``: node labels (state indices),
        and per edge the least and largest block cost over the optimal blocks
        joining the two block starts.
        """
        system = self.system
        heads, costs = system.heads, system.costs
        nodes = []
        index = {}
        queue = deque()
        for i, t in starts.items():
            index[i] = len(nodes)
            nodes.append(i)
            queue.append((i, t))
        src, dst, cmin, cmax = [], [], [], []
        while queue:
            i, t = queue.popleft()
            frontier = {i: (0, 0)}
            for k, key in enumerate(self.keys):
                new = {}
                for s, (mn, mx) in frontier.items():
                    pos = self.oracle.optimal(key, s)
                    if len(pos) == 0:
                        raise _infeasible(system, s, t + k, self.N)
                    for q in pos.tolist():
                        y = int(heads[q])
                        c = costs[q]
                        old = new.get(y)
                        new[y] = (mn + c, mx + c) if old is None else (min(old[0], mn + c), max(old[1], mx + c))
                frontier = new
            for y, (mn, mx) in frontier.items():
                if y not in index:
                    index[y] = len(nodes)
                    nodes.append(y)
                    queue.append((y, t + self.p))
                src.append(index[i])
                dst.append(index[y])
                cmin.append(mn)
                cmax.append(mx)
        return nodes, src, dst, cmin, cmax


def _mean_cycles(system: FiniteSystem, nodes, src, dst, cmin, cmax, p: int) -> SelectionBounds:
    """Min and max mean cycle of a block graph, per step (divided by ``p``)."""
    exact = system.exact

    def build(values):
        cost = system.arithmetic.array(values)
        return FiniteSystem.from_arrays(np.asarray(src, dtype=np.intp), np.asarray(dst, dtype=np.intp), cost,
                                        n_states=len(nodes), exact=exact, atol=system.arithmetic.atol,
                                        rtol=system.arithmetic.rtol)

    lo = optimal_orbit(build(cmin))
    hi = optimal_orbit(build([-c for c in cmax]))
    labels = system.states
    out = system.arithmetic.output
    best, worst = out(lo.l_star) / p, -out(hi.l_star) / p
    return SelectionBounds(best, worst, tuple(labels[nodes[s]] for s in lo.states),
                           tuple(labels[nodes[s]] for s in hi.states), len(nodes))


def _reduce(positions: list, t0: int, P: int, lower: int):
    """Least period and least transient (not below ``lower``) of an eventually periodic sequence."""
    cyc = positions[t0:t0 + P]
    for d in range(1, P + 1):
        if P % d == 0 and cyc[d:] == cyc[:-d]:
            break
    while t0 > lower and positions[t0 - 1] == positions[t0 - 1 + d]:
        t0 -= 1
    return positions[:t0 + d], t0, d


def _extend(lead: list, t0: int, P: int, T: int) -> np.ndarray:
    """First ``T`` elements of the eventually periodic sequence ``lead`` (period ``P`` from ``t0``)."""
    lead = np.asarray(lead, dtype=np.intp)
    if T <= len(lead):
        return lead[:T]
    t = np.arange(len(lead), T)
    return np.concatenate([lead, lead[t0 + (t - t0) % P]])


def _same_structure(a: FiniteSystem, b: FiniteSystem) -> bool:
    if a is b:
        return True
    return (a.states == b.states and np.array_equal(a.indptr, b.indptr) and np.array_equal(a.heads, b.heads)
            and a.inputs.tolist() == b.inputs.tolist())


def _resolve_solution(system, horizon, discount, solution, what="solution"):
    if solution is None:
        return solve(system, horizon, "linear" if discount is None else discount)
    if not isinstance(solution, Solution):
        raise TypeError(f"{what}: expected a finite_empc.dp.Solution, got {type(solution).__name__}")
    if not (solution.system is system or (_same_structure(solution.system, system)
                                          and solution.system.costs.tolist() == system.costs.tolist())):
        raise ValueError(f"{what} was solved for another system ({solution.system!r}), not {system!r}")
    if solution.horizon < horizon:
        raise ValueError(f"{what} has horizon {solution.horizon} < horizon={horizon}; solve to a larger horizon")
    if discount is not None:
        d = as_discount(discount)
        if d != solution.discount or (d.func is not solution.discount.func):
            raise ValueError(f"{what} was solved with discount {solution.discount.name} but discount={d.name}")
    return solution


def _reference(system, x0, l_star):
    """``(l*, p*)`` from a number, an Orbit, or ``optimal_orbit(system, reachable_from=x0)``."""
    if l_star is None:
        orbit = optimal_orbit(system, reachable_from=x0)
        return system.arithmetic.output(orbit.l_star), int(orbit.period)
    if hasattr(l_star, "l_star") and hasattr(l_star, "period"):
        return system.arithmetic.output(l_star.l_star), int(l_star.period)
    return system.arithmetic.output(system.arithmetic.number(l_star, f"l_star={l_star!r}")), None


def _as_switch(switch, system) -> CostSwitch:
    if isinstance(switch, CostSwitch):
        sw = switch
    elif isinstance(switch, tuple) and len(switch) in (2, 3):
        sw = CostSwitch(*switch)
    else:
        raise TypeError(f"switch={switch!r}: expected (time, other_system[, other_solution]) or a CostSwitch")
    _check_count(sw.time, "switch time")
    if not isinstance(sw.system, FiniteSystem):
        raise TypeError(f"switch system: expected a FiniteSystem, got {type(sw.system).__name__}")
    if not _same_structure(system, sw.system):
        raise ValueError("switch system must have the same states and transitions (inputs, next states, order) "
                         "as the original system; only the costs may differ")
    if sw.system.exact != system.exact:
        raise ValueError(f"switch system is in {'exact' if sw.system.exact else 'float'} mode but the original "
                         f"is in {'exact' if system.exact else 'float'} mode")
    return sw


# ------------------------------------------------------------------ closed loop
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
    steps = _check_count(steps, "steps")
    p = check_horizon(apply, "apply")
    if p > N:
        raise ValueError(f"apply={p} exceeds horizon={N}: p-step MPC applies at most N inputs of an open loop")
    if ties not in ("first", "all"):
        raise ValueError(f"ties={ties!r}: expected 'first' or 'all'")
    i0 = system.index(x0)
    sol = _resolve_solution(system, N, discount, solution)
    sw = None if switch is None else _as_switch(switch, system)
    fb = _Feedback(_Oracle(sol), N, p)
    return _run(system, i0, fb, steps, ties, l_star, sw, discount)


def _run(system, i0, fb: _Feedback, steps, ties, l_star, sw, discount, ref=None) -> ClosedLoop:
    N, p = fb.N, fb.p
    heads = system.heads
    if sw is None:
        positions, t0, P = fb.follow(i0, 0)
        lead, t0, P = _reduce(positions, t0, P, 0)
        after, t_sw, i_sw, fb_after, sys_after = system, 0, i0, fb, system
    else:
        t_sw = sw.time
        sys_after = sw.system
        sol_b = _resolve_solution(sys_after, N, fb.oracle.solution.discount if discount is None else discount,
                                  sw.solution, "switch solution")
        fb_after = _Feedback(_Oracle(sol_b), N, p)
        if t_sw > 0:
            pos_a, ta, Pa = fb.follow(i0, 0)
            pre = _extend(pos_a, ta, Pa, t_sw).tolist()
            i_sw = int(heads[pre[-1]])
        else:
            pre, i_sw = [], i0
        positions, tb, Pb = fb_after.follow(i_sw, t_sw)
        lead, t0, P = _reduce(pre + positions, t_sw + tb, Pb, t_sw)
        after = sys_after
    if ref is None:
        ref = _reference(sys_after, sys_after.states[i_sw], l_star)
    l_star, p_star = ref
    # stage costs of the lead (before the switch: the original costs)
    lead_costs = [system.arithmetic.output((system.costs if t < t_sw else after.costs)[q]) for t, q in enumerate(lead)]
    pos = _extend(lead, t0, P, steps)
    exact = system.exact
    if steps:
        states = tuple(system.states[j] for j in system.tails[pos].tolist()) + (system.states[int(heads[pos[-1]])],)
    else:
        states = (system.states[i0],)
    inputs = tuple(system.inputs[pos].tolist())
    if steps <= len(lead):
        costs = tuple(lead_costs[:steps])
    else:
        t = np.arange(len(lead), steps)
        idx = np.concatenate([np.arange(len(lead)), t0 + (t - t0) % P])
        costs = tuple(lead_costs[k] for k in idx.tolist())
    cyc = lead[t0:t0 + P]
    cycle = LimitCycle(
        start=t0,
        states=tuple(system.states[int(system.tails[q])] for q in cyc),
        inputs=tuple(system.inputs[q] for q in cyc),
        costs=tuple(lead_costs[t0:t0 + P]),
        positions=tuple(int(q) for q in cyc),
    )
    selections = None
    if ties == "all":
        if sw is None:
            starts = {i0: 0}
        else:
            reach = fb.phase_sets({i0}, 0, t_sw) if t_sw > 0 else {i0}
            starts = {i: t_sw for i in sorted(reach)}
        selections = _mean_cycles(sys_after, *fb_after.block_graph(starts), p)
    return ClosedLoop(
        horizon=N,
        discount=fb.oracle.solution.discount.name,
        apply=p,
        states=states,
        inputs=inputs,
        costs=costs,
        positions=tuple(pos.tolist()),
        transient_length=t0,
        period=P,
        cycle=cycle,
        average_cost=_mean(exact, cycle.costs),
        l_star=l_star,
        optimal_period=p_star,
        selections=selections,
        _lead_costs=tuple(lead_costs),
        _exact=exact,
    )


# ------------------------------------------------------------------ sweeps
def _as_scheme(spec, k):
    if isinstance(spec, dict):
        unknown = set(spec) - {"name", "discount", "apply"}
        if unknown or "discount" not in spec:
            raise ValueError(f"scheme #{k} {spec!r}: expected keys name, discount, apply")
        name, disc, app = spec.get("name"), spec["discount"], spec.get("apply", 1)
    elif isinstance(spec, (tuple, list)) and len(spec) == 3:
        name, disc, app = spec
    else:
        raise TypeError(f"scheme #{k} {spec!r}: expected (name, discount, apply) or a dict with those keys")
    d = as_discount(disc)
    if app != "p*":
        app = check_horizon(app, f"apply of scheme #{k}")
    return (str(name) if name is not None else f"{d.name}/{app}"), d, app


def horizon_sweep(system: FiniteSystem, x0, horizons, schemes=PAPER_SCHEMES, *, l_star=None, T0: int = 25,
                  p: int | None = None, ties: str = "first", solutions=()) -> np.ndarray:
    """``J_inf^av - l*`` and ``J^tr`` of several MPC schemes over many horizons (Figs. 'aap', 'tp').

    One DP solve per discount (to ``max(horizons)``) serves every horizon: the
    feedback of each horizon comes out of the :class:`~finite_empc.dp.Solution`,
    evaluated only on the states the closed loop visits.

    Parameters
    ----------
    system : FiniteSystem
    x0 : state label
    horizons : iterable of int
    schemes : iterable of (name, discount, apply) or dicts
        Default :data:`PAPER_SCHEMES`: undiscounted ``mu_N^1``, linear
        ``mu_N^beta`` and undiscounted p*-step ``nu_N``; ``apply="p*"`` means
        the optimal period.
    l_star : number or Orbit, optional
        ``l*`` (an Orbit also gives ``p*``); default
        ``optimal_orbit(system, reachable_from=x0)``.
    T0, p : int
        ``J^tr`` averages ``J_T - T l*`` over ``T = T0..T0+p-1``; ``p`` defaults to ``p*``.
    ties : {"first", "all"}
        With ``"all"`` the columns ``best_excess`` and ``worst_excess`` hold
        ``min/max J_inf^av - l*`` over all selections of optimal inputs.
    solutions : iterable of Solution
        Existing solutions to reuse (matched by discount, horizon large enough).

    Returns
    -------
    numpy structured array
        One row per (scheme, horizon) with fields ``scheme``, ``discount``,
        ``apply``, ``horizon``, ``status`` (``"ok"``, ``"infeasible"``,
        ``"apply>horizon"``), ``average_cost``, ``excess`` (``J_av - l*``),
        ``transient`` (``J^tr``), ``transient_length``, ``period`` (NaN/-1
        where not ok). Number fields are float64, or object (``Fraction``) in
        exact mode.

    Examples
    --------
    >>> from finite_empc.models import motivating_example
    >>> t = horizon_sweep(motivating_example(), -1, [2, 3], T0=2)
    >>> [(str(r["scheme"]), int(r["horizon"]), str(r["excess"])) for r in t]
    [('undiscounted', 2, '0'), ('undiscounted', 3, '1/4'), ('linear', 2, '0'), ('linear', 3, '0'), ('pstep', 2, '0'), ('pstep', 3, '0')]
    """
    if not isinstance(system, FiniteSystem):
        raise TypeError(f"system: expected a FiniteSystem, got {type(system).__name__}")
    horizons = [check_horizon(n, "horizon in horizons") for n in horizons]
    if not horizons:
        raise ValueError("horizons is empty: expected at least one horizon")
    if ties not in ("first", "all"):
        raise ValueError(f"ties={ties!r}: expected 'first' or 'all'")
    schemes = [_as_scheme(s, k) for k, s in enumerate(schemes)]
    i0 = system.index(x0)
    l_star, p_star = _reference(system, x0, l_star)
    if any(app == "p*" for _, _, app in schemes) and p_star is None:
        raise ValueError("a scheme has apply='p*' but p* is unknown: pass an Orbit as l_star")
    n_max = max(horizons)
    oracles: dict = {}  # one DP solve (and one cache of optimal moves) per discount
    reuse = list(solutions)
    for _, d, _ in schemes:
        key = (d, id(d.func))
        if key not in oracles:
            sol = next((s for s in reuse if s.discount == d and s.discount.func is d.func and s.horizon >= n_max), None)
            oracles[key] = _Oracle(_resolve_solution(system, n_max, d, sol))
    num = system.arithmetic.dtype
    names = ["scheme", "discount", "apply", "horizon", "status", "average_cost", "excess", "transient",
             "transient_length", "period"]
    types = ["U32", "U32", np.int64, np.int64, "U16", num, num, num, np.int64, np.int64]
    if ties == "all":
        names += ["best_excess", "worst_excess"]
        types += [num, num]
    rows = []
    nan = math.nan
    for name, d, app in schemes:
        a = p_star if app == "p*" else app
        for N in horizons:
            base = (name, d.name, a, N)
            if a > N:
                rows.append(base + ("apply>horizon", nan, nan, nan, -1, -1) + ((nan, nan) if ties == "all" else ()))
                continue
            try:
                r = _run(system, i0, _Feedback(oracles[(d, id(d.func))], N, a), 0, ties, None, None, d, ref=(l_star, p_star))
            except _Infeasible:
                rows.append(base + ("infeasible", nan, nan, nan, -1, -1) + ((nan, nan) if ties == "all" else ()))
                continue
            row = base + ("ok", r.average_cost, r.average_cost - l_star, r.transient_performance(T0, p),
                          r.transient_length, r.period)
            if ties == "all":
                row += (r.selections.best - l_star, r.selections.worst - l_star)
            rows.append(row)
    out = np.empty(len(rows), dtype=list(zip(names, types)))
    for k, row in enumerate(rows):
        out[k] = row
    return out
