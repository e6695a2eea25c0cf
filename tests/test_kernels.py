"""Tests of the private kernels: :mod:`finite_empc._csr`, :mod:`finite_empc._args`, :mod:`finite_empc._performance`.

The vectorised CSR and graph kernels are compared with plain Python
references (loops over rows, breadth-first searches over adjacency lists,
repeated removal of dead ends) on random graphs, including the empty graph,
self-loops, parallel edges and isolated states, and under tiny block sizes.
The validators are checked for the exact words of their messages; the
performance formulas against direct sums of an eventually periodic cost
sequence, exactly with ``Fraction``.
"""

import math
import re
from fractions import Fraction
from itertools import pairwise
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import finite_empc
from finite_empc import FiniteSystem, _csr, optimal_orbit
from finite_empc._args import (TIES, check_choice, check_count, check_horizon, check_horizons, check_int,
                               check_positive, resolve_l_star)
from finite_empc._csr import (block_sizes, first_per_row, predecessors, prune, reachable, rotated, row_blocks,
                              row_min, row_pointer, segment_min, segments, steps_to)
from finite_empc._performance import accumulated_cost, average_cost, transient_performance
from finite_empc.arithmetic import Arithmetic
from finite_empc.errors import InfeasibleError
from finite_empc.models import motivating_example

EXACT = Arithmetic(True)
FLOAT = Arithmetic(False)
INF = math.inf
DEFAULT_SIZES = {"rows": 1 << 16, "sort": 1 << 20}


def small_fractions(lo=-5, hi=5, den=6):
    """Fractions p/q with |p/q| <= max(|lo|, |hi|) (faster to draw than st.fractions)."""
    return st.builds(lambda p, q: Fraction(p, q), st.integers(lo * den, hi * den), st.integers(1, den))


def obj(values):
    out = np.empty(len(values), dtype=object)
    out[:] = list(values)
    return out


# ------------------------------------------------------------------ random graphs
@st.composite
def csr_graphs(draw, min_states=0, max_states=7, max_degree=4):
    """``(indptr, heads)``: rows of 0..max_degree edges to any state (self-loops, parallel edges, empty rows)."""
    n = draw(st.integers(min_states, max_states))
    degrees = [draw(st.integers(0, max_degree)) for _ in range(n)]
    heads = [draw(st.integers(0, n - 1)) for _ in range(sum(degrees))]
    indptr = np.zeros(n + 1, dtype=np.intp)
    np.cumsum(degrees, out=indptr[1:])
    return indptr, np.asarray(heads, dtype=np.int32)


@st.composite
def edge_lists(draw, min_states=0, max_states=8, max_edges=16):
    """``(n, src, dst)``: an edge list in any order (int32, as the systems' arrays)."""
    n = draw(st.integers(min_states, max_states))
    if n == 0:
        return 0, np.empty(0, dtype=np.int32), np.empty(0, dtype=np.int32)
    edges = draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), max_size=max_edges))
    src = np.asarray([e[0] for e in edges], dtype=np.int32)
    dst = np.asarray([e[1] for e in edges], dtype=np.int32)
    return n, src, dst


block_choices = st.sampled_from([None, 1, 2, 3, 5])


def sizes(sort=None, rows=None):
    return block_sizes(rows=rows, sort=sort)


def ref_rows(indptr):
    return [list(range(indptr[i], indptr[i + 1])) for i in range(len(indptr) - 1)]


# ------------------------------------------------------------------ block_sizes
def test_block_sizes_defaults_and_export():
    assert _csr._SIZES == DEFAULT_SIZES
    assert finite_empc.block_sizes is block_sizes


def test_block_sizes_sets_and_restores():
    with block_sizes(rows=3) as got:
        assert got == {"rows": 3, "sort": DEFAULT_SIZES["sort"]}
        assert _csr._SIZES == got
        got["rows"] = 99  # the yielded dict is a copy
        assert _csr._SIZES["rows"] == 3
        with block_sizes(sort=2) as inner:
            assert inner == {"rows": 3, "sort": 2}
        assert _csr._SIZES == {"rows": 3, "sort": DEFAULT_SIZES["sort"]}
    assert _csr._SIZES == DEFAULT_SIZES
    with block_sizes() as got:
        assert got == DEFAULT_SIZES
    with block_sizes(rows=np.int64(7), sort=1) as got:
        assert got == {"rows": 7, "sort": 1} and type(got["rows"]) is int
    assert _csr._SIZES == DEFAULT_SIZES


