"""The node cut rows as arrays (continuous/_cuts.py) against a scalar reference, cut for cut.

The reference is the scalar code the search used before the arrays (one interval, one cut at a time)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from finite_empc.continuous._cuts import CutSet


# ------------------------------------------------------------------ the scalar reference

def _left(lo: float) -> float:
    """Where the secants of ``[lo, hi]`` start: ``lo``, or the float just below it where ``-lo/2`` is not a
    float (a subnormal ``lo`` with an odd last bit), so that ``-p/2`` is exact and the cuts stay provable."""
    return lo if lo >= 0 or -2 * (-lo / 2) == lo else math.nextafter(lo, -math.inf)


def convex_from(lo: float, hi: float):
    """The start of the convex part of the envelope on ``[lo, hi]`` (``t0 = -lo/2``), or None if it is one secant."""
    if lo >= 0:
        return lo
    t0 = -_left(lo) / 2
    return None if t0 >= hi else t0


def envelope_cuts(lo: float, hi: float, tangents: int = 3) -> list:
    """The secant (if any) and ``tangents`` tangents spread over the convex part of ``[lo, hi]``.

    None on a single point (``lo >= hi``): the bounds ``lo^3 <= z <= hi^3`` fix ``z`` there.
    """
    if hi <= lo:
        return []
    t0, p = convex_from(lo, hi), _left(lo)
    if t0 is None:
        return [("secant", p, hi)]
    cuts = [] if lo >= 0 else [("secant", p, t0)]
    if lo >= 0 or tangents > 0:
        cuts += [("tangent", float(t)) for t in np.unique(np.linspace(t0, hi, max(tangents, 1)))]
    return cuts


def tangent(t: float, lo: float, hi: float):
    """The tangent cut at ``t`` if it is valid on ``[lo, hi]`` and ``t`` lies in the convex part, else None."""
    t0 = convex_from(lo, hi)
    if hi <= lo or t0 is None or not (t0 <= t <= hi):
        return None
    return ("tangent", float(t))


def cut_coefficients(cut) -> tuple:
    """``(a, b)`` of the cut ``z >= a + b x`` in floats (for the LP)."""
    if cut[0] == "tangent":
        t = cut[1]
        return -2.0 * t ** 3, 3.0 * t * t
    p, q = cut[1], cut[2]
    b = q * q + p * q + p * p
    return p ** 3 - b * p, b


def scalar_node(lo, hi, inherited):
    """The node's cuts as the scalar code built them: own envelope cuts, then the parent's valid tangents."""
    cuts = {}
    for t in range(len(lo)):
        own = envelope_cuts(float(lo[t]), float(hi[t]))
        extra = [tangent(c[1], float(lo[t]), float(hi[t])) for c in inherited.get(t, ()) if c[0] == "tangent"]
        cuts[t] = list(dict.fromkeys(own + [c for c in extra if c is not None]))
    return cuts


def scalar_round(cuts, lo, hi, points, want):
    added = 0
    for t in range(len(lo)):
        c = tangent(float(points[t]), float(lo[t]), float(hi[t]))
        if want[t] and c is not None and c not in cuts[t]:
            cuts[t].append(c)
            added += 1
    return added


def as_rows(cs: CutSet, T):
    """The CutSet's rows per term, as the scalar tuples (terms numbered 0..T-1)."""
    d = cs.used(np.arange(len(cs)), np.arange(T))
    return {t: d.get(t, []) for t in range(T)}


values = st.floats(-1.2, 1.2, allow_nan=False, allow_subnormal=True)
intervals = st.lists(st.tuples(values, values), min_size=1, max_size=8)


@settings(max_examples=200)
@given(intervals, st.lists(values, min_size=8, max_size=8), st.lists(st.booleans(), min_size=8, max_size=8),
       st.lists(st.floats(0, 1), min_size=8, max_size=8))
def test_cutset_equals_the_scalar_cuts(pairs, points, want, shrink):
    lo = np.array([min(a, b) for a, b in pairs])
    hi = np.array([max(a, b) for a, b in pairs])
    T = len(lo)
    points, want = np.array(points[:T]), np.array(want[:T])
    parent = CutSet.for_node(lo, hi)
    ref = scalar_node(lo, hi, {})
    assert as_rows(parent, T) == ref
    before = parent.key_array().tolist()
    inv = parent.add_tangents(points, want)
    assert (0 if inv is None else len(inv) - len(before)) == scalar_round(ref, lo, hi, points, want)
    assert as_rows(parent, T) == ref
    if inv is not None:  # the positions returned: each row before the call is where they say
        after = parent.key_array().tolist()
        assert [after[i] for i in inv[:len(before)]] == before
    # a child: the intervals shrunk towards their lower end, with the parent's cuts (and its round's tangents)
    clo, chi = lo, lo + np.array(shrink[:T]) * (hi - lo)
    child = CutSet.for_node(clo, chi, parent)
    cref = scalar_node(clo, chi, ref)
    assert as_rows(child, T) == cref
    a, b = child.coefficients()
    rows = [c for t in range(T) for c in cref[t]]
    assert np.array_equal(np.column_stack([a, b]), np.array([cut_coefficients(c) for c in rows]).reshape(-1, 2))


def test_repeated_and_signed_zero_tangents_are_not_added_twice():
    lo, hi = np.array([0.0, -0.5]), np.array([1.0, 1.0])
    cs = CutSet.for_node(lo, hi)
    n = len(cs)
    assert cs.add_tangents(np.array([-0.0, 0.25]), np.array([True, True])) is None  # both exist: 0.0, t0 = 0.25
    assert len(cs.add_tangents(np.array([0.3, 0.3]), np.array([True, False]))) == n + 1
    assert len(cs) == n + 1 and as_rows(cs, 2)[0][-1] == ("tangent", 0.3)


@pytest.mark.parametrize("lo, hi, rows", [(-1.0, -0.5, [("secant", -1.0, -0.5)]), (0.5, 0.5, []),
                                          (-1.0, 1.0, [("secant", -1.0, 0.5), ("tangent", 0.5), ("tangent", 0.75),
                                                       ("tangent", 1.0)])])
def test_own_cuts_of_one_interval(lo, hi, rows):
    assert as_rows(CutSet.for_node(np.array([lo]), np.array([hi])), 1)[0] == rows
