"""Tests of :mod:`finite_empc.arithmetic`: the exact and float number modes and the tie rule.

Exact mode is compared with Python's own ``Fraction`` arithmetic; float mode
with the documented tie rule ``c <= m + atol + rtol * |m|``, evaluated exactly
(with ``Fraction``) away from the rounding boundary and bit for bit at it.
Every refused number is checked for the error type and a message naming the
offending item.
"""

import dataclasses
import math
import re
from decimal import Decimal
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from finite_empc.arithmetic import DEFAULT_ATOL, DEFAULT_RTOL, Arithmetic, check_number, is_exact_number, isfinite

EXACT = Arithmetic(True)
FLOAT = Arithmetic(False)
INF = math.inf

fractions = st.builds(Fraction, st.integers(-50_000, 50_000), st.integers(1, 50))  # |x| <= 1000 (quick to draw)
exact_numbers = st.one_of(st.integers(-1000, 1000), fractions)
finite_floats = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
tolerances = st.one_of(st.just(0.0), st.floats(min_value=1e-12, max_value=0.5))


def obj(values):
    """An object array of exactly these values (no numpy coercion)."""
    out = np.empty(len(values), dtype=object)
    out[:] = list(values)
    return out


# ------------------------------------------------------------------ check_number / is_exact_number
@pytest.mark.parametrize("value", [0, -7, 10**30, Fraction(-3, 7), 0.25, -1e300, np.float64(2.5), np.int64(4),
                                   np.int32(-2), Fraction(0)])
def test_check_number_returns_finite_reals_unchanged(value):
    assert check_number(value, "x") is value


@pytest.mark.parametrize("value, kind, shown", [
    (True, TypeError, "is a bool (True); expected a real number (int, Fraction or float)"),
    (False, TypeError, "is a bool (False)"),
    (np.bool_(True), TypeError, "is a bool"),
    (1 + 2j, TypeError, "is complex ((1+2j)); expected a real number"),
    (complex(3, 0), TypeError, "is complex ((3+0j))"),
    (np.complex128(1j), TypeError, "is complex"),
    ("1", TypeError, "is str ('1'); expected a real number (int, Fraction or float)"),
    (None, TypeError, "is NoneType (None)"),
    ([1], TypeError, "is list ([1])"),
    (Decimal("0.5"), TypeError, "is Decimal (Decimal('0.5'))"),
    (math.nan, ValueError, "is nan; expected a finite real number"),
    (np.float64("nan"), ValueError, "expected a finite real number"),
    (INF, ValueError, "is inf; expected a finite real number"),
    (-INF, ValueError, "is -inf; expected a finite real number"),
])
def test_check_number_refuses_with_the_item_named(value, kind, shown):
    with pytest.raises(kind) as err:
        check_number(value, "cost of transition ('a', 0, 'b', ?)")
    msg = str(err.value)
    assert msg.startswith("cost of transition ('a', 0, 'b', ?) ")
    assert shown in msg
    # a bool is refused as a bool, not as an int in disguise
    if isinstance(value, (bool, np.bool_)):
        assert "bool" in msg


@pytest.mark.parametrize("value, expected", [
    (0, True), (-5, True), (10**40, True), (Fraction(1, 3), True), (np.int64(2), True), (np.uint8(3), True),
    (True, False), (False, False), (np.bool_(False), False), (0.5, False), (1.0, False), (np.float64(1), False),
    (1j, False), ("1", False), (None, False), (Decimal(1), False), (INF, False),
])
def test_is_exact_number(value, expected):
    assert is_exact_number(value) is expected


# ------------------------------------------------------------------ constructor
def test_defaults():
    assert DEFAULT_ATOL == 1e-9 and DEFAULT_RTOL == 1e-9
    a = Arithmetic(False)
    assert (a.atol, a.rtol) == (1e-9, 1e-9)
    assert Arithmetic(True) == Arithmetic(True, 1e-9, 1e-9)
    assert Arithmetic(False, 0.0, 0.0).atol == 0.0


def test_arithmetic_is_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        FLOAT.atol = 1.0