def test_block_sizes_restores_after_an_exception():
    with pytest.raises(RuntimeError, match="boom"), block_sizes(rows=1, sort=1):
        assert _csr._SIZES == {"rows": 1, "sort": 1}
        raise RuntimeError("boom")
    assert _csr._SIZES == DEFAULT_SIZES


@pytest.mark.parametrize("kw, kind, msg", [
    ({"rows": 0}, ValueError, "rows=0: expected an int >= 1"),
    ({"sort": -3}, ValueError, "sort=-3: expected an int >= 1"),
    ({"rows": 1.5}, TypeError, "rows=1.5: expected an int >= 1"),
    ({"sort": True}, TypeError, "sort=True: expected an int >= 1"),
    ({"rows": "8"}, TypeError, "rows='8': expected an int >= 1"),
    ({"rows": 5, "sort": 0}, ValueError, "sort=0: expected an int >= 1"),  # rows was already set: undone
])
def test_block_sizes_validates_and_leaves_sizes_alone(kw, kind, msg):
    with pytest.raises(kind, match=re.escape(msg)), block_sizes(**kw):
        pytest.fail("the body must not run")
    assert _csr._SIZES == DEFAULT_SIZES


# ------------------------------------------------------------------ segment_min / row_min
values_float = st.one_of(st.integers(-20, 20).map(float), st.just(INF))
values_exact = st.one_of(st.integers(-20, 20), small_fractions(), st.just(INF))


@given(g=csr_graphs(), data=st.data(), exact=st.booleans())
def test_row_min_and_segment_min_match_a_loop(g, data, exact):
    indptr, _ = g
    E = int(indptr[-1])
    vals = data.draw(st.lists(values_exact if exact else values_float, min_size=E, max_size=E))
    cand = obj(vals) if exact else np.asarray(vals, dtype=np.float64)
    rows = ref_rows(indptr)
    got = row_min(indptr, cand)
    assert got.dtype == cand.dtype and got.shape == (len(rows),)
    assert got.tolist() == [min(vals[p] for p in r) if r else INF for r in rows]
    got = row_min(indptr, cand, fill=-99)
    assert got.tolist() == [min(vals[p] for p in r) if r else -99 for r in rows]
    # segment_min leaves the entries of empty rows as they are
    out = np.full(len(rows), 12345, dtype=cand.dtype)
    res = segment_min(indptr, cand, out)
    assert res is out
    assert out.tolist() == [min(vals[p] for p in r) if r else 12345 for r in rows]


@given(g=csr_graphs(min_states=1), data=st.data())
def test_segment_min_on_a_block_of_rows(g, data):
    """The way dp.py uses it: a slice of the row pointer shifted to 0 and the block's candidates only."""
    indptr, _ = g
    n = len(indptr) - 1
    E = int(indptr[-1])
    cand = np.asarray(data.draw(st.lists(st.integers(-9, 9), min_size=E, max_size=E)), dtype=np.int64)
    r0 = data.draw(st.integers(0, n))
    r1 = data.draw(st.integers(r0, n))
    lo, hi = indptr[r0], indptr[r1]
    out = np.full(r1 - r0, 77, dtype=np.int64)
    segment_min(indptr[r0:r1 + 1] - lo, cand[lo:hi], out)
    assert out.tolist() == row_min(indptr, cand, fill=77)[r0:r1].tolist()


@given(g=csr_graphs(), data=st.data(), m=st.integers(1, 3))
def test_row_min_per_column(g, data, m):
    indptr, _ = g
    E = int(indptr[-1])
    cand = np.asarray(data.draw(st.lists(st.lists(st.integers(-9, 9), min_size=m, max_size=m), min_size=E,
                                         max_size=E)), dtype=np.int64).reshape(E, m)
    got = row_min(indptr, cand, fill=100)
    assert got.shape == (len(indptr) - 1, m) and got.dtype == np.int64
    for i, r in enumerate(ref_rows(indptr)):
        for j in range(m):
            assert got[i, j] == (min(cand[p, j] for p in r) if r else 100)


