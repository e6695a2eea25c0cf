"""The MPC feedback evaluated from a DP Solution, its limit cycle and tie exploration (private)."""

from __future__ import annotations

from collections import deque

import numpy as np

from .._args import check_count, resolve_l_star
from .._performance import average_cost
from ..discount import as_discount
from ..dp import Solution, solve
from ..errors import InfeasibleError
from ..orbits import optimal_orbit
from ..system import FiniteSystem
from .results import ClosedLoop, CostSwitch, LimitCycle, SelectionBounds


def _infeasible(system, i, t, N):
    return InfeasibleError(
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
        return resolve_l_star(system.arithmetic, None, optimal_orbit(system, reachable_from=x0))
    return resolve_l_star(system.arithmetic, l_star)


def _as_switch(switch, system) -> CostSwitch:
    if isinstance(switch, CostSwitch):
        sw = switch
    elif isinstance(switch, tuple) and len(switch) in (2, 3):
        sw = CostSwitch(*switch)
    else:
        raise TypeError(f"switch={switch!r}: expected (time, other_system[, other_solution]) or a CostSwitch")
    check_count(sw.time, "switch time")
    if not isinstance(sw.system, FiniteSystem):
        raise TypeError(f"switch system: expected a FiniteSystem, got {type(sw.system).__name__}")
    if not _same_structure(system, sw.system):
        raise ValueError("switch system must have the same states and transitions (inputs, next states, order) "
                         "as the original system; only the costs may differ")
    if sw.system.exact != system.exact:
        raise ValueError(f"switch system is in {'exact' if sw.system.exact else 'float'} mode but the original "
                         f"is in {'exact' if system.exact else 'float'} mode")
    return sw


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
        discount=fb.oracle.solution.discount,
        apply=p,
        states=states,
        inputs=inputs,
        costs=costs,
        positions=tuple(pos.tolist()),
        transient_length=t0,
        period=P,
        cycle=cycle,
        average_cost=average_cost(system.arithmetic, cycle.costs),
        l_star=l_star,
        optimal_period=p_star,
        selections=selections,
        _lead_costs=tuple(lead_costs),
        _arithmetic=system.arithmetic,
    )
