"""Tests of finite_empc.orbits against brute force (networkx cycles, closed-walk enumeration)."""

import itertools
import math
from fractions import Fraction

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from finite_empc.arithmetic import Arithmetic
from finite_empc.models import motivating_example
from finite_empc.orbits import Orbit, optimal_orbit, orbit_costs
from finite_empc.system import FiniteSystem


# ------------------------------------------------------------------ systems
@st.composite
def systems(draw, max_states=5, max_out=3, exact=True, fractions=True):
    """Small random systems: self-loops, parallel transitions, dead ends, several components."""
    n = draw(st.integers(1, max_states))
    cost = st.integers(-3, 3)
    if fractions:
        cost = st.one_of(cost, st.fractions(-3, 3, max_denominator=4))
    transitions = []
    for x in range(n):
        for u in range(draw(st.integers(0, max_out))):
            transitions.append((x, u, draw(st.integers(0, n - 1)), draw(cost)))
    if not transitions:
        transitions.append((0, 0, 0, draw(cost)))
    return FiniteSystem.from_transitions(transitions, states=list(range(n)), exact=exact)


def simple_cycles(system, nodes=None):
    """All simple cycles as lists of CSR positions (parallel transitions expanded)."""
    G = nx.DiGraph()
    G.add_nodes_from(range(system.n_states))
    par = {}
    for p in range(system.n_transitions):
        t, h = int(system.tails[p]), int(system.heads[p])
        if nodes is not None and (t not in nodes or h not in nodes):
            continue
        par.setdefault((t, h), []).append(p)
        G.add_edge(t, h)
    out = []
    for cyc in nx.simple_cycles(G):
        pairs = [(cyc[k], cyc[(k + 1) % len(cyc)]) for k in range(len(cyc))]
        for choice in itertools.product(*(par[e] for e in pairs)):
            out.append(list(choice))
    return out


def mean(system, positions):
    return Fraction(sum(Fraction(system.costs[p]) for p in positions), len(positions))


def reachable(system, x0):
    G = nx.DiGraph()
    G.add_nodes_from(range(system.n_states))
    G.add_edges_from(zip(system.tails.tolist(), system.heads.tolist()))
    return nx.descendants(G, x0) | {x0}


def closed_walks(system, p):
    """Every closed walk of exactly p transitions, as position tuples."""
    out = []
    for s in range(system.n_states):
        stack = [(s, ())]
        while stack:
            v, walk = stack.pop()
            if len(walk) == p:
                if v == s:
                    out.append(walk)
                continue
            for q in range(system.indptr[v], system.indptr[v + 1]):
                stack.append((int(system.heads[q]), walk + (q,)))
    return out


def check_orbit_is_walk(system, orb):
    pos = list(orb.positions)
    assert orb.period == len(pos) == len(orb.states) == len(orb.inputs) >= 1
    for k, p in enumerate(pos):
        assert system.states[system.tails[p]] == orb.states[k]
        assert system.inputs[p] == orb.inputs[k]
        assert system.heads[p] == system.tails[pos[(k + 1) % len(pos)]]
    assert orb.minimal == (len(set(orb.states)) == len(orb.states))
    # phase convention: the lap starts at its lowest-index state
    assert system.index(orb.states[0]) == min(system.index(x) for x in orb.states)


def check_certificate(system, orb):
    lstar = Fraction(orb.l_star)
    cons = orb.considered
    for p in range(system.n_transitions):
        t, h = int(system.tails[p]), int(system.heads[p])
        if not (cons[t] and cons[h]):
            assert not orb.critical[p]
            continue
        x, y = system.states[t], system.states[h]
        r = Fraction(system.costs[p]) - lstar + Fraction(orb.potential[x]) - Fraction(orb.potential[y])
        assert r >= 0
        assert orb.critical[p] == (r == 0)
    for p in orb.positions:
        assert orb.critical[p]