# ------------------------------------------------------------------ row_blocks, segments, first_per_row, row_pointer
def ref_row_blocks(indptr, block):
    n, E = len(indptr) - 1, int(indptr[-1])
    cuts = {0, n}
    for t in range(block, E, block):
        cuts.add(max(r for r in range(n + 1) if indptr[r] <= t))
    return sorted(cuts)


@given(g=csr_graphs(max_states=10), block=st.integers(1, 12))
def test_row_blocks(g, block):
    indptr, _ = g
    n = len(indptr) - 1
    cuts = row_blocks(indptr, block).tolist()
    assert cuts == ref_row_blocks(indptr, block)
    assert cuts[0] == 0 and cuts[-1] == n
    assert all(a < b for a, b in pairwise(cuts))  # rows never split, no empty block
    for a, b in pairwise(cuts):
        # after its first row a block holds at most `block` transitions (fewer unless it is the first block,
        # whose first row may be empty)
        rest = indptr[b] - indptr[a + 1]
        assert rest < block if a > 0 else rest <= block
    with block_sizes(rows=block):
        assert row_blocks(indptr).tolist() == cuts


def test_row_blocks_examples():
    assert row_blocks(np.array([0, 10, 11]), 4).tolist() == [0, 2]  # a big first row takes the next one along
    assert row_blocks(np.array([0, 0, 0, 5]), 2).tolist() == [0, 2, 3]
    assert row_blocks(np.array([0, 1, 2, 3, 4]), 1).tolist() == [0, 1, 2, 3, 4]
    assert row_blocks(np.array([0, 1, 2, 3, 4]), 100).tolist() == [0, 4]
    assert row_blocks(np.array([0]), 3).tolist() == [0]
    assert row_blocks(np.array([0, 0, 1]), 1).tolist() == [0, 2]


@given(g=csr_graphs(), data=st.data())
def test_segments(g, data):
    indptr, _ = g
    n = len(indptr) - 1
    rows = data.draw(st.lists(st.integers(0, n - 1), max_size=8)) if n else []
    got = segments(indptr, np.asarray(rows, dtype=np.intp))
    assert got.dtype == np.intp
    assert got.tolist() == [p for r in rows for p in range(indptr[r], indptr[r + 1])]
    assert segments(indptr, rows).tolist() == got.tolist()  # a list of rows works too


@given(g=csr_graphs(), data=st.data())
def test_first_per_row(g, data):
    indptr, _ = g
    E = int(indptr[-1])
    mask = np.asarray(data.draw(st.lists(st.booleans(), min_size=E, max_size=E)), dtype=bool)
    got = first_per_row(mask, indptr)
    assert got.dtype == np.intp
    assert got.tolist() == [next((p for p in r if mask[p]), -1) for r in ref_rows(indptr)]


@given(n=st.integers(0, 8), data=st.data())
def test_row_pointer(n, data):
    rows = data.draw(st.lists(st.integers(0, n - 1), max_size=12)) if n else []
    for order in (rows, sorted(rows)):
        ptr = row_pointer(np.asarray(order, dtype=np.intp), n)
        assert ptr.tolist() == [sum(1 for r in rows if r < i) for i in range(n + 1)]


# ------------------------------------------------------------------ reachable, steps_to, predecessors, prune
def ref_reachable(indptr, heads, start):
    seen = {start}
    todo = [start]
    while todo:
        x = todo.pop()
        for p in range(indptr[x], indptr[x + 1]):
            y = int(heads[p])
            if y not in seen:
                seen.add(y)
                todo.append(y)
    return [i in seen for i in range(len(indptr) - 1)]


@given(g=csr_graphs(min_states=1), data=st.data())
def test_reachable_is_breadth_first_search(g, data):
    indptr, heads = g
    n = len(indptr) - 1
    start = data.draw(st.integers(0, n - 1))
    system = SimpleNamespace(n_states=n, indptr=indptr, heads=heads)
    got = reachable(system, start)
    assert got.dtype == bool
    assert got.tolist() == ref_reachable(indptr, heads, start)
    assert got[start]  # the start reaches itself, with or without a self-loop


def test_reachable_on_a_system():
    s = FiniteSystem.from_transitions([("a", 0, "b", 1), ("b", 0, "b", 1), ("c", 0, "a", 0)], states=["a", "b", "c", "d"])
    assert reachable(s, s.index("a")).tolist() == [True, True, False, False]
    assert reachable(s, s.index("c")).tolist() == [True, True, True, False]
    assert reachable(s, s.index("d")).tolist() == [False, False, False, True]  # isolated


