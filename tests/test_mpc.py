"""Tests of finite_empc.mpc against brute-force enumeration of input sequences.

The reference closed loop re-solves the horizon-N problem at every solve
instant by enumerating every feasible input sequence (no DP), picks the
lexicographically first optimal sequence of CSR positions (the first-listed
rule), and applies its first ``p`` inputs. Mean cycles are enumerated with
networkx's simple cycles.
"""

from __future__ import annotations

import math
import random
from fractions import Fraction

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import finite_empc.mpc._feedback as cl_module
from finite_empc import FiniteSystem, exponential, solve, weights
from finite_empc.mpc import CostSwitch, closed_loop, horizon_sweep
from finite_empc.models import motivating_example

HALF = exponential(Fraction(1, 2))
HALF_LINEAR = weights(lambda n, k: 1 if 2 * k < n else Fraction(2 * (n - k), n), name="half-linear")
DISCOUNTS = ["linear", "undiscounted", HALF, HALF_LINEAR]


# ------------------------------------------------------------------ brute force
def weight(discount, N, k):
    if discount == "linear":
        return Fraction(N - k, N)
    if discount == "undiscounted":
        return 1
    if discount is HALF:
        return Fraction(1, 2) ** k
    return HALF_LINEAR.func(N, k)


def sequences(system, i, N):
    """Every feasible sequence of N CSR positions from state index i."""
    if N == 0:
        yield ()
        return
    for q in range(system.indptr[i], system.indptr[i + 1]):
        for rest in sequences(system, int(system.heads[q]), N - 1):
            yield (q,) + rest


def bf_open_loop(system, i, N, discount):
    """First-listed optimal sequence of positions by enumeration (None if infeasible)."""
    best = None
    for seq in sequences(system, i, N):
        c = sum(weight(discount, N, k) * system.costs[q] for k, q in enumerate(seq))
        if best is None or c < best[0] or (c == best[0] and seq < best[1]):
            best = (c, seq)
    return None if best is None else best[1]


def bf_closed_loop(system, i, N, discount, steps, p=1):
    """Positions of the closed loop, re-solving by enumeration at every solve instant."""
    out = []
    while len(out) < steps:
        seq = bf_open_loop(system, i, N, discount)
        if seq is None:
            raise ValueError(f"infeasible at {system.states[i]!r}, time {len(out)}")
        out.extend(seq[:p])
        i = int(system.heads[seq[p - 1]])
    return out[:steps]


def bf_periodicity(seq, lower):
    """Least period d of seq[lower:] and least t0 with seq[t] == seq[t+d] for all t >= t0 in range."""
    T = len(seq)
    d = next(d for d in range(1, T - lower) if all(seq[t] == seq[t + d] for t in range(lower, T - d)))
    t0 = lower
    while t0 > 0 and seq[t0 - 1] == seq[t0 - 1 + d]:
        t0 -= 1
    return t0, d


def bf_mean_cycles(system, edges, start):
    """Least and largest mean over simple cycles reachable from ``start``; edges (a, b, cost)."""
    G = nx.DiGraph()
    lo, hi = {}, {}
    for a, b, c in edges:
        lo[a, b] = min(lo.get((a, b), c), c)
        hi[a, b] = max(hi.get((a, b), c), c)
        G.add_edge(a, b)
    reach = nx.descendants(G, start) | {start}
    means_lo, means_hi = [], []
    for cyc in nx.simple_cycles(G.subgraph(reach)):
        arcs = list(zip(cyc, cyc[1:] + cyc[:1]))
        means_lo.append(Fraction(sum(lo[e] for e in arcs)) / len(cyc))
        means_hi.append(Fraction(sum(hi[e] for e in arcs)) / len(cyc))
    return min(means_lo), max(means_hi)


def bf_l_star(system, x0):
    i = system.index(x0)
    edges = [(int(system.tails[q]), int(system.heads[q]), system.costs[q]) for q in range(system.n_transitions)]
    return bf_mean_cycles(system, edges, i)[0]


# ------------------------------------------------------------------ strategies
@st.composite
def small_systems(draw, max_states=5, max_degree=3, max_cost=4, dead_ends=False):
    n = draw(st.integers(1, max_states))
    transitions = []
    for x in range(n):
        deg = draw(st.integers(0 if dead_ends else 1, max_degree))
        for u in range(deg):
            transitions.append((x, u, draw(st.integers(0, n - 1)), draw(st.integers(0, max_cost))))
    if not transitions:
        transitions.append((0, 0, 0, 0))
    return FiniteSystem.from_transitions(transitions, states=list(range(n)))