# ------------------------------------------------------------------ properties (exact)
@settings(max_examples=150)
@given(systems())
def test_howard_matches_simple_cycles(system):
    cycles = simple_cycles(system)
    if not cycles:
        with pytest.raises(ValueError, match="no cycle"):
            optimal_orbit(system)
        return
    lstar = min(mean(system, c) for c in cycles)
    orb = optimal_orbit(system)
    assert isinstance(orb.l_star, Fraction)
    assert orb.l_star == lstar
    assert mean(system, orb.positions) == lstar
    check_orbit_is_walk(system, orb)
    assert orb.minimal
    check_certificate(system, orb)
    # unique up to phase iff exactly one optimal simple cycle
    optimal = [c for c in cycles if mean(system, c) == lstar]
    assert orb.unique == (len(optimal) == 1)
    if orb.unique:
        assert set(optimal[0]) == set(orb.positions)


@settings(max_examples=100)
@given(systems(), st.data())
def test_reachable_from_restricts(system, data):
    x0 = data.draw(st.integers(0, system.n_states - 1))
    nodes = reachable(system, x0)
    cycles = simple_cycles(system, nodes)
    if not cycles:
        with pytest.raises(ValueError, match="no cycle reachable from"):
            optimal_orbit(system, reachable_from=x0)
        return
    lstar = min(mean(system, c) for c in cycles)
    for method in ("howard", "karp"):
        orb = optimal_orbit(system, reachable_from=x0, method=method)
        assert orb.l_star == lstar
        assert all(system.index(x) in nodes for x in orb.states)
        assert set(np.flatnonzero(orb.considered)) <= nodes
        check_certificate(system, orb)


@settings(max_examples=150)
@given(systems(max_states=6))
def test_karp_agrees_with_howard(system):
    if not simple_cycles(system):
        with pytest.raises(ValueError):
            optimal_orbit(system, method="karp")
        return
    h = optimal_orbit(system)
    k = optimal_orbit(system, method="karp")
    assert h.l_star == k.l_star
    assert h.unique == k.unique
    check_certificate(system, k)
    check_orbit_is_walk(system, k)
    if h.unique:
        assert h.positions == k.positions  # the same lap, the same phase


@settings(max_examples=60)
@given(systems(max_states=4, max_out=3))
def test_orbit_costs_brute_force(system):
    P = 4
    oc = orbit_costs(system, P)
    assert list(oc.periods) == [1, 2, 3, 4]
    for p in range(1, P + 1):
        walks = closed_walks(system, p)
        got = oc.at_period(p)
        if not walks:
            assert got == math.inf and oc.walks[p - 1] is None
            continue
        assert isinstance(got, Fraction)
        assert got == min(mean(system, w) for w in walks)
        pos = oc.positions[p - 1]
        assert len(pos) == p and mean(system, pos) == got
        for k in range(p):
            assert system.heads[pos[k]] == system.tails[pos[(k + 1) % p]]
        assert oc.walks[p - 1][0] == tuple(system.states[system.tails[q]] for q in pos)


@settings(max_examples=60)
@given(systems(max_states=5))
def test_min_orbit_costs_is_lstar(system):
    n = system.n_states
    oc = orbit_costs(system, n)
    finite = [v for v in oc.mean_costs if v != math.inf]
    if not simple_cycles(system):
        assert not finite
        return
    assert min(finite) == optimal_orbit(system).l_star
    assert oc.at_period(oc.best_period) == min(finite)


@settings(max_examples=60)
@given(systems(fractions=False))
def test_float_agrees_with_exact(system):
    if not simple_cycles(system):
        return
    fs = FiniteSystem.from_transitions(system.transitions, states=list(system.states), exact=False)
    e, f = optimal_orbit(system), optimal_orbit(fs)
    fk = optimal_orbit(fs, method="karp")
    assert isinstance(f.l_star, float)
    assert abs(f.l_star - float(e.l_star)) < 1e-9
    assert abs(fk.l_star - float(e.l_star)) < 1e-9
    assert f.unique == e.unique
    if e.unique:
        assert f.positions == e.positions
    assert np.allclose(np.asarray(orbit_costs(fs, 3).mean_costs, dtype=float),
                       np.asarray(orbit_costs(system, 3).mean_costs, dtype=float))