@pytest.mark.parametrize("name", ["atol", "rtol"])
@pytest.mark.parametrize("bad", [-1e-12, -1, math.nan, INF, -INF, True, False, "0.1", None, 1j])
def test_tolerance_validation_names_the_tolerance(name, bad):
    with pytest.raises(ValueError, match=re.escape(f"tie tolerance {name}={bad!r}: expected a finite number >= 0")):
        Arithmetic(False, **{name: bad})
    # also refused in exact mode (where tolerances are otherwise ignored)
    with pytest.raises(ValueError, match=f"tie tolerance {name}="):
        Arithmetic(True, **{name: bad})


@pytest.mark.parametrize("good", [0, 0.0, 1e-15, 3, Fraction(1, 10), np.float64(1e-6)])
def test_tolerance_accepts_finite_non_negative_reals(good):
    a = Arithmetic(False, atol=good, rtol=good)
    assert a.atol == good and a.rtol == good


# ------------------------------------------------------------------ dtype, number, arrays
def test_dtype():
    assert EXACT.dtype == np.dtype(object)
    assert FLOAT.dtype == np.dtype(np.float64)


def test_number_exact_keeps_ints_and_fractions():
    assert EXACT.number(3, "x") == 3 and type(EXACT.number(3, "x")) is int
    f = Fraction(-2, 9)
    assert EXACT.number(f, "x") is f
    got = EXACT.number(np.int64(7), "x")
    assert got == 7 and isinstance(got, (int, Fraction))


@pytest.mark.parametrize("value", [0.5, 0.1, 1.0, -2.0, np.float64(0.25), 1e-20])
def test_number_exact_refuses_floats_suggesting_fraction(value):
    with pytest.raises(TypeError) as err:
        EXACT.number(value, "cost of transition #3")
    msg = str(err.value)
    assert msg.startswith(f"cost of transition #3 is the float {value!r} but the system is in exact mode")
    assert "pass an int or a Fraction" in msg
    suggestion = re.search(r"Fraction\('([^']*)'\)", msg).group(1)
    assert Fraction(suggestion) == Fraction(str(float(value)))  # the suggestion is itself a valid Fraction literal


def test_number_float_converts_to_python_float():
    for value, expected in [(3, 3.0), (Fraction(1, 4), 0.25), (0.1, 0.1), (np.int64(-2), -2.0)]:
        got = FLOAT.number(value, "x")
        assert type(got) is float and got == expected


@pytest.mark.parametrize("arith", [EXACT, FLOAT], ids=["exact", "float"])
@pytest.mark.parametrize("value, kind, shown", [(True, TypeError, "w is a bool"), (math.nan, ValueError, "w is nan"),
                                                (INF, ValueError, "w is inf"), ("2", TypeError, "w is str"),
                                                (2j, TypeError, "w is complex")])
def test_number_checks_before_converting(arith, value, kind, shown):
    with pytest.raises(kind, match=re.escape(shown)):
        arith.number(value, "w")


def test_array_exact_keeps_the_objects():
    vals = [1, Fraction(1, 3), INF, -5]
    arr = EXACT.array(vals)
    assert arr.dtype == object and arr.shape == (4,)
    assert all(a is b for a, b in zip(arr, vals))
    assert EXACT.array([]).shape == (0,) and EXACT.array([]).dtype == object


def test_array_float():
    arr = FLOAT.array([1, Fraction(1, 4), 2.5])
    assert arr.dtype == np.float64
    assert arr.tolist() == [1.0, 0.25, 2.5]
    assert FLOAT.array(()).dtype == np.float64


@pytest.mark.parametrize("n", [0, 1, 5])
def test_zeros_and_full_inf(n):
    z = EXACT.zeros(n)
    assert z.dtype == object and z.shape == (n,)
    assert all(type(v) is int and v == 0 for v in z)
    zf = FLOAT.zeros(n)
    assert zf.dtype == np.float64 and zf.shape == (n,) and not zf.any()
    for arith in (EXACT, FLOAT):
        i = arith.full_inf(n)
        assert i.dtype == arith.dtype and i.shape == (n,)
        assert all(v == INF for v in i)


def test_zero_one_undefined():
    assert EXACT.zero == 0 and type(EXACT.zero) is int
    assert EXACT.one == 1 and type(EXACT.one) is int
    assert FLOAT.zero == 0.0 and type(FLOAT.zero) is float
    assert FLOAT.one == 1.0 and type(FLOAT.one) is float
    assert EXACT.undefined is None
    assert type(FLOAT.undefined) is float and math.isnan(FLOAT.undefined)