def brute_settings(n=60):
    return settings(max_examples=n)


# ------------------------------------------------------------------ brute-force agreement
@brute_settings(80)
@given(small_systems(), st.integers(1, 4), st.sampled_from(DISCOUNTS), st.data())
def test_closed_loop_equals_re_solving_by_enumeration(system, N, discount, data):
    x0 = data.draw(st.sampled_from(system.states))
    p = data.draw(st.integers(1, N))
    steps = 3 * system.n_states * p + 2
    r = closed_loop(system, x0, horizon=N, discount=discount, steps=steps, apply=p, l_star=0)
    ref = bf_closed_loop(system, system.index(x0), N, discount, steps, p)
    assert list(r.positions) == ref
    assert r.inputs == tuple(system.inputs[q] for q in ref)
    assert r.states[1:] == tuple(system.states[system.heads[q]] for q in ref)
    assert r.states[0] == x0 and len(r.states) == steps + 1
    assert r.costs == tuple(system.costs[q] for q in ref)
    # the limit cycle of a long simulation: transient, period and mean
    t0, d = bf_periodicity(ref, system.n_states * p)
    assert (r.transient_length, r.period) == (t0, d)
    assert r.average_cost == Fraction(sum(system.costs[q] for q in ref[-d:])) / d
    assert r.cycle.positions == tuple(ref[t0:t0 + d])
    assert r.cycle.states == r.states[t0:t0 + d] and r.cycle.start == t0


@brute_settings(60)
@given(small_systems(), st.integers(1, 4), st.sampled_from(["linear", "undiscounted"]), st.data())
def test_average_cost_is_at_least_l_star_and_independent_of_steps(system, N, discount, data):
    x0 = data.draw(st.sampled_from(system.states))
    p = data.draw(st.integers(1, N))
    short = closed_loop(system, x0, horizon=N, discount=discount, steps=0, apply=p)
    long = closed_loop(system, x0, horizon=N, discount=discount, steps=40, apply=p)
    l_star = bf_l_star(system, x0)
    assert short.l_star == l_star == long.l_star
    assert short.average_cost >= l_star
    assert isinstance(short.average_cost, Fraction)
    assert (short.average_cost, short.transient_length, short.period, short.cycle) == (
        long.average_cost, long.transient_length, long.period, long.cycle)
    assert short.excess_average_cost == short.average_cost - l_star


@brute_settings(50)
@given(small_systems(max_cost=2), st.integers(1, 4), st.sampled_from(["linear", "undiscounted", HALF]), st.data())
def test_tie_break_all_bounds_every_selection(system, N, discount, data):
    x0 = data.draw(st.sampled_from(system.states))
    p = data.draw(st.integers(1, N))
    r = closed_loop(system, x0, horizon=N, discount=discount, steps=0, apply=p, ties="all", l_star=0)
    b = r.selections
    assert isinstance(b.best, Fraction) and isinstance(b.worst, Fraction)
    assert b.best <= r.average_cost <= b.worst
    # brute force: graph of optimal blocks from enumeration of all optimal sequences
    edges, todo, seen = [], [system.index(x0)], set()
    while todo:
        i = todo.pop()
        if i in seen:
            continue
        seen.add(i)
        seqs = list(sequences(system, i, N))
        vals = [sum(weight(discount, N, k) * system.costs[q] for k, q in enumerate(s)) for s in seqs]
        m = min(vals)
        for s, v in zip(seqs, vals):
            if v == m:
                y = int(system.heads[s[p - 1]])
                edges.append((i, y, sum(system.costs[q] for q in s[:p])))
                todo.append(y)
    lo, hi = bf_mean_cycles(system, edges, system.index(x0))
    assert (b.best, b.worst) == (lo / p, hi / p)
    assert b.n_states == len(seen)
    # a random stationary selection of optimal blocks lands in [best, worst]
    rng = random.Random(data.draw(st.integers(0, 10**6)))
    choice = {}
    for a, y, c in edges:
        choice.setdefault(a, []).append((y, c))
    pick = {a: rng.choice(v) for a, v in choice.items()}
    i, visited = system.index(x0), []
    while i not in visited:
        visited.append(i)
        i = pick[i][0]
    cyc = visited[visited.index(i):]
    mean = Fraction(sum(pick[a][1] for a in cyc)) / (p * len(cyc))
    assert b.best <= mean <= b.worst
    # the cycles attaining the bounds are block-start states of the reachable graph
    assert set(b.best_cycle) <= {system.states[i] for i in seen}