def ref_steps_to(n, src, dst, targets):
    dist = [-1] * n
    for t in targets:
        dist[t] = 0
    k = 0
    while True:
        new = {int(s) for s, d in zip(src, dst) if dist[d] == k and dist[s] < 0}
        if not new:
            return dist
        k += 1
        for s in new:
            dist[s] = k


@given(g=edge_lists(), data=st.data(), sort=block_choices)
def test_steps_to_is_backward_breadth_first_search(g, data, sort):
    n, src, dst = g
    targets = data.draw(st.lists(st.integers(0, n - 1), max_size=4)) if n else []
    with sizes(sort=sort):
        got = steps_to(n, src, dst, np.asarray(targets, dtype=np.intp))
    assert got.dtype == np.int64
    assert got.tolist() == ref_steps_to(n, src, dst, targets)
    assert steps_to(n, src, dst, targets).tolist() == got.tolist()  # a list of targets works too


def test_steps_to_examples():
    src, dst = np.array([0, 1, 2, 3, 3], dtype=np.int32), np.array([1, 2, 2, 3, 0], dtype=np.int32)
    assert steps_to(5, src, dst, [2]).tolist() == [2, 1, 0, 3, -1]
    assert steps_to(5, src, dst, []).tolist() == [-1] * 5
    assert steps_to(5, src, dst, [4, 4]).tolist() == [-1, -1, -1, -1, 0]


def ref_predecessors(n, src, dst, keep):
    lists = [[int(s) for s, d, k in zip(src, dst, keep) if d == y and k] for y in range(n)]
    ptr = [0]
    for lst in lists:
        ptr.append(ptr[-1] + len(lst))
    return ptr, [s for lst in lists for s in lst]


@given(g=edge_lists(), data=st.data(), sort=block_choices, use_keep=st.booleans())
def test_predecessors_in_edge_order(g, data, sort, use_keep):
    n, src, dst = g
    keep = np.asarray(data.draw(st.lists(st.booleans(), min_size=len(src), max_size=len(src))), dtype=bool)
    with sizes(sort=sort):
        ptr, s_by_d = predecessors(n, src, dst, keep if use_keep else None)
    want_ptr, want = ref_predecessors(n, src, dst, keep if use_keep else [True] * len(src))
    assert ptr.tolist() == want_ptr
    assert s_by_d.tolist() == want
    assert s_by_d.dtype == src.dtype
    ptr64, s64 = predecessors(n, src.astype(np.int64), dst, keep if use_keep else None)
    assert s64.dtype == np.int64 and s64.tolist() == want and ptr64.tolist() == want_ptr


def ref_prune(n, src, dst, alive):
    live = {i for i in range(n) if alive[i]}
    rounds = [-1] * n
    r = 0
    while True:
        dead = [x for x in live if not any(s == x and d in live for s, d in zip(src, dst))]
        if not dead:
            return [i in live for i in range(n)], rounds
        for x in dead:
            rounds[x] = r
            live.discard(x)
        r += 1


@given(g=edge_lists(), data=st.data(), sort=block_choices, all_alive=st.booleans())
def test_prune_is_repeated_dead_end_removal(g, data, sort, all_alive):
    n, src, dst = g
    alive = np.ones(n, dtype=bool) if all_alive else np.asarray(
        data.draw(st.lists(st.booleans(), min_size=n, max_size=n)), dtype=bool)
    before = alive.copy()
    with sizes(sort=sort):
        got, rounds = prune(n, src, dst, alive)
    want, want_rounds = ref_prune(n, src, dst, alive)
    assert got.tolist() == want
    assert rounds.tolist() == want_rounds
    assert alive.tolist() == before.tolist()  # the argument is not modified
    assert got is not alive
    # survivors keep a successor among the survivors: an infinite walk exists
    for x in np.flatnonzero(got):
        assert any(s == x and got[d] for s, d in zip(src, dst))