@given(p=st.integers(-10**6, 10**6), q=st.integers(1, 10**6))
def test_ratio(p, q):
    r = EXACT.ratio(p, q)
    assert r == Fraction(p, q) and type(r) is Fraction
    f = FLOAT.ratio(p, q)
    assert f == p / q and type(f) is float
    assert EXACT.ratio(p) == p and type(EXACT.ratio(p)) is Fraction
    assert FLOAT.ratio(p) == float(p) and type(FLOAT.ratio(p)) is float


def test_ratio_by_zero():
    for arith in (EXACT, FLOAT):
        with pytest.raises(ZeroDivisionError):
            arith.ratio(1, 0)


def test_from_ints():
    ints = np.array([3, -1, 2**40], dtype=np.int64)
    e = EXACT.from_ints(ints)
    assert e.dtype == object and e.tolist() == [3, -1, 2**40]
    assert all(type(v) is int for v in e)  # Python ints, not numpy scalars: exact arithmetic never overflows
    assert (e * 2**30).tolist() == [3 * 2**30, -(2**30), 2**70]
    f = FLOAT.from_ints(ints)
    assert f.dtype == np.float64 and f.tolist() == [3.0, -1.0, float(2**40)]
    assert EXACT.from_ints([1, 2]).tolist() == [1, 2]
    assert EXACT.from_ints(np.zeros((2, 3), dtype=np.int32)).shape == (2, 3)


def test_allowance():
    assert EXACT.allowance(1e-3, 1e-3, 100.0) == 0 and type(EXACT.allowance(1e-3, 1e-3, 100.0)) is int
    a = Arithmetic(False, atol=0.5, rtol=0.5)  # its own tie tolerance plays no part
    assert a.allowance(0.125, 0.25, 4) == 1.125
    assert type(FLOAT.allowance(0, 0, 3)) is float
    assert FLOAT.allowance(0.0, 1.0, np.float64(2.5)) == 2.5
    assert FLOAT.allowance(1.0, 2.0, Fraction(1, 4)) == 1.5


# ------------------------------------------------------------------ the tie rule
def test_tie_bound():
    best = Fraction(3, 7)
    assert EXACT.tie_bound(best) is best
    arr = obj([1, Fraction(1, 2)])
    assert EXACT.tie_bound(arr) is arr
    assert FLOAT.tie_bound(2.0) == 2.0 + (1e-9 + 1e-9 * 2.0)
    assert FLOAT.tie_bound(-2.0) == -2.0 + (1e-9 + 1e-9 * 2.0)
    a = Arithmetic(False, atol=0.125, rtol=0.25)
    np.testing.assert_array_equal(a.tie_bound(np.array([0.0, 4.0, -4.0])), [0.125, 5.125, -2.875])
    assert a.tie_bound(INF) == INF


def test_is_le_examples():
    a = Arithmetic(False, atol=0.125, rtol=0.25)
    # bound of 4.0 is 5.125, of -4.0 is -2.875
    assert a.is_le([5.125, 5.126, -2.875, -2.87], [4.0, 4.0, -4.0, -4.0]).tolist() == [True, False, True, False]
    assert EXACT.is_le(obj([Fraction(1, 3), Fraction(1, 3), 1]), obj([Fraction(1, 3), Fraction(333, 1000), INF])).tolist() \
        == [True, False, True]
    for arith in (EXACT, FLOAT):
        assert arith.is_le(INF, INF).tolist() is True
        assert arith.is_le(5, INF).tolist() is True
        assert arith.is_le(INF, 5).tolist() is False
    out = FLOAT.is_le(1.0, 1.0)
    assert isinstance(out, np.ndarray) and out.dtype == bool and out.shape == ()


def test_is_le_float_just_past_the_bound():
    b = 1.0
    bound = FLOAT.tie_bound(b)
    assert FLOAT.is_le(bound, b)
    assert not FLOAT.is_le(np.nextafter(bound, INF), b)
    # exact mode has no slack at all
    assert not EXACT.is_le(Fraction(1) + Fraction(1, 10**30), 1)


