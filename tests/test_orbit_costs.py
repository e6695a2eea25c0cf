"""Tests of ``orbit_costs`` (the branch-and-bound kernel :mod:`finite_empc.orbits._closed_walks`).

Two references: a brute-force enumeration of closed walks built on ``brute_force.BruteForce`` (plain transition
lists, no CSR arrays, ``Fraction`` sums), and the reference dense DP ``orbit_costs_reference`` (the implementation
before the kernel). Exact mode: mean costs and walks identical; float mode: mean costs within the tie tolerance.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from brute_force import BruteForce
from hypothesis import given, settings
from hypothesis import strategies as st

from finite_empc.models import economic_growth, harmonic_oscillator, motivating_example
from finite_empc.orbits import optimal_orbit, orbit_costs
from finite_empc.orbits._closed_walks import least_closed_walks
from finite_empc.orbits._closed_walks_reference import orbit_costs_reference
from finite_empc.strategies import finite_systems
from finite_empc.system import FiniteSystem

INF = math.inf


def brute_force(system, P):
    """Per length ``p = 1..P``: ``(least mean cost, walk)`` by enumerating every input sequence.

    The walk follows the documented tie rule: among the least closed walks of
    length ``p``, those whose lowest-index state ``s`` is least, rooted at
    ``s``; of these the one whose CSR positions read backwards (last transition
    first) are lexicographically least. ``(inf, None)`` where no closed walk exists.
    """
    bf = BruteForce(system.transitions, states=system.states)
    idx = {x: i for i, x in enumerate(system.states)}
    out = []
    for p in range(1, P + 1):
        walks = []
        for x in system.states:
            for inputs, states, costs in bf.sequences(x, p):
                if states[-1] != x or any(idx[y] < idx[x] for y in states):
                    continue
                pos = tuple(system.position_of(states[k], inputs[k]) for k in range(p))
                walks.append((sum(costs, Fraction(0)), idx[x], pos))
        if not walks:
            out.append((INF, None))
            continue
        best = min(w[0] for w in walks)
        s = min(w[1] for w in walks if w[0] == best)
        walk = min((w[2] for w in walks if w[0] == best and w[1] == s), key=lambda t: t[::-1])
        out.append((best / p, walk))
    return out


def assert_same_as_reference(system, P):
    got = orbit_costs(system, P)
    ref = orbit_costs_reference(system, P)
    assert got.mean_costs.dtype == ref.mean_costs.dtype
    if system.exact:
        assert list(got.mean_costs) == list(ref.mean_costs)
        assert got.positions == ref.positions
    else:
        tol = got.tolerance + 1e-12
        for a, b in zip(got.mean_costs, ref.mean_costs):
            assert (a == b == INF) or abs(a - b) <= tol
        assert abs(got.tolerance - ref.tolerance) <= 1e-15 * (1 + ref.tolerance)
    check_walks(system, got)
    return got


def check_walks(system, got):
    """Every returned walk is a closed walk of its length starting at its lowest state; its mean is the returned
    one (exactly in exact mode, within ``p`` tie tolerances in float mode, where the trace follows tolerance ties)."""
    a = system.arithmetic
    for p, (m, pos) in enumerate(zip(got.mean_costs, got.positions), start=1):
        if pos is None:
            assert m == INF
            continue
        assert len(pos) == p
        for k in range(p):
            assert system.heads[pos[k]] == system.tails[pos[(k + 1) % p]]
        assert system.tails[pos[0]] == min(system.tails[q] for q in pos)
        mean = sum((Fraction(system.costs[q]) for q in pos), Fraction(0)) / p
        if system.exact:
            assert mean == m
        else:
            assert abs(float(mean) - m) <= p * (a.atol + a.rtol * abs(m)) + 1e-12 * (1 + abs(m))


exact_systems = st.one_of(
    finite_systems(max_states=5, max_out_degree=3, exact=True, min_cost=-3, max_cost=3, max_denominator=3,
                   dead_ends=True),
    finite_systems(max_states=5, max_out_degree=3, exact=True, min_cost=0, max_cost=2, strongly_connected=True),
    finite_systems(min_states=2, max_states=5, max_out_degree=2, exact=True, min_cost=-2, max_cost=2, self_loops=False,
                   parallel=False),
)


@settings(max_examples=100)
@given(exact_systems, st.integers(1, 5))
def test_exact_matches_brute_force_and_reference(system, P):
    got = assert_same_as_reference(system, P)
    for p, (m, walk) in enumerate(brute_force(system, P), start=1):
        assert got.mean_costs[p - 1] == m
        assert got.positions[p - 1] == walk
        if m != INF:
            assert isinstance(got.mean_costs[p - 1], Fraction)


@settings(max_examples=80)
@given(finite_systems(max_states=6, max_out_degree=3, exact=False, min_cost=-3, max_cost=3, dead_ends=True),
       st.integers(1, 6))
def test_float_matches_reference_and_brute_force(system, P):
    got = assert_same_as_reference(system, P)
    for p, (m, _) in enumerate(brute_force(system, min(P, 4)), start=1):
        if m == INF:
            assert got.mean_costs[p - 1] == INF
        else:
            assert abs(got.mean_costs[p - 1] - float(m)) <= got.tolerance + 1e-12


@settings(max_examples=40)
@given(finite_systems(max_states=6, max_out_degree=3, exact=False, costs=st.integers(-3, 3).map(float),
                      dead_ends=True), st.integers(1, 5))
def test_float_with_exact_ties_matches_brute_force(system, P):
    """Integer costs in float mode: sums are exact, so ties are exact and the walks are the brute force's."""
    got = orbit_costs(system, P)
    for p, (m, walk) in enumerate(brute_force(system, P), start=1):
        assert got.mean_costs[p - 1] == (float(m) if m != INF else INF)
        assert got.positions[p - 1] == walk