def test_prune_examples():
    # 0 -> 1 -> 2 -> 3 (dead end), 4 -> 4 (self-loop), 5 isolated, 6 -> 4
    src = np.array([0, 1, 2, 4, 6], dtype=np.int32)
    dst = np.array([1, 2, 3, 4, 4], dtype=np.int32)
    alive, rounds = prune(7, src, dst, np.ones(7, dtype=bool))
    assert alive.tolist() == [False, False, False, False, True, False, True]
    assert rounds.tolist() == [3, 2, 1, 0, -1, 0, -1]
    # states not alive are neither survivors nor given a round; edges into them do not count
    mask = np.array([True, True, True, True, False, True, True])
    alive, rounds = prune(7, src, dst, mask)
    assert alive.tolist() == [False] * 7
    assert rounds.tolist() == [3, 2, 1, 0, -1, 0, 0]
    alive, rounds = prune(0, src[:0], dst[:0], np.zeros(0, dtype=bool))
    assert alive.shape == (0,) and rounds.shape == (0,)


# ------------------------------------------------------------------ rotated
@given(g=edge_lists(min_states=1), data=st.data())
def test_rotated_cost_formula_exactly(g, data):
    n, src, dst = g
    E = len(src)
    costs = obj(data.draw(st.lists(small_fractions(), min_size=E, max_size=E)))
    lam = obj(data.draw(st.lists(small_fractions(), min_size=n, max_size=n)))
    l_star = data.draw(small_fractions(-3, 3, 4))
    got = rotated(costs, src, dst, l_star, lam)
    assert got.tolist() == [costs[e] - l_star + lam[src[e]] - lam[dst[e]] for e in range(E)]


def test_rotated_cost_telescopes_along_a_cycle():
    # cycle 0 -> 1 -> 2 -> 0: the potential cancels, the rotated costs sum to sum(l) - 3 l*
    tails, heads = np.array([0, 1, 2]), np.array([1, 2, 0])
    costs = obj([Fraction(1, 2), 3, Fraction(-2, 3)])
    lam = obj([Fraction(7, 5), -4, Fraction(1, 9)])
    r = rotated(costs, tails, heads, Fraction(1, 4), lam)
    assert sum(r) == Fraction(1, 2) + 3 - Fraction(2, 3) - 3 * Fraction(1, 4)
    fr = rotated(np.array([1.0, 2.0]), np.array([0, 1]), np.array([1, 0]), 0.5, np.array([10.0, -1.0]))
    assert fr.tolist() == [1.0 - 0.5 + 10.0 + 1.0, 2.0 - 0.5 - 1.0 - 10.0]


# ------------------------------------------------------------------ _args: integers
def test_check_int():
    assert check_int(3, "n") == 3
    v = check_int(np.int64(-4), "n")
    assert v == -4 and type(v) is int
    assert check_int(5, "n", lo=5) == 5
    assert check_horizon(1) == 1
    assert check_count(0, "T") == 0


@pytest.mark.parametrize("value", [True, False, 2.0, "3", None, Fraction(3), np.float64(1), [1]])
def test_check_int_refuses_non_integers_naming_the_parameter(value):
    with pytest.raises(TypeError, match=re.escape(f"steps={value!r}: expected an int")):
        check_int(value, "steps")
    with pytest.raises(TypeError, match=re.escape(f"steps={value!r}: expected an int >= 2")):
        check_int(value, "steps", lo=2)
    with pytest.raises(TypeError, match=re.escape(f"horizon={value!r}: expected an int >= 1")):
        check_horizon(value)
    with pytest.raises(TypeError, match=re.escape(f"T={value!r}: expected an int >= 0")):
        check_count(value, "T")


def test_check_int_bounds():
    with pytest.raises(ValueError, match=re.escape("steps=1: expected an int >= 2")):
        check_int(1, "steps", lo=2)
    with pytest.raises(ValueError, match=re.escape("horizon=0: expected an int >= 1")):
        check_horizon(0)
    with pytest.raises(ValueError, match=re.escape("period=-2: expected an int >= 1")):
        check_horizon(-2, "period")
    with pytest.raises(ValueError, match=re.escape("T=-1: expected an int >= 0")):
        check_count(-1, "T")
    assert check_int(-10**20, "n") == -10**20  # no bound without lo


def test_check_int_custom_error():
    with pytest.raises(InfeasibleError, match=re.escape("k=0: expected an int >= 1")):
        check_int(0, "k", 1, error=InfeasibleError)
    # with a custom error class, non-integers raise it too (not TypeError)
    with pytest.raises(InfeasibleError, match=re.escape("k=1.5: expected an int >= 1")):
        check_int(1.5, "k", 1, error=InfeasibleError)