def test_hundreds_of_random_systems_howard_karp_exact_and_float():
    rng = np.random.default_rng(12345)
    checked = 0
    for trial in range(400):
        n = int(rng.integers(1, 9))
        E = int(rng.integers(1, 3 * n + 1))
        src = rng.integers(0, n, E)
        dst = rng.integers(0, n, E)
        inp = np.arange(E)  # distinct inputs: parallel transitions and self-loops allowed
        cost = rng.integers(-4, 5, E)
        for exact in (True, False):
            s = FiniteSystem.from_arrays(src, dst, cost if exact else cost.astype(float), input=inp, n_states=n)
            try:
                h = optimal_orbit(s)
            except ValueError:
                with pytest.raises(ValueError):
                    optimal_orbit(s, method="karp")
                continue
            k = optimal_orbit(s, method="karp")
            assert h.l_star == k.l_star if exact else abs(h.l_star - k.l_star) < 1e-9
            assert h.unique == k.unique
            if h.unique:
                assert h.positions == k.positions
            checked += 1
    assert checked > 300


# ------------------------------------------------------------------ examples
def test_motivating_example():
    s = motivating_example()
    for method in ("howard", "karp"):
        orb = optimal_orbit(s, method=method)
        assert orb.l_star == Fraction(3, 4)
        assert orb.period == 2
        assert orb.pairs == ((0, 1), (1, 0))
        assert orb.states == (0, 1) and orb.inputs == (1, 0)
        assert orb.minimal and orb.unique
        assert orb.positions == (s.position_of(0, 1), s.position_of(1, 0))
        check_certificate(s, orb)
    # the orbit reachable from -1 is the same; from 1 too
    assert optimal_orbit(s, reachable_from=1).pairs == ((0, 1), (1, 0))
    # float mode
    fs = motivating_example(0.5)
    f = optimal_orbit(fs)
    assert f.l_star == pytest.approx(0.75) and f.pairs == ((0, 1), (1, 0))


def test_negated_costs_give_maximum_mean_cycle():
    s = motivating_example()
    neg = FiniteSystem.from_arrays(s.tails, s.heads, np.array([-c for c in s.costs], dtype=object),
                                   input=s.inputs, labels=s.states)
    orb = optimal_orbit(neg)
    assert orb.l_star == -1 and orb.pairs in (((-1, -1),),)  # self-loop at -1 (mean 1) beats 3/4
    negf = FiniteSystem.from_arrays(s.tails, s.heads, -np.asarray(s.costs, dtype=float), input=s.inputs,
                                    labels=s.states)
    assert optimal_orbit(negf).l_star == -1.0


def test_ties_two_optimal_orbits():
    # two self-loops of cost 0 and a 2-cycle of mean 0: three optimal orbits
    s = FiniteSystem.from_transitions([("a", 0, "a", 0), ("a", 1, "b", 1), ("b", 0, "a", -1), ("b", 1, "b", 0)])
    orb = optimal_orbit(s)
    assert orb.l_star == 0 and not orb.unique
    assert orb.critical.all()
    assert orb.pairs == (("a", 0),)  # lowest-index core state, first-listed core transition
    assert optimal_orbit(s, method="karp").l_star == 0


def test_parallel_transitions_are_distinct_orbits():
    s = FiniteSystem.from_transitions([(0, "u", 1, 1), (0, "v", 1, 1), (1, 0, 0, 1)])
    orb = optimal_orbit(s)
    assert orb.l_star == 1 and orb.inputs == ("u", 0) and not orb.unique
    s2 = FiniteSystem.from_transitions([(0, "u", 1, 1), (0, "v", 1, 2), (1, 0, 0, 1)])
    o2 = optimal_orbit(s2)
    assert o2.unique and o2.inputs == ("u", 0)


def test_dead_ends_and_components():
    # 0 -> 1 -> 2 (dead end); 3 <-> 4 cycle; 5 self-loop cheap but only reachable from 5
    s = FiniteSystem.from_transitions([
        (0, 0, 1, -10), (1, 0, 2, -10), (0, 1, 3, 0), (3, 0, 4, 2), (4, 0, 3, 2), (5, 0, 5, 1)])
    orb = optimal_orbit(s)
    assert orb.l_star == 1 and orb.states == (5,)
    assert not orb.considered[s.index(2)] and not orb.considered[s.index(1)]
    assert optimal_orbit(s, reachable_from=0).states == (3, 4)
    with pytest.raises(ValueError, match="no cycle reachable from 1"):
        optimal_orbit(s, reachable_from=1)