@brute_settings(40)
@given(small_systems(), st.integers(1, 5), st.sampled_from(DISCOUNTS), st.data())
def test_p_step_equals_applying_open_loop_blocks_by_hand(system, N, discount, data):
    x0 = data.draw(st.sampled_from(system.states))
    p = data.draw(st.integers(1, N))
    sol = solve(system, N, discount)
    steps = 4 * p + 3
    r = closed_loop(system, x0, horizon=N, steps=steps, apply=p, solution=sol, l_star=0)
    states, inputs, x = [x0], [], x0
    while len(inputs) < steps:
        xs, us = sol.open_loop(x, N)
        states.extend(xs[1:p + 1])
        inputs.extend(us[:p])
        x = xs[p]
    assert r.states == tuple(states[:steps + 1]) and r.inputs == tuple(inputs[:steps])
    # and the feedback is Solution.policy of each stage at the states visited
    for t, q in enumerate(r.positions):
        k = t % p
        assert q == sol.policy(N, k)[system.index(r.states[t])]


@brute_settings(40)
@given(small_systems(), st.integers(1, 4), st.data())
def test_accumulated_and_transient_costs_for_any_T(system, N, data):
    x0 = data.draw(st.sampled_from(system.states))
    p = data.draw(st.integers(1, N))
    l_star = Fraction(data.draw(st.integers(0, 8)), 3)
    r = closed_loop(system, x0, horizon=N, steps=3, apply=p, l_star=l_star, discount="linear")
    long = closed_loop(system, x0, horizon=N, steps=60, apply=p, l_star=l_star, discount="linear")
    for T in range(61):
        J = sum(long.costs[:T], Fraction(0))
        assert r.accumulated_cost(T) == J
        assert r.transient_cost(T) == J - T * l_star
    expected = sum((sum(long.costs[:T], Fraction(0)) - T * l_star for T in range(20, 24)), Fraction(0)) / 4
    assert r.transient_performance(20, 4) == expected
    assert r.optimal_period is None
    with pytest.raises(ValueError, match="p is unknown"):
        r.transient_performance(20)


# ------------------------------------------------------------------ the motivating example
@pytest.mark.parametrize("N", range(1, 31))
def test_motivating_example_closed_loops(N):
    system = motivating_example()
    lin = solve(system, 30, "linear")
    und = solve(system, 30, "undiscounted")
    orbit_states = (0, 1)
    r_lin = closed_loop(system, -1, horizon=N, steps=8, solution=lin, ties="all")
    r_und = closed_loop(system, -1, horizon=N, steps=8, solution=und, ties="all")
    assert r_lin.l_star == Fraction(3, 4) and r_lin.optimal_period == 2
    if N == 1:  # the tie at -1: first-listed waits, other selections reach the orbit
        for r in (r_lin, r_und):
            assert r.states == (-1,) * 9 and r.average_cost == 1
            assert (r.selections.best, r.selections.worst) == (Fraction(3, 4), 1)
        return
    assert r_lin.states == (-1, 0, 1, 0, 1, 0, 1, 0, 1)
    assert (r_lin.transient_length, r_lin.period, r_lin.cycle.states) == (1, 2, orbit_states)
    assert r_lin.average_cost == Fraction(3, 4) == r_lin.selections.best == r_lin.selections.worst
    if N % 2:  # undiscounted, odd N >= 3: waits at -1 forever
        assert r_und.states == (-1,) * 9 and r_und.average_cost == 1 == r_und.selections.best
        assert (r_und.transient_length, r_und.period) == (0, 1)
        assert r_und.transient_cost(30) == 30 - Fraction(90, 4)
    else:
        assert r_und.states == r_lin.states and r_und.average_cost == Fraction(3, 4)
    # p*-step MPC (Mueller and Gruene's nu_N) reaches the orbit for every N >= 2
    nu = closed_loop(system, -1, horizon=N, steps=8, solution=und, apply=2, ties="all")
    assert nu.average_cost == Fraction(3, 4) == nu.selections.worst
    assert nu.states[-2:] in ((0, 1), (1, 0))