def test_is_lt_examples():
    a = Arithmetic(False, atol=0.125, rtol=0.25)
    # 0.5 < 1 - (0.125 + 0.25) = 0.625
    assert a.is_lt(0.5, 1.0)
    assert not a.is_lt(0.625, 1.0)  # strict at the boundary
    assert a.is_lt(np.nextafter(0.625, -INF), 1.0)
    # scale widens the margin: 1 - (0.125 + 0.25 * (1 + 0.5)) = 0.5
    assert not a.is_lt(0.5, 1.0, scale=0.5)
    assert a.is_lt(0.49, 1.0, scale=0.5)
    assert a.is_lt(np.array([0.0, 0.7]), np.array([1.0, 1.0])).tolist() == [True, False]
    assert not FLOAT.is_lt(INF, INF) and not FLOAT.is_lt(INF, 1.0)
    assert not EXACT.is_lt(INF, INF) and EXACT.is_lt(1, INF) and not EXACT.is_lt(INF, 1)
    assert EXACT.is_lt(obj([Fraction(1, 3), Fraction(1, 3)]), obj([Fraction(1, 2), Fraction(1, 3)])).tolist() \
        == [True, False]
    assert EXACT.is_lt(Fraction(1, 3), Fraction(1, 3) + Fraction(1, 10**40))


def test_is_lt_finite_below_infinity_in_both_modes():
    assert EXACT.is_lt(1, INF)
    assert FLOAT.is_lt(1.0, INF)


def test_is_lt_exact_is_elementwise_on_lists_like_float_mode():
    a, b = [1, 2], [0, 3]
    assert FLOAT.is_lt(a, b).tolist() == [False, True]
    assert np.asarray(EXACT.is_lt(a, b)).tolist() == [False, True]


def test_is_close_examples():
    a = Arithmetic(False, atol=0.125, rtol=0.25)
    # |a - b| <= 0.125 + 0.25 * max(|a|, |b|)
    assert a.is_close([1.0, 1.0, 0.0, 0.0], [1.375, 1.625, 0.125, 0.25]).tolist() == [True, False, True, False]
    # the relative part scales with the larger magnitude: 0.4 <= 0.125 + 0.25 * 1.4 (not 0.125 + 0.25 * 1.0)
    assert a.is_close(1.0, 1.4) and a.is_close(1.4, 1.0)
    assert a.is_close(-1.0, -1.4) and not a.is_close(1.0, 1.6)
    assert EXACT.is_close(obj([Fraction(1, 3), 1]), obj([Fraction(2, 6), Fraction(1, 1) + Fraction(1, 10**20)])).tolist() \
        == [True, False]
    assert FLOAT.is_close(1.0, 1.0 + 1e-12)
    assert not FLOAT.is_close(1.0, 1.0 + 1e-8)


def test_is_tied_infinite_best_ties_with_nothing():
    for arith in (EXACT, FLOAT):
        assert arith.is_tied(INF, INF).tolist() is False
        assert arith.is_tied(0, INF).tolist() is False
        assert arith.is_tied(-(10**9), INF).tolist() is False
        assert arith.is_tied(3, 3).tolist() is True
        assert arith.is_tied(2, 3).tolist() is True  # beating the best also counts
        assert arith.is_tied(4, 3).tolist() is False
        assert arith.is_tied(INF, 3).tolist() is False
    got = EXACT.is_tied(obj([1, 1, INF, Fraction(1, 2)]), obj([1, INF, INF, Fraction(1, 3)]))
    assert got.tolist() == [True, False, False, False]
    assert FLOAT.is_tied(np.array([1.0, 1.0 + 5e-10, 2.0]), np.array([1.0, 1.0, INF])).tolist() == [True, True, False]


# ------------------------------------------------------------------ divide, total, mean, output
def test_divide_exact():
    q = EXACT.divide(7, 2)
    assert q == Fraction(7, 2) and type(q) is Fraction
    q = EXACT.divide(Fraction(1, 3), np.int64(4))
    assert q == Fraction(1, 12) and type(q) is Fraction
    assert EXACT.divide(6, 3) == 2 and type(EXACT.divide(6, 3)) is Fraction
    assert EXACT.divide(INF, 3) == INF and type(EXACT.divide(INF, 3)) is float
    assert EXACT.divide(-INF, 3) == -INF


