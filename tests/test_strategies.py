"""Tests of the public hypothesis strategies :mod:`finite_empc.strategies`.

The generated systems satisfy their options (checked with plain Python over
``system.transitions``, independent of the CSR arrays); the planted
quantities of :func:`dissipative_systems` satisfy eq. (rot_cost) exactly and
Assumption 'Strict dissipativity' with margin >= 1; ``ties=False`` systems
have unique optimal open loops (checked by brute-force enumeration); shrinking
reaches the smallest systems.
"""

import math
from fractions import Fraction

import pytest
from hypothesis import HealthCheck, find, given, settings
from hypothesis import strategies as st
from hypothesis.errors import InvalidArgument

from brute_force import BruteForce, linear
from finite_empc import FiniteSystem
from finite_empc.strategies import dissipative_systems, finite_systems, has_unique_optimal_moves

FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _rows(system):
    rows = {x: [] for x in system.states}
    for x, u, y, c in system.transitions:
        rows[x].append((u, y, c))
    return rows


def _reach(rows, start):
    seen, todo = {start}, [start]
    while todo:
        x = todo.pop()
        for _, y, _ in rows[x]:
            if y not in seen:
                seen.add(y)
                todo.append(y)
    return seen


# ----------------------------------------------------------------- finite_systems
@FAST
@given(st.data())
def test_finite_systems_respect_their_options(data):
    opts = data.draw(st.fixed_dictionaries({
        "min_states": st.integers(2, 3), "max_out_degree": st.integers(1, 3), "dead_ends": st.booleans(),
        "parallel": st.booleans(), "self_loops": st.booleans(), "strongly_connected": st.booleans(),
        "exact": st.sampled_from([True, False]), "max_denominator": st.sampled_from([1, 3]),
    }))
    if opts["strongly_connected"]:
        opts["dead_ends"] = False
    s = data.draw(finite_systems(max_states=5, min_cost=-2, max_cost=4, **opts))
    assert isinstance(s, FiniteSystem)
    assert opts["min_states"] <= s.n_states <= 5
    assert s.states == tuple(range(s.n_states))
    rows = _rows(s)
    for x, row in rows.items():
        assert len(row) <= opts["max_out_degree"]
        if not opts["dead_ends"]:
            assert len(row) >= 1
        heads = [y for _, y, _ in row]
        if not opts["parallel"]:
            assert len(set(heads)) == len(heads)
        if not opts["self_loops"]:
            assert x not in heads
        assert [u for u, _, _ in row] == list(range(len(row)))
        for _, _, c in row:
            assert -2 <= c <= 4
            if opts["exact"]:
                assert isinstance(c, Fraction) and c.denominator <= opts["max_denominator"]
            else:
                assert isinstance(c, float)
    assert s.exact == opts["exact"]
    if opts["strongly_connected"]:
        for x in s.states:
            assert _reach(rows, x) == set(s.states)


@FAST
@given(finite_systems(exact=None, dead_ends=True, min_states=1, max_states=4))
def test_finite_systems_with_dead_ends_are_valid_systems(s):
    assert s.n_transitions >= 1
    assert s.exact in (True, False)


def test_finite_systems_can_produce_dead_ends_parallel_transitions_and_disconnected_systems():
    s = find(finite_systems(dead_ends=True), lambda s: any(len(r) == 0 for r in _rows(s).values()))
    assert any(len(r) == 0 for r in _rows(s).values())
    s = find(finite_systems(), lambda s: any(len({y for _, y, _ in r}) < len(r) for r in _rows(s).values()))
    assert s.n_states == 1 and s.n_transitions == 2  # two self-loops: the smallest parallel pair
    s = find(finite_systems(), lambda s: any(_reach(_rows(s), x) != set(s.states) for x in s.states))
    assert s.n_states == 2