def test_motivating_example_float_mode_matches_exact():
    exact, flt = motivating_example(), motivating_example(0.5)
    for N in (1, 2, 3, 8, 9):
        for d in ("linear", "undiscounted"):
            a = closed_loop(exact, -1, horizon=N, discount=d, steps=10)
            b = closed_loop(flt, -1, horizon=N, discount=d, steps=10)
            assert a.states == b.states and isinstance(b.average_cost, float)
            assert b.average_cost == float(a.average_cost) and b.transient_performance() == float(a.transient_performance())


# ------------------------------------------------------------------ cost switching
@brute_settings(40)
@given(small_systems(), st.integers(1, 4), st.integers(0, 7), st.data())
def test_switch_equals_two_closed_loops(system, N, t_switch, data):
    x0 = data.draw(st.sampled_from(system.states))
    p = data.draw(st.integers(1, N))
    new_costs = data.draw(st.lists(st.integers(0, 4), min_size=system.n_transitions, max_size=system.n_transitions))
    other = FiniteSystem.from_arrays(system.tails, system.heads, np.array(new_costs, dtype=object),
                                     input=system.inputs, labels=system.states, exact=True)
    steps = t_switch + 12
    r = closed_loop(system, x0, horizon=N, steps=steps, apply=p, switch=(t_switch, other), ties="all")
    before = closed_loop(system, x0, horizon=N, steps=t_switch, apply=p, l_star=0)
    after = closed_loop(other, before.states[-1], horizon=N, steps=12, apply=p, ties="all")
    assert r.states == before.states + after.states[1:]
    assert r.costs == before.costs + after.costs
    assert r.average_cost == after.average_cost and r.l_star == after.l_star
    assert r.transient_length >= t_switch and r.period == after.period
    if t_switch == 0:
        assert (r.selections.best, r.selections.worst) == (after.selections.best, after.selections.worst)
    assert r.selections.best <= r.average_cost <= r.selections.worst
    assert r.accumulated_cost(steps) == sum(r.costs, Fraction(0))


def test_switch_accepts_cost_switch_and_solution():
    system = motivating_example()
    other = motivating_example(Fraction(-3, 2))  # (1, 0) now costs -1/2: orbit (0, 1) has mean -1/4
    sol = solve(other, 5, "linear")
    a = closed_loop(system, -1, horizon=5, steps=10, switch=CostSwitch(3, other, sol))
    b = closed_loop(system, -1, horizon=5, steps=10, switch=(3, other))
    assert a == b and a.average_cost == Fraction(-1, 4)


# ------------------------------------------------------------------ sweeps
def test_horizon_sweep_matches_closed_loops_with_one_solve_per_discount(monkeypatch):
    system = motivating_example()
    calls = []
    real = cl_module.solve
    monkeypatch.setattr(cl_module, "solve", lambda *a, **k: calls.append(a) or real(*a, **k))
    table = horizon_sweep(system, -1, range(1, 13), T0=25)
    assert len(calls) == 2 and {c[1] for c in calls} == {12}
    assert list(table["scheme"]) == ["undiscounted"] * 12 + ["linear"] * 12 + ["pstep"] * 12
    monkeypatch.setattr(cl_module, "solve", real)
    for row in table:
        N, p = int(row["horizon"]), int(row["apply"])
        if p > N:
            assert row["status"] == "apply>horizon" and math.isnan(row["excess"])
            continue
        r = closed_loop(system, -1, horizon=N, discount=str(row["discount"]), steps=0, apply=p)
        assert row["status"] == "ok"
        assert row["excess"] == r.average_cost - Fraction(3, 4) and isinstance(row["excess"], Fraction)
        assert row["transient"] == r.transient_performance(25, 2)
        assert (row["transient_length"], row["period"]) == (r.transient_length, r.period)