# ------------------------------------------------------------------ _args: choices, positives
def test_check_choice():
    assert TIES == ("first", "all")
    assert check_choice("first", "ties") == "first"
    assert check_choice("all", "ties") == "all"
    assert check_choice("b", "mode", ("a", "b", "c")) == "b"


@pytest.mark.parametrize("value, choices, msg", [
    ("best", TIES, "ties='best': expected 'first' or 'all'"),
    ("First", TIES, "ties='First': expected 'first' or 'all'"),
    (1, TIES, "ties=1: expected 'first' or 'all'"),
    (None, TIES, "ties=None: expected 'first' or 'all'"),
    ("x", ("a", "b", "c"), "ties='x': expected 'a', 'b' or 'c'"),
    ("x", ("only",), "ties='x': expected 'only'"),
    (["first"], TIES, "ties=['first']: expected 'first' or 'all'"),
])
def test_check_choice_refuses(value, choices, msg):
    with pytest.raises(ValueError, match="^" + re.escape(msg) + "$"):
        check_choice(value, "ties", choices)


@pytest.mark.parametrize("value", [1, Fraction(1, 3), 0.5, 1e-300, np.float64(2.0), np.int64(3)])
def test_check_positive_accepts(value):
    assert check_positive(value, "step") is value


@pytest.mark.parametrize("value", [0, -1, 0.0, -0.0, Fraction(-1, 2), INF, -INF, math.nan, True, "1", None, 1j])
def test_check_positive_refuses(value):
    with pytest.raises(ValueError, match="^" + re.escape(f"step={value!r}: expected a finite number > 0") + "$"):
        check_positive(value, "step")


# ------------------------------------------------------------------ _args: horizons
def test_check_horizons_ranges():
    assert check_horizons(None, 5) == [1, 2, 3, 4, 5]
    assert check_horizons(None, 5, lo=2) == [2, 3, 4, 5]
    assert check_horizons(None, 5, hi=3) == [1, 2, 3]
    assert check_horizons(None, 5, lo=2, hi=4) == [2, 3, 4]
    assert check_horizons(None, 1) == [1]
    got = check_horizons([3, np.int64(1), 3], 5)
    assert got == [3, 1, 3] and all(type(n) is int for n in got)  # order and repeats kept
    assert check_horizons((n for n in [2]), 2) == [2]
    assert check_horizons([4], 5, lo=2, hi=4) == [4]


@pytest.mark.parametrize("horizons, solved, kw, msg", [
    (None, 1, {"hi": 0}, "this check needs horizons up to at least 2; the solution has horizon 1"),
    (None, 3, {"lo": 2, "hi": 1}, "this check needs horizons up to at least 4; the solution has horizon 3"),
    ([], 5, {}, "horizons is empty"),
    ([0], 5, {}, "horizon 0 in horizons: expected an int >= 1"),
    ([2, -1], 5, {}, "horizon -1 in horizons: expected an int >= 1"),
    ([1], 5, {"lo": 2}, "horizon 1 in horizons: expected an int >= 2"),
    ([True], 5, {}, "horizon True in horizons: expected an int >= 1"),
    ([2.0], 5, {}, "horizon 2.0 in horizons: expected an int >= 1"),
    (["3"], 5, {}, "horizon '3' in horizons: expected an int >= 1"),
    ([6], 5, {}, "horizon 6 in horizons exceeds the largest usable horizon 5 of the solution (solved to horizon 5)"),
    ([1, 5], 5, {"hi": 4}, ("horizon 5 in horizons exceeds the largest usable horizon 4 of the solution "
                            "(solved to horizon 5)")),
])
def test_check_horizons_refuses(horizons, solved, kw, msg):
    with pytest.raises(ValueError, match="^" + re.escape(msg) + "$"):
        check_horizons(horizons, solved, **kw)


@given(solved=st.integers(1, 30), lo=st.integers(1, 5), cut=st.integers(0, 5), data=st.data())
def test_check_horizons_accepts_exactly_the_range(solved, lo, cut, data):
    hi = solved - cut
    ns = data.draw(st.lists(st.integers(-2, 40), min_size=1, max_size=5))
    if all(lo <= n <= hi for n in ns):
        assert check_horizons(ns, solved, lo, hi) == ns
    else:
        with pytest.raises(ValueError, match=r"^horizon -?\d+ in horizons"):
            check_horizons(ns, solved, lo, hi)
    if hi >= lo:
        assert check_horizons(None, solved, lo, hi) == list(range(lo, hi + 1))