def test_errors():
    s = FiniteSystem.from_transitions([(0, 0, 1, 1)])
    with pytest.raises(ValueError, match="no cycle"):
        optimal_orbit(s)
    with pytest.raises(ValueError, match="method='bellman'"):
        optimal_orbit(motivating_example(), method="bellman")
    with pytest.raises(ValueError, match="unknown state 7"):
        optimal_orbit(motivating_example(), reachable_from=7)
    with pytest.raises(TypeError, match="FiniteSystem"):
        optimal_orbit("not a system")
    with pytest.raises(ValueError, match="max_period"):
        orbit_costs(motivating_example(), 0)
    with pytest.raises(ValueError, match="outside"):
        orbit_costs(motivating_example(), 2).at_period(3)


def test_orbit_is_frozen_and_hashable():
    orb = optimal_orbit(motivating_example())
    assert isinstance(orb, Orbit)
    with pytest.raises(AttributeError):
        orb.period = 3
    hash(orb)
    assert orb == optimal_orbit(motivating_example())
    with pytest.raises(ValueError):
        orb.critical[0] = True


def test_long_chain_and_big_float_system():
    # a long chain into a cycle exercises the pruning rounds and deep policy trees
    n = 3000
    src = np.concatenate([np.arange(n - 1), [n - 1, n - 1]])
    dst = np.concatenate([np.arange(1, n), [n - 1, 0]])
    cost = np.concatenate([np.zeros(n - 1), [1.0, 0.0]])
    s = FiniteSystem.from_arrays(src, dst, cost, input=np.concatenate([np.zeros(n - 1, int), [0, 1]]))
    orb = optimal_orbit(s)
    assert orb.l_star == 0.0 and orb.period == n
    assert optimal_orbit(s, method="karp").period == n
    # random float system: Howard vs Karp
    rng = np.random.default_rng(0)
    m, d = 400, 4
    s = FiniteSystem.from_arrays(np.repeat(np.arange(m), d), rng.integers(0, m, m * d), rng.random(m * d),
                                 input=np.tile(np.arange(d), m))
    h, k = optimal_orbit(s), optimal_orbit(s, method="karp")
    assert abs(h.l_star - k.l_star) < 1e-12
    if h.unique:
        assert h.positions == k.positions


def test_orbit_costs_motivating_and_multi_lap():
    oc = orbit_costs(motivating_example(), 6)
    assert list(oc.mean_costs) == [1, Fraction(3, 4), 1, Fraction(3, 4), 1, Fraction(3, 4)]
    assert oc.walks[3] == ((0, 1, 0, 1), (1, 0, 1, 0))
    assert oc.best_period == 2
    # no closed walk of odd length in a bipartite 2-cycle
    s = FiniteSystem.from_transitions([(0, 0, 1, 1), (1, 0, 0, 2)])
    oc = orbit_costs(s, 3)
    assert oc.mean_costs[0] == math.inf and oc.mean_costs[1] == Fraction(3, 2) and oc.walks[2] is None


# ------------------------------------------------------------------ blocked kernels, memory, tolerances
@settings(max_examples=60)
@given(systems(max_states=7, max_out=4))
def test_tiny_blocks_give_the_same_answer(system):
    """Row blocks of 1-3 transitions and sort blocks of 2 edges: the same exact answer as one block."""
    from finite_empc import block_sizes

    if not simple_cycles(system):
        return
    ref = optimal_orbit(system)
    for block in (1, 3):
        with block_sizes(rows=block, sort=2):
            for x0 in (None, system.states[0]):
                try:
                    want = ref if x0 is None else None
                    got = optimal_orbit(system, reachable_from=x0)
                except ValueError:
                    continue
                if want is not None:
                    assert got.positions == want.positions and got.unique == want.unique
                    assert np.array_equal(got.critical, want.critical)
                check_certificate(system, got)