def test_finite_systems_shrink_to_small_systems_and_zero_costs():
    s = find(finite_systems(max_states=8, max_out_degree=3), lambda s: s.n_transitions >= 4)
    assert s.n_states <= 4 and s.n_transitions == 4  # no extra transitions, no extra states
    assert all(c == 0 for *_, c in s.transitions)
    s = find(finite_systems(max_states=8, strongly_connected=True), lambda s: s.n_states >= 4)
    assert s.n_states == 4 and s.n_transitions == 4
    assert [y for _, _, y, _ in s.transitions] == [1, 2, 3, 0]  # shrinks to the identity cycle
    s = find(finite_systems(exact=False), lambda s: max(c for *_, c in s.transitions) > 2.5)
    assert s.n_transitions == 1 and s.transitions[0][3] == 3.0


@pytest.mark.parametrize("kwargs", [
    dict(min_states=3, max_states=2), dict(self_loops=False, min_states=1), dict(max_out_degree=0),
    dict(dead_ends=True, strongly_connected=True, min_out_degree=0), dict(exact="yes"),
    dict(parallel=False, self_loops=False, min_states=2, min_out_degree=2), dict(min_cost=3, max_cost=1),
])
def test_finite_systems_reject_impossible_options(kwargs):
    with pytest.raises(InvalidArgument):
        finite_systems(**kwargs).example()


# ----------------------------------------------------------------- dissipative_systems
def _check_planted(ex):
    s, orbit, lstar, lam = ex.system, ex.orbit, ex.l_star, ex.storage
    p = orbit.period
    assert len(orbit.states) == len(orbit.inputs) == len(orbit.positions) == p
    # the orbit is a feasible p-periodic orbit (Definition 'Optimal periodic orbit')
    rows = _rows(s)
    for k in range(p):
        (y,) = [y for u, y, _ in rows[orbit.states[k]] if u == orbit.inputs[k]]
        assert y == orbit.states[(k + 1) % p]
    # eq. (rot_cost): l = l* + l~ - lambda(x) + lambda(f(x, u)); l~ = 0 on the orbit, >= 1 elsewhere
    on = set(zip(orbit.states, orbit.inputs))
    for x, u, y, c in s.transitions:
        r = ex.rotated_cost[(x, u)]
        if s.exact:
            assert c == lstar + r - lam[x] + lam[y]
        else:
            assert math.isclose(c, lstar + r - lam[x] + lam[y], abs_tol=1e-9)
        assert (r == 0) if (x, u) in on else (r >= 1)
    off = [ex.rotated_cost[(x, u)] for x, u, _, _ in s.transitions if (x, u) not in on]
    assert ex.margin == (min(off) if off else math.inf)
    assert ex.bar_lambda == max(abs(v) for v in lam.values())
    # mean cost along the orbit is l*
    assert sum(s.costs[q] for q in orbit.positions) == pytest.approx(p * lstar) if not s.exact else \
        sum(s.costs[q] for q in orbit.positions) == p * lstar
    # every state reaches the orbit; no dead ends
    for x in s.states:
        assert rows[x]
        assert _reach(rows, x) & set(orbit.states)
    assert orbit.minimal == (len(set(orbit.states)) == p)


@FAST
@given(dissipative_systems(max_states=6))
def test_dissipative_systems_plant_what_they_report(ex):
    _check_planted(ex)
    assert ex.orbit.minimal and ex.unique_up_to == 12
    assert ex.system.exact


@FAST
@given(st.data())
def test_dissipative_systems_options(data):
    period = data.draw(st.integers(1, 3))
    exact = data.draw(st.booleans())
    ties = data.draw(st.booleans())
    ex = data.draw(dissipative_systems(period=period, exact=exact, ties=ties, max_states=5, l_star=Fraction(1, 2),
                                       parallel=False, self_loops=False, max_out_degree=2))
    _check_planted(ex)
    assert ex.orbit.period == period and ex.system.exact == exact and ex.l_star == Fraction(1, 2)
    assert (ex.unique_up_to == 0) == ties
    on = set(ex.orbit.positions)
    for x, row in _rows(ex.system).items():
        extra = [(u, y) for u, y, _ in row if ex.system.position_of(x, u) not in on]
        if not ties:  # ties=True may add parallel copies on purpose
            heads = [y for _, y, _ in row]
            assert len(set(heads)) == len(heads)
        if period > 1:
            assert all(y != x for _, y in extra)