def test_random_systems_with_parallel_transitions_and_several_components():
    rng = np.random.default_rng(2024)
    for trial in range(90):
        n = int(rng.integers(1, 10))
        E = int(rng.integers(1, 3 * n + 1))
        src, dst = rng.integers(0, n, E), rng.integers(0, n, E)
        if trial % 3 == 0:
            cost = np.array([Fraction(int(c), int(d)) for c, d in zip(rng.integers(-4, 5, E), rng.integers(1, 4, E))],
                            dtype=object)
            s = FiniteSystem.from_arrays(src, dst, cost, input=np.arange(E), n_states=n, exact=True)
        elif trial % 3 == 1:
            s = FiniteSystem.from_arrays(src, dst, rng.integers(-4, 5, E).astype(float), input=np.arange(E),
                                         n_states=n)
        else:
            s = FiniteSystem.from_arrays(src, dst, rng.random(E) * 6 - 2, input=np.arange(E), n_states=n)
        assert_same_as_reference(s, int(rng.integers(1, 10)))


@pytest.mark.parametrize("spacing, P", [(0.2, 60), (0.1, 100)])
def test_oscillator_grids_match_reference(spacing, P):
    s = harmonic_oscillator(spacing=spacing, orbit_points=False)
    got = assert_same_as_reference(s, P)
    finite = got.mean_costs[np.isfinite(got.mean_costs)]
    assert abs(finite.min() - optimal_orbit(s).l_star) <= 1e-12


def test_exact_grid_matches_reference():
    s = harmonic_oscillator(spacing=0.2, orbit_points=False)
    e = FiniteSystem.from_arrays(s.tails, s.heads, np.array([Fraction(c).limit_denominator(10**4) for c in s.costs],
                                                            dtype=object), input=np.arange(s.n_transitions),
                                 n_states=s.n_states, exact=True)
    assert_same_as_reference(e, 14)


def test_zero_tie_tolerance_grid_matches_reference():
    s = economic_growth(first_step=1e-3, ratio=1.5)
    assert s.arithmetic.atol == 0 and s.arithmetic.rtol == 0
    assert_same_as_reference(s, 25)