@settings(max_examples=60)
@given(st.integers(1, 30), st.integers(0, 60), st.integers(0, 10**6))
def test_pred_csr_matches_argsort(n, E, seed):
    from finite_empc import block_sizes
    from finite_empc._csr import predecessors

    rng = np.random.default_rng(seed)
    src = rng.integers(0, n, E).astype(np.int32)
    dst = rng.integers(0, n, E).astype(np.int32)
    keep = rng.random(E) < 0.7
    with block_sizes(sort=4):
        for k in (None, keep):
            ptr, s_by_d = predecessors(n, src, dst, k)
            sel = np.ones(E, bool) if k is None else k
            order = np.argsort(dst[sel], kind="stable")
            assert s_by_d.dtype == np.int32
            assert np.array_equal(s_by_d, src[sel][order])
            assert np.array_equal(np.diff(ptr), np.bincount(dst[sel], minlength=n))


def test_graph_shares_the_system_arrays_when_nothing_is_pruned():
    from finite_empc.orbits._graph import _compress

    s = FiniteSystem.from_arrays([0, 0, 1, 2], [1, 2, 0, 0], [1.0, 2.0, 3.0, 4.0])
    g = _compress(s, np.ones(s.n_states, dtype=bool))
    assert g.heads is s.heads and g.costs is s.costs and g.identity
    g = _compress(s, np.array([True, True, False]))
    assert not g.identity and g.heads.dtype == np.int32 and list(g.position(np.arange(len(g.heads)))) == [0, 2]


def test_zero_tie_tolerance_float_system_converges():
    """Tie tolerance 0 (only equal floats tie): Howard's own tolerance stops it, no cycling on round-off."""
    from finite_empc.models import economic_growth

    s = economic_growth(first_step=1e-4, ratio=1.3)
    assert s.arithmetic.atol == 0 and s.arithmetic.rtol == 0
    loops = s.costs[s.heads == s.tails]
    for method in ("howard", "karp"):
        orb = optimal_orbit(s, method=method)
        assert orb.period == 1  # the optimal steady state
        assert abs(orb.l_star - loops.min()) <= 1e-12 * (1 + abs(loops.min()))
    # random float costs of mixed magnitudes with a zero tolerance, against the exact answer
    rng = np.random.default_rng(7)
    for trial in range(20):
        n, d = 60, 4
        src, dst = np.repeat(np.arange(n), d), rng.integers(0, n, n * d)
        cost = rng.random(n * d) * 10.0 ** rng.integers(-3, 4) + 1e3 * rng.integers(0, 2)
        fs = FiniteSystem.from_arrays(src, dst, cost, input=np.tile(np.arange(d), n))
        fs.arithmetic = Arithmetic(False, 0.0, 0.0)  # only equal floats tie
        ex = FiniteSystem.from_arrays(src, dst, np.array([Fraction(float(c)) for c in cost], dtype=object),
                                      input=np.tile(np.arange(d), n), exact=True)
        f, e = optimal_orbit(fs), optimal_orbit(ex)
        assert abs(f.l_star - float(e.l_star)) <= 1e-12 * (1 + np.abs(cost).max())


def test_howard_tolerance_is_documented():
    import finite_empc.orbits as orbits

    for name in ("HOWARD_ATOL", "HOWARD_RTOL", "CERT_ATOL", "CERT_RTOL"):
        assert name in orbits.__doc__


def test_best_period_ignores_float_round_off():
    """Laps of one optimal cycle have equal means; float sums may differ in the last ulp."""
    costs = [0.1, 0.2, 0.3]
    s = FiniteSystem.from_arrays([0, 1, 2], [1, 2, 0], costs, exact=False)
    oc = orbit_costs(s, 12)
    vals = [oc.at_period(p) for p in (3, 6, 9, 12)]
    assert max(vals) - min(vals) < 1e-15
    assert oc.best_period == 3
    assert oc.tolerance > 0
    assert orbit_costs(FiniteSystem.from_arrays([0, 1, 2], [1, 2, 0], [1, 2, 3]), 6).tolerance == 0