@settings(max_examples=25, deadline=None)
@given(dissipative_systems(max_states=4, max_out_degree=2))
def test_ties_false_means_unique_optimal_open_loops_by_brute_force(ex):
    """Independent check of the uniqueness guarantee (enumeration), horizons 1..4."""
    bf = BruteForce(ex.system.transitions)
    for n in range(1, 5):
        for x in ex.system.states:
            weights = [linear(n, k) for k in range(n)]
            values = sorted(sum(w * c for w, c in zip(weights, costs)) for _, _, costs in bf.sequences(x, n))
            assert len(values) == 1 or values[0] < values[1], (x, n)


def test_ties_true_produces_ties():
    ex = find(dissipative_systems(ties=True), lambda ex: not has_unique_optimal_moves(ex.system, 6))
    assert not has_unique_optimal_moves(ex.system, 6)
    assert ex.unique_up_to == 0


@FAST
@given(dissipative_systems(minimal=False, max_states=5))
def test_non_minimal_orbits(ex):
    _check_planted(ex)
    o = ex.orbit
    assert not o.minimal and o.period >= 2
    assert len(set(o.states)) == o.period - 1  # two cycles through one shared state
    assert len(set(zip(o.states, o.inputs))) == o.period  # distinct pairs: not a repeated lap


def test_dissipative_systems_shrink_to_small_systems_and_simple_costs():
    ex = find(dissipative_systems(period=3, max_states=7), lambda ex: ex.system.n_states >= 5)
    assert ex.system.n_states == 5
    assert ex.l_star == 0
    assert ex.orbit.states == (0, 1, 2)  # identity labelling
    # integer parts of the rotated costs shrink to 1 and of the storage to 0: only the k/997 perturbations remain
    assert all(abs(v) < 1 for v in ex.storage.values())
    assert all(v == 0 or 1 < v < 2 for v in ex.rotated_cost.values())
    ex = find(dissipative_systems(ties=True), lambda ex: True)
    assert ex.system.n_states == 1 and ex.system.transitions == [(0, 0, 0, 0)]


@pytest.mark.parametrize("kwargs", [
    dict(period=0), dict(period=4, max_states=3), dict(period=1, minimal=False), dict(l_star=0.5),
    dict(exact=None), dict(max_rotated_cost=0), dict(min_states=6, max_states=5),
])
def test_dissipative_systems_reject_bad_options(kwargs):
    with pytest.raises(InvalidArgument):
        dissipative_systems(**kwargs).example()


def test_has_unique_optimal_moves_on_the_motivating_example():
    from finite_empc.models import motivating_example

    assert not has_unique_optimal_moves(motivating_example(), 1)  # N = 1 ties at x = -1
    s = FiniteSystem.from_transitions([(0, 0, 0, 1), (0, 1, 1, 0), (1, 0, 0, 0)])
    assert has_unique_optimal_moves(s, 8)
    assert has_unique_optimal_moves(s, 8, discounts=("undiscounted",))
    # from 0, N = 2 undiscounted: 0 -> 0 -> 1 and 0 -> 1 -> 0 both cost 1; N = 1 is unique
    tied = FiniteSystem.from_transitions([(0, 0, 0, 1), (0, 1, 1, 0), (1, 0, 0, 1), (1, 1, 1, 5)])
    assert has_unique_optimal_moves(tied, 1, discounts=("undiscounted",))
    assert not has_unique_optimal_moves(tied, 2, discounts=("undiscounted",))