def test_horizon_sweep_custom_schemes_all_and_infeasible():
    system = FiniteSystem.from_transitions([("a", 0, "b", 1), ("b", 0, "c", 0), ("c", 0, "a", 2), ("c", 1, "d", 0),
                                            ("d", 0, "d", 5)])
    t = horizon_sweep(system, "a", [1, 2, 3], [{"name": "lin", "discount": "linear"}, ("e", HALF, 2)],
                      l_star=Fraction(1), p=3, ties="all")
    assert list(t["status"]) == ["ok"] * 3 + ["apply>horizon", "ok", "ok"]
    assert t[0]["best_excess"] <= t[0]["excess"] <= t[0]["worst_excess"]
    dead = FiniteSystem.from_transitions([("a", 0, "b", 0), ("b", 0, "c", 0), ("c", 0, "a", 0), ("a", 1, "z", -5)],
                                         states=["a", "b", "c", "z"])
    t = horizon_sweep(dead, "a", [1, 2], [("lin", "linear", 1)], l_star=0, p=1)
    assert list(t["status"]) == ["infeasible", "ok"]
    with pytest.raises(ValueError, match="p\\* is unknown"):
        horizon_sweep(system, "a", [3], l_star=1)
    with pytest.raises(ValueError, match="horizons is empty"):
        horizon_sweep(system, "a", [], l_star=1)
    with pytest.raises(TypeError, match="scheme #0"):
        horizon_sweep(system, "a", [1], ["linear"], l_star=1)


# ------------------------------------------------------------------ errors
def test_errors_name_the_offending_item():
    system = motivating_example()
    with pytest.raises(ValueError, match="apply=3 exceeds horizon=2"):
        closed_loop(system, -1, horizon=2, steps=3, apply=3)
    with pytest.raises(ValueError, match="unknown state 7"):
        closed_loop(system, 7, horizon=2, steps=3)
    with pytest.raises(ValueError, match="ties='some'"):
        closed_loop(system, -1, horizon=2, steps=3, ties="some")
    with pytest.raises(ValueError, match="steps=-1"):
        closed_loop(system, -1, horizon=2, steps=-1)
    with pytest.raises(TypeError, match="steps=2.0"):
        closed_loop(system, -1, horizon=2, steps=2.0)
    with pytest.raises(ValueError, match="horizon 2 < horizon=3"):
        closed_loop(system, -1, horizon=3, steps=3, solution=solve(system, 2))
    with pytest.raises(ValueError, match="discount undiscounted but discount=linear"):
        closed_loop(system, -1, horizon=2, steps=3, discount="linear", solution=solve(system, 2, "undiscounted"))
    with pytest.raises(ValueError, match="another system"):
        closed_loop(system, -1, horizon=2, steps=3, solution=solve(motivating_example(Fraction(1, 3)), 2))
    other = FiniteSystem.from_transitions([(-1, 0, 0, 1), (-1, -1, -1, 1), (0, 1, 1, 0), (1, 0, 0, 1)])
    with pytest.raises(ValueError, match="same states and transitions"):
        closed_loop(system, -1, horizon=2, steps=3, switch=(1, other))
    with pytest.raises(TypeError, match="switch="):
        closed_loop(system, -1, horizon=2, steps=3, switch=other)
    with pytest.raises(ValueError, match="float mode but the original is in exact mode"):
        closed_loop(system, -1, horizon=2, steps=3, switch=(1, motivating_example(0.5)))
    r = closed_loop(system, -1, horizon=2, steps=3, l_star=1)
    with pytest.raises(ValueError, match="p is unknown"):
        r.transient_performance()
    with pytest.raises(TypeError, match="float"):
        closed_loop(system, -1, horizon=2, steps=3, l_star=0.5)


def test_infeasibility_names_state_and_time():
    # a -> b -> c -> d, d a dead end: horizon 2 is feasible at a and b, not at c
    system = FiniteSystem.from_transitions([("a", 0, "b", 0), ("b", 0, "c", 0), ("c", 0, "d", 0)],
                                           states=["a", "b", "c", "d"])
    with pytest.raises(ValueError, match="length N=2 from state 'c' reached at time t=2"):
        closed_loop(system, "a", horizon=2, steps=5, l_star=0)
    with pytest.raises(ValueError, match="from state 'c' reached at time t=2"):
        closed_loop(system, "a", horizon=2, steps=5, l_star=0, apply=2)
    with pytest.raises(ValueError, match="from state 'a' reached at time t=0"):
        closed_loop(system, "a", horizon=4, steps=5, l_star=0)
    # ties="all": some selection reaches the infeasible state
    branch = FiniteSystem.from_transitions([("a", 0, "a", 1), ("a", 1, "b", 1), ("b", 0, "c", 0), ("b", 1, "a", 0)],
                                           states=["a", "b", "c"])
    r = closed_loop(branch, "a", horizon=1, steps=3, l_star=0)
    assert r.states == ("a",) * 4
    with pytest.raises(ValueError, match="from state 'c' reached at time t=2"):
        closed_loop(branch, "a", horizon=1, steps=3, l_star=0, ties="all")