def test_divide_exact_arrays():
    num = obj([1, Fraction(1, 2), INF, -4])
    out = EXACT.divide(num, 2)
    assert out.dtype == object
    assert out.tolist() == [Fraction(1, 2), Fraction(1, 4), INF, -2]
    assert [type(v) for v in out] == [Fraction, Fraction, float, Fraction]
    out = EXACT.divide(num, np.array([1, 2, 3, 4]))
    assert out.tolist() == [1, Fraction(1, 4), INF, -1]


def test_divide_exact_two_dimensional():
    num2 = np.empty((2, 2), dtype=object)
    num2[...] = [[1, 2], [3, INF]]
    out = EXACT.divide(num2, np.array([[2, 2], [4, 4]]))
    assert out.shape == (2, 2) and out.tolist() == [[Fraction(1, 2), 1], [Fraction(3, 4), INF]]


def test_divide_float():
    assert FLOAT.divide(7.0, 2) == 3.5
    assert FLOAT.divide(INF, 3) == INF
    np.testing.assert_array_equal(FLOAT.divide(np.array([1.0, INF]), np.array([4, 2])), [0.25, INF])


def test_total():
    t = EXACT.total([Fraction(1, 3), Fraction(1, 6), 1])
    assert t == Fraction(3, 2) and isinstance(t, Fraction)
    assert EXACT.total([]) == 0 and type(EXACT.total([])) is int
    assert FLOAT.total([]) == 0.0 and type(FLOAT.total([])) is float
    assert FLOAT.total(iter([0.5, 0.25])) == 0.75
    assert EXACT.total([1, INF]) == INF


def test_mean():
    m = EXACT.mean([1, 2])
    assert m == Fraction(3, 2) and type(m) is Fraction
    m = EXACT.mean(iter([Fraction(1, 3)]))
    assert m == Fraction(1, 3) and type(m) is Fraction
    assert EXACT.mean([3, 3]) == 3 and type(EXACT.mean([3, 3])) is Fraction
    m = FLOAT.mean([1, 2])
    assert m == 1.5 and type(m) is float
    assert EXACT.mean([1, INF]) == INF
    for arith in (EXACT, FLOAT):
        with pytest.raises(ValueError, match="^mean of no values$"):
            arith.mean([])
        with pytest.raises(ValueError, match="^mean of no values$"):
            arith.mean(iter(()))


def test_output():
    for value, expected in [(3, Fraction(3)), (Fraction(2, 5), Fraction(2, 5)), (np.int64(4), Fraction(4))]:
        got = EXACT.output(value)
        assert got == expected and type(got) is Fraction
    assert EXACT.output(INF) is INF
    assert EXACT.output(-INF) == -INF
    for value in (3, Fraction(1, 4), np.float64(2.5), INF):
        got = FLOAT.output(value)
        assert type(got) is float and got == float(value)


def test_output_array():
    out = EXACT.output_array(obj([1, Fraction(1, 2), INF]))
    assert out.dtype == object and out.tolist() == [1, Fraction(1, 2), INF]
    assert [type(v) for v in out] == [Fraction, Fraction, float]
    out = FLOAT.output_array([1, 2.5])
    assert out.dtype == np.float64 and out.tolist() == [1.0, 2.5]
    assert EXACT.output_array(obj([])).shape == (0,)


# ------------------------------------------------------------------ isfinite
def test_isfinite_object_and_float_arrays():
    assert isfinite(obj([1, Fraction(1, 2), INF, -INF, 0])).tolist() == [True, True, False, False, True]
    assert isfinite(np.array([1.0, INF, -INF, math.nan])).tolist() == [True, False, False, False]
    two = np.empty((2, 2), dtype=object)
    two[...] = [[1, INF], [Fraction(1, 3), -INF]]
    got = isfinite(two)
    assert got.shape == (2, 2) and got.dtype == bool and got.tolist() == [[True, False], [True, False]]
    assert isfinite(obj([])).shape == (0,)
    assert isfinite(np.array([3, 4])).tolist() == [True, True]


# ------------------------------------------------------------------ properties
@given(st.lists(st.tuples(st.one_of(exact_numbers, st.just(INF)), st.one_of(exact_numbers, st.just(INF))),
                min_size=1, max_size=8))