def test_motivating_example_and_edge_cases():
    got = least_closed_walks(motivating_example(), 6)
    assert list(got.mean_costs) == [1, Fraction(3, 4), 1, Fraction(3, 4), 1, Fraction(3, 4)]
    assert got.positions[1] == (2, 3) and got.positions[3] == (2, 3, 2, 3)
    assert got.tolerance == 0
    dag = FiniteSystem.from_transitions([(0, 0, 1, 1), (1, 0, 2, 2)])
    got = least_closed_walks(dag, 3)
    assert list(got.mean_costs) == [INF] * 3 and got.positions == [None] * 3 and got.tolerance == 0
    two = FiniteSystem.from_transitions([(0, 0, 1, 1), (1, 0, 0, 2)])       # bipartite: no odd closed walk
    got = least_closed_walks(two, 5)
    assert [str(m) for m in got.mean_costs] == ["inf", "3/2", "inf", "3/2", "inf"]
    assert got.positions[3] == (0, 1, 0, 1)


def test_given_orbit_is_used_and_work_is_reported():
    s = harmonic_oscillator(spacing=0.2, orbit_points=False)
    a = least_closed_walks(s, 12)
    b = least_closed_walks(s, 12, orbit=optimal_orbit(s))
    assert list(a.mean_costs) == list(b.mean_costs) and a.positions == b.positions
    for key in ("candidates", "starts", "landmarks", "cuts", "t_total"):
        assert key in a.stats
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ValueError, match="max_period"):
            orbit_costs(s, bad)
    with pytest.raises(TypeError, match="system"):
        orbit_costs("not a system", 3)


def _least_walks_inside(g, c, dead, L):
    """``W[m][v, s]``: least reduced cost (global ``r``, Fractions) of a walk of ``m`` transitions from ``v`` to ``s``
    among the states ``>= c`` that are alive in ``G_c``, for ``m = 0..L`` (plain dynamic programming over lengths)."""
    edges = [(int(t), int(h), g.red[e]) for e, (t, h) in enumerate(zip(g.tails, g.heads))
             if t >= c and h >= c and not dead[t] and not dead[h]]
    n = g.N
    W = [{(v, v): Fraction(0) for v in range(c, n) if not dead[v]}]
    for _ in range(L):
        nxt = {}
        for (v, s), val in W[-1].items():
            for t, h, r in edges:
                if h == v:                                   # prepend the transition t -> v
                    key = (t, s)
                    if key not in nxt or val + r < nxt[key]:
                        nxt[key] = val + r
        W.append(nxt)
    return W


@settings(max_examples=40, deadline=None)
@given(finite_systems(min_states=4, max_states=8, max_out_degree=3, exact=True, min_cost=-3, max_cost=3,
                      max_denominator=2, strongly_connected=True))
def test_cut_landmark_bounds_never_exceed_a_walk(system):
    """The bounds that prune the search: per cut ``c``, its residue landmark bound plus its cut part
    (``m mu_c + delta_c(v) - delta_c(s)``) is at most the reduced cost of every walk of length ``m`` from ``v`` to
    ``s`` inside ``G_c`` (exact, no tolerance), and a start's bound is at most every closed walk through it there."""
    from finite_empc.orbits._walk_bounds import _Cuts, _cut_landmarks, _landmark_lb, _Local, _residues

    orbit = optimal_orbit(system)
    g = _Local(system, orbit)
    q = _residues(len(orbit.positions))
    cyc = np.searchsorted(g.states, system.tails[np.asarray(orbit.positions, dtype=np.intp)])
    cuts = _Cuts(g, int(cyc.min()))
    db, df, _ = _cut_landmarks(g, cuts, q)
    L = q * g.N + q
    for i, c in enumerate(cuts.starts):
        mu = cuts.mu[i]
        if mu == INF:
            continue
        dead, delta = cuts.dead[i], cuts.delta[i]
        W = _least_walks_inside(g, c, dead, L)
        pairs = sorted({pair for Wm in W[1:] for pair in Wm})
        if not pairs:
            continue
        v = np.array([p[0] for p in pairs], dtype=np.intp)
        s = np.array([p[1] for p in pairs], dtype=np.intp)
        lb = _landmark_lb(db, df, s, v, q, object, which=np.full(len(pairs), i))
        for m in range(1, L + 1):
            for k, pair in enumerate(pairs):
                if pair in W[m]:
                    bound = lb[k, m % q] + m * mu + delta[pair[0]] - delta[pair[1]]
                    assert bound <= W[m][pair], (c, pair, m)