@brute_settings(30)
@given(small_systems(dead_ends=True), st.integers(1, 3), st.data())
def test_dead_ends_raise_exactly_when_enumeration_does(system, N, data):
    x0 = data.draw(st.sampled_from(system.states))
    steps = 3 * system.n_states
    try:
        ref = bf_closed_loop(system, system.index(x0), N, "linear", steps)
    except ValueError:
        ref = None
    if ref is None:
        with pytest.raises(ValueError, match="closed loop infeasible"):
            closed_loop(system, x0, horizon=N, steps=steps, l_star=0)
    else:
        assert list(closed_loop(system, x0, horizon=N, steps=steps, l_star=0).positions) == ref


def test_float_mode_random_systems_match_exact():
    rng = np.random.default_rng(1)
    for _ in range(20):
        n = int(rng.integers(2, 7))
        src = np.repeat(np.arange(n), 3)
        tgt = rng.integers(0, n, len(src))
        cost = rng.integers(0, 6, len(src))
        ex = FiniteSystem.from_arrays(src, tgt, cost.astype(object), input=np.tile(np.arange(3), n), exact=True)
        fl = FiniteSystem.from_arrays(src, tgt, cost.astype(float), input=np.tile(np.arange(3), n))
        for N, p in ((3, 1), (4, 2), (5, 5)):
            a = closed_loop(ex, 0, horizon=N, steps=15, apply=p, ties="all")
            b = closed_loop(fl, 0, horizon=N, steps=15, apply=p, ties="all")
            assert a.positions == b.positions
            assert math.isclose(b.average_cost, a.average_cost, abs_tol=1e-12)
            assert math.isclose(b.selections.worst, a.selections.worst, abs_tol=1e-12)
            assert math.isclose(b.l_star, a.l_star, abs_tol=1e-12)


def test_tie_break_all_keeps_both_costs_of_parallel_optimal_blocks():
    # horizon 2, linear: x->a->x costs (1, 2) and x->b->x costs (0, 4) both have J_2 = 2; as 2-step
    # blocks x -> x they cost 3 and 4, so the selections' averages are 3/2 and 2
    system = FiniteSystem.from_transitions([("x", 0, "a", 1), ("x", 1, "b", 0), ("a", 0, "x", 2), ("b", 0, "x", 4)])
    r = closed_loop(system, "x", horizon=2, steps=4, apply=2, ties="all")
    assert r.states == ("x", "a", "x", "a", "x") and r.average_cost == Fraction(3, 2)
    assert (r.selections.best, r.selections.worst) == (Fraction(3, 2), 2)
    assert r.selections.best_cycle == r.selections.worst_cycle == ("x",)
    one = closed_loop(system, "x", horizon=2, steps=4, apply=1, ties="all")
    assert (one.selections.best, one.selections.worst) == (Fraction(3, 2), 2)


def test_feedback_is_solution_policy_in_float_mode():
    # random real costs: the lazily evaluated feedback equals the vectorised Solution.policy(N, k)
    rng = np.random.default_rng(7)
    n = 30
    src = np.repeat(np.arange(n), 4)
    system = FiniteSystem.from_arrays(src, rng.integers(0, n, len(src)), rng.random(len(src)),
                                      input=np.tile(np.arange(4), n))
    for discount in ("linear", "undiscounted", exponential(0.9)):
        sol = solve(system, 12, discount)
        for N, p in ((1, 1), (5, 1), (12, 1), (7, 3), (12, 5)):
            r = closed_loop(system, 0, horizon=N, steps=40, apply=p, solution=sol)
            for t, q in enumerate(r.positions):
                assert q == sol.policy(N, t % p)[system.index(r.states[t])]
            assert r.l_star <= r.average_cost + 1e-12
            assert isinstance(r.average_cost, float)