def test_exact_is_le_is_exact_le(pairs):
    a = obj([p[0] for p in pairs])
    b = obj([p[1] for p in pairs])
    assert EXACT.is_le(a, b).tolist() == [x <= y for x, y in pairs]
    assert EXACT.is_lt(a, b).tolist() == [x < y for x, y in pairs]
    assert EXACT.is_close(a, b).tolist() == [x == y for x, y in pairs]
    assert EXACT.is_tied(a, b).tolist() == [x <= y and y != INF for x, y in pairs]
    for x, y in pairs:
        assert bool(EXACT.is_le(x, y)) == (x <= y)


@given(a=finite_floats, b=finite_floats, atol=tolerances, rtol=tolerances)
def test_float_is_le_is_the_documented_tie_rule(a, b, atol, rtol):
    arith = Arithmetic(False, atol=atol, rtol=rtol)
    bound = Fraction(b) + Fraction(atol) + Fraction(rtol) * abs(Fraction(b))
    # away from the boundary the rounding of the float bound cannot matter
    margin = Fraction(4 * math.ulp(float(bound)) + 4 * math.ulp(b) + 1e-300)
    assume(abs(Fraction(a) - bound) > margin)
    expected = Fraction(a) <= bound
    assert bool(arith.is_le(a, b)) is expected
    assert arith.is_le(np.array([a, a]), np.array([b, b])).tolist() == [expected, expected]
    assert bool(arith.is_tied(a, b)) is expected


@given(b=finite_floats, atol=tolerances, rtol=tolerances)
def test_float_is_le_boundary_is_inclusive(b, atol, rtol):
    arith = Arithmetic(False, atol=atol, rtol=rtol)
    bound = arith.tie_bound(b)
    assert bound == b + (atol + rtol * abs(b))
    assert arith.is_le(bound, b)
    assert not arith.is_le(np.nextafter(bound, INF), b)
    assert arith.is_le(b, b)  # a value always ties with itself


@given(a=finite_floats, b=finite_floats, atol=tolerances, rtol=tolerances,
       scale=st.floats(min_value=0, max_value=100))
def test_float_is_lt_is_the_documented_rule(a, b, atol, rtol, scale):
    arith = Arithmetic(False, atol=atol, rtol=rtol)
    bound = Fraction(b) - (Fraction(atol) + Fraction(rtol) * (abs(Fraction(b)) + Fraction(scale)))
    margin = Fraction(4 * math.ulp(float(bound)) + 4 * math.ulp(b) + 1e-300)
    assume(abs(Fraction(a) - bound) > margin)
    assert bool(arith.is_lt(a, b, scale)) is (Fraction(a) < bound)
    # beyond the tolerance below b implies within the tolerance of b
    if arith.is_lt(a, b, scale):
        assert arith.is_le(a, b)


@given(a=finite_floats, b=finite_floats, atol=tolerances, rtol=tolerances)
def test_float_is_close_is_symmetric_and_reflexive(a, b, atol, rtol):
    arith = Arithmetic(False, atol=atol, rtol=rtol)
    fa, fb = Fraction(a), Fraction(b)
    tol = Fraction(atol) + Fraction(rtol) * max(abs(fa), abs(fb))
    if abs(abs(fa - fb) - tol) > Fraction(8 * math.ulp(max(abs(a), abs(b), 1e-300)) + 1e-300):
        assert bool(arith.is_close(a, b)) is (abs(fa - fb) <= tol)
    assert bool(arith.is_close(a, b)) == bool(arith.is_close(b, a))
    assert arith.is_close(a, a)


@given(st.lists(exact_numbers, min_size=1, max_size=12))
def test_divide_total_by_length_is_the_fraction_mean(xs):
    expected = Fraction(sum(Fraction(x) for x in xs), len(xs))
    got = EXACT.divide(EXACT.total(xs), len(xs))
    assert got == expected and type(got) is Fraction
    m = EXACT.mean(xs)
    assert m == expected and type(m) is Fraction
    # float mode agrees up to rounding
    assert math.isclose(FLOAT.mean([float(x) for x in xs]), float(expected), rel_tol=1e-12, abs_tol=1e-9)


@given(st.lists(st.one_of(exact_numbers, st.just(INF)), max_size=8), st.integers(1, 9))
def test_divide_arrays_match_scalars(xs, k):
    out = EXACT.divide(obj(xs), k)
    assert out.tolist() == [EXACT.divide(x, k) for x in xs]
    assert out.tolist() == [x if x == INF else Fraction(x, 1) / k for x in xs]