# ------------------------------------------------------------------ _args: l*
def test_resolve_l_star_from_a_number():
    got = resolve_l_star(EXACT, 2)
    assert got == (Fraction(2), None) and type(got[0]) is Fraction
    assert resolve_l_star(EXACT, Fraction(-3, 4)) == (Fraction(-3, 4), None)
    got = resolve_l_star(FLOAT, 1)
    assert got == (1.0, None) and type(got[0]) is float
    assert resolve_l_star(FLOAT, Fraction(1, 4)) == (0.25, None)
    # a number wins over an orbit
    assert resolve_l_star(EXACT, 5, SimpleNamespace(l_star=1, period=2)) == (5, None)


def test_resolve_l_star_from_an_object_or_orbit():
    assert resolve_l_star(EXACT, SimpleNamespace(l_star=Fraction(1, 3), period=np.int64(4))) == (Fraction(1, 3), 4)
    assert type(resolve_l_star(EXACT, SimpleNamespace(l_star=1, period=np.int64(4)))[1]) is int
    assert resolve_l_star(EXACT, SimpleNamespace(l_star=1)) == (1, None)  # no period attribute
    assert resolve_l_star(EXACT, SimpleNamespace(l_star=1, period=None)) == (1, None)
    assert resolve_l_star(EXACT, None, SimpleNamespace(l_star=Fraction(7, 2), period=3)) == (Fraction(7, 2), 3)
    orbit = optimal_orbit(motivating_example())
    assert resolve_l_star(EXACT, orbit) == (Fraction(3, 4), 2)
    assert resolve_l_star(EXACT, None, orbit) == (Fraction(3, 4), 2)
    assert resolve_l_star(FLOAT, None, orbit) == (0.75, 2)


def test_resolve_l_star_refuses():
    with pytest.raises(ValueError, match="^" + re.escape(
            "l* is unknown: pass l_star= (a number or an Orbit) or an orbit") + "$"):
        resolve_l_star(EXACT, None)
    with pytest.raises(ValueError, match=re.escape("l* is unknown")):
        resolve_l_star(FLOAT, None, None)
    with pytest.raises(TypeError, match=re.escape("l_star=0.5 is the float 0.5 but the system is in exact mode")):
        resolve_l_star(EXACT, 0.5)
    with pytest.raises(TypeError, match=re.escape("l_star=0.5 is the float 0.5")):
        resolve_l_star(EXACT, None, SimpleNamespace(l_star=0.5, period=2))
    with pytest.raises(TypeError, match=re.escape("l_star=True is a bool")):
        resolve_l_star(FLOAT, True)
    with pytest.raises(ValueError, match=re.escape("l_star=nan is nan")):
        resolve_l_star(FLOAT, math.nan)
    with pytest.raises(TypeError, match=re.escape("l_star='1' is str")):
        resolve_l_star(FLOAT, "1")


# ------------------------------------------------------------------ _performance
@st.composite
def periodic_costs(draw):
    """``(lead, t0, P, sequence)``: a transient, a cycle, lead = the first t0 + m P + r terms; sequence(T)."""
    costs = st.one_of(st.integers(-9, 9), small_fractions())
    transient = draw(st.lists(costs, max_size=5))
    cycle = draw(st.lists(costs, min_size=1, max_size=4))
    t0, P = len(transient), len(cycle)
    extra = draw(st.integers(0, 2 * P))
    lead = transient + [cycle[j % P] for j in range(P + extra)]

    def term(t):
        return transient[t] if t < t0 else cycle[(t - t0) % P]

    return lead, t0, P, term


@given(pc=periodic_costs(), T=st.integers(0, 40))
def test_accumulated_cost_is_the_direct_sum(pc, T):
    lead, t0, P, term = pc
    got = accumulated_cost(EXACT, lead, t0, P, T)
    assert got == sum((Fraction(term(t)) for t in range(T)), Fraction(0))
    assert type(got) is Fraction
    fgot = accumulated_cost(FLOAT, [float(c) for c in lead], t0, P, T)
    assert type(fgot) is float and math.isclose(fgot, float(got), abs_tol=1e-9)


def test_accumulated_cost_examples():
    lead = [5, 1, 2, 1, 2]  # transient [5], cycle [1, 2]
    assert [accumulated_cost(EXACT, lead, 1, 2, T) for T in range(9)] == [0, 5, 6, 8, 9, 11, 12, 14, 15]
    # within the lead only the lead is summed, even where it is not periodic
    odd = [5, 1, 2, 100]
    assert accumulated_cost(EXACT, odd, 1, 2, 4) == 108
    assert accumulated_cost(EXACT, odd, 1, 2, 5) == 5 + 1 + 2 + 1 + 2
    # a loop not known to be periodic
    assert accumulated_cost(EXACT, [1, 2, 3], 0, 0, 3) == 6
    with pytest.raises(ValueError, match="^" + re.escape(
            "T=4 exceeds the 3 simulated steps and the loop is not known to be periodic") + "$"):
        accumulated_cost(EXACT, [1, 2, 3], 0, 0, 4)
    with pytest.raises(ValueError, match=re.escape("T=-1: expected an int >= 0")):
        accumulated_cost(EXACT, lead, 1, 2, -1)
    with pytest.raises(TypeError, match=re.escape("T=2.0: expected an int >= 0")):
        accumulated_cost(EXACT, lead, 1, 2, 2.0)
    with pytest.raises(TypeError, match=re.escape("T=True: expected an int >= 0")):
        accumulated_cost(EXACT, lead, 1, 2, True)
    assert accumulated_cost(EXACT, obj(lead), 1, 2, 7) == 14  # an object array as lead


def direct_transient(term, l_star, T0, p):
    J = lambda T: sum((Fraction(term(t)) for t in range(T)), Fraction(0))
    return sum((J(T) - T * l_star for T in range(T0, T0 + p)), Fraction(0)) / p


@given(pc=periodic_costs(), T0=st.integers(0, 30), p=st.integers(1, 8), l_star=small_fractions(-3, 3, 5))
def test_transient_performance_is_the_direct_average(pc, T0, p, l_star):
    lead, t0, P, term = pc
    got = transient_performance(EXACT, lambda T: accumulated_cost(EXACT, lead, t0, P, T), l_star, T0, p)
    assert got == direct_transient(term, l_star, T0, p)
    assert type(got) is Fraction


@given(pc=periodic_costs(), shift=st.integers(0, 12), laps=st.integers(1, 3))
def test_transient_performance_settles_after_the_transient(pc, shift, laps):
    """With l* the cycle's mean and p a multiple of the period, J^tr does not depend on T0 >= t0."""
    lead, t0, P, term = pc
    cycle = [term(t0 + j) for j in range(P)]
    l_star = average_cost(EXACT, cycle)
    acc = lambda T: accumulated_cost(EXACT, lead, t0, P, T)
    a = transient_performance(EXACT, acc, l_star, t0, laps * P)
    b = transient_performance(EXACT, acc, l_star, t0 + shift, laps * P)
    assert a == b


def test_transient_performance_defaults_and_errors():
    calls = []

    def acc(T):
        calls.append(T)
        return Fraction(T)

    assert transient_performance(EXACT, acc, Fraction(1, 2)) == Fraction(sum(T - Fraction(T, 2) for T in range(25, 31)), 6)
    assert calls == [25, 26, 27, 28, 29, 30]  # T0 = 25, p = 6 by default (the paper's choice)
    got = transient_performance(FLOAT, lambda T: 2.0 * T, 1.5, 0, 2)
    assert got == 0.25 and type(got) is float
    with pytest.raises(ValueError, match=re.escape("p=0: expected an int >= 1")):
        transient_performance(EXACT, acc, 0, 0, 0)
    with pytest.raises(ValueError, match=re.escape("T0=-1: expected an int >= 0")):
        transient_performance(EXACT, acc, 0, -1, 2)
    with pytest.raises(TypeError, match=re.escape("p=1.0: expected an int >= 1")):
        transient_performance(EXACT, acc, 0, 0, 1.0)


def test_average_cost():
    got = average_cost(EXACT, [1, Fraction(1, 2), 0])
    assert got == Fraction(1, 2) and type(got) is Fraction
    assert average_cost(EXACT, iter([3])) == 3
    got = average_cost(FLOAT, [1.0, 2.0])
    assert got == 1.5 and type(got) is float
    with pytest.raises(ValueError, match="^mean of no values$"):
        average_cost(EXACT, [])
