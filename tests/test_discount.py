"""Tests of :mod:`finite_empc.discount`: the families, their normal form and their recursions.

The weights ``w_n(k)`` are compared with their formulas in both number
modes; the recursion ``G_n = a_n l + c_n G_{n-1}(f)``, ``V_n = G_n / d_n`` is
checked by brute force against the weighted sum ``sum_k w_n(k) l_k`` of a
single path (a fixed cost sequence), exactly with ``Fraction``, and through
:func:`finite_empc.solve` on a chain system. Every refused form is checked for
its error type and a message naming it.
"""

import math
import re
from fractions import Fraction

import pytest
from hypothesis import given
from hypothesis import strategies as st

from finite_empc import FiniteSystem, _args, solve
from finite_empc import discount as discount_module
from finite_empc.arithmetic import Arithmetic
from finite_empc.discount import as_discount, exponential, linear, undiscounted, weights

EXACT = Arithmetic(True)
FLOAT = Arithmetic(False)
FORMS = "'linear', 'undiscounted', 'exponential:B' (e.g. 'exponential:9/10'), a Discount or a callable w(N, k)"
NEEDS = "a base b > 0, e.g. 'exponential:9/10' or exponential(Fraction(9, 10))"


def half_linear(n, k):
    return 1 if 2 * k < n else Fraction(2 * (n - k), n)


# ------------------------------------------------------------------ factories
def test_linear_and_undiscounted_factories():
    assert linear() is linear()
    d = linear()
    assert (d.name, d.kind, d.base, d.func) == ("linear", "linear", None, None)
    assert d.recursive is True
    assert repr(d) == "Discount(linear)"
    u = undiscounted()
    assert u is undiscounted()
    assert (u.name, u.kind, u.recursive) == ("undiscounted", "undiscounted", True)
    assert repr(u) == "Discount(undiscounted)"
    assert linear() != undiscounted()


@pytest.mark.parametrize("b, name", [(Fraction(9, 10), "exponential(9/10)"), (2, "exponential(2)"),
                                     (0.5, "exponential(0.5)"), (Fraction(3), "exponential(3)")])
def test_exponential_factory(b, name):
    d = exponential(b)
    assert (d.name, d.kind, d.recursive) == (name, "exponential", True)
    assert d.base is b
    assert repr(d) == f"Discount({name})"
    assert d == exponential(b)


def test_exponential_equality_follows_the_base():
    assert exponential(Fraction(1, 2)) != exponential(Fraction(1, 3))
    assert exponential(Fraction(1, 2)) != exponential(0.5)  # different names: 1/2 versus 0.5
    assert exponential(Fraction(1, 2)) != linear()


@pytest.mark.parametrize("b, kind, msg", [
    (0, ValueError, "exponential discount base b=0: expected b > 0"),
    (-1, ValueError, "exponential discount base b=-1: expected b > 0"),
    (Fraction(-1, 2), ValueError, "exponential discount base b=Fraction(-1, 2): expected b > 0"),
    (-0.0, ValueError, "exponential discount base b=-0.0: expected b > 0"),
    (math.nan, ValueError, "exponential discount base b=nan is nan; expected a finite real number"),
    (math.inf, ValueError, "exponential discount base b=inf is inf"),
    (True, TypeError, "exponential discount base b=True is a bool"),
    ("0.9", TypeError, "exponential discount base b='0.9' is str"),
    (1j, TypeError, "exponential discount base b=1j is complex"),
    (None, TypeError, "exponential discount base b=None is NoneType"),
])
def test_exponential_refuses_bad_bases(b, kind, msg):
    with pytest.raises(kind, match=re.escape(msg)):
        exponential(b)


def test_weights_factory():
    d = weights(half_linear, name="half")
    assert (d.name, d.kind, d.recursive) == ("half", "custom", False)
    assert d.func is half_linear
    assert repr(d) == "Discount(half)"
    assert weights(half_linear).name == "half_linear"
    assert weights(lambda n, k: 1).name == "<lambda>"

    class W:
        def __call__(self, n, k):
            return 1

    assert weights(W()).name == "custom"
    assert weights(W(), name="").name == "custom"  # an empty name falls back too


@pytest.mark.parametrize("bad", [3, "linear", None, linear, undiscounted, exponential])
def test_weights_refuses_non_callables_and_family_factories(bad):
    with pytest.raises(TypeError, match=re.escape(f"weights(w): expected a callable w(N, k), got {bad!r}")):
        weights(bad)


def test_validators_have_one_home():
    # the horizon validator lives in finite_empc._args only (no copy in discount)
    assert not hasattr(discount_module, "check_horizon") and callable(_args.check_horizon)


# ------------------------------------------------------------------ as_discount
def test_as_discount_of_a_discount_is_identity():
    for d in (linear(), undiscounted(), exponential(Fraction(1, 2)), weights(half_linear)):
        assert as_discount(d) is d


@pytest.mark.parametrize("spec, expected", [
    ("linear", linear()), ("undiscounted", undiscounted()), (" linear ", linear()), ("undiscounted ", undiscounted()),
    (linear, linear()), (undiscounted, undiscounted()),
])
def test_as_discount_names_and_factories(spec, expected):
    assert as_discount(spec) is expected


@pytest.mark.parametrize("spec, base", [
    ("exponential:9/10", Fraction(9, 10)),
    ("exponential:0.9", Fraction(9, 10)),
    ("exponential: 0.9 ", Fraction(9, 10)),
    (" exponential :3/4", Fraction(3, 4)),
    ("exponential:1e-1", Fraction(1, 10)),
    ("exponential:0.1", Fraction(1, 10)),
    ("exponential:2", 2),
    ("exponential:+2", 2),
    ("exponential:1", 1),
    ("exponential:6/4", Fraction(3, 2)),
])
def test_as_discount_parses_the_base_exactly(spec, base):
    d = as_discount(spec)
    assert d.kind == "exponential"
    assert d.base == base
    assert type(d.base) is type(base)  # ints stay ints, decimals become Fractions (never floats)
    assert d == exponential(base)


@given(st.builds(Fraction, st.integers(1, 10**6), st.integers(1, 1000)))
def test_as_discount_exponential_round_trips_any_positive_fraction(b):
    for text in (f"{b.numerator}/{b.denominator}", str(b)):
        d = as_discount(f"exponential:{text}")
        assert d.base == b and isinstance(d.base, (int, Fraction))
        assert d.weight(5, 3, EXACT) == b**3


@pytest.mark.parametrize("spec", ["exponential", "exponential:", "exponential:  ", " exponential "])
def test_as_discount_exponential_without_base(spec):
    with pytest.raises(ValueError, match=re.escape(f"discount {spec!r} needs {NEEDS}")):
        as_discount(spec)


def test_as_discount_exponential_factory_needs_a_base():
    with pytest.raises(ValueError, match=re.escape(f"discount exponential needs {NEEDS}")):
        as_discount(exponential)


@pytest.mark.parametrize("spec, msg", [
    ("exponential:abc", "discount 'exponential:abc': 'abc' is not a number (an int, a fraction p/q or a decimal)"),
    ("exponential:1/0", "discount 'exponential:1/0': '1/0' is not a number"),
    ("exponential:inf", "discount 'exponential:inf': 'inf' is not a number"),
    ("exponential:nan", "discount 'exponential:nan': 'nan' is not a number"),
    ("exponential:+-3", "discount 'exponential:+-3': '+-3' is not a number"),
    ("exponential:-1", "exponential discount base b=-1: expected b > 0"),
    ("exponential:0", "exponential discount base b=0: expected b > 0"),
    ("exponential:-0.5", "exponential discount base b=Fraction(-1, 2): expected b > 0"),
    ("linear:2", "discount 'linear:2': 'linear' takes no parameter"),
    ("linear:", "discount 'linear:': 'linear' takes no parameter"),
    ("undiscounted:1", "discount 'undiscounted:1': 'undiscounted' takes no parameter"),
    ("quadratic", f"unknown discount 'quadratic': expected {FORMS}"),
    ("Linear", "unknown discount 'Linear'"),
    ("", "unknown discount ''"),
    ("half-linear", "unknown discount 'half-linear'"),
    ("custom", "unknown discount 'custom'"),
])
def test_as_discount_bad_strings(spec, msg):
    with pytest.raises(ValueError, match=re.escape(msg)):
        as_discount(spec)


@pytest.mark.parametrize("spec", [3, 0.9, None, Fraction(1, 2), ["linear"], ("exponential", 2)])
def test_as_discount_non_callables(spec):
    with pytest.raises(TypeError, match=re.escape(f"discount {spec!r}: expected {FORMS}")):
        as_discount(spec)


def test_as_discount_callable_becomes_custom_weights():
    d = as_discount(half_linear)
    assert d.kind == "custom" and d.func is half_linear and d.name == "half_linear"
    assert not d.recursive


# ------------------------------------------------------------------ weights
@given(n=st.integers(1, 40), data=st.data())
def test_weight_values_per_family(n, data):
    k = data.draw(st.integers(0, n - 1))
    w = linear().weight(n, k, EXACT)
    assert w == Fraction(n - k, n) and type(w) is Fraction
    w = linear().weight(n, k, FLOAT)
    assert w == (n - k) / n and type(w) is float
    assert undiscounted().weight(n, k, EXACT) == 1 and type(undiscounted().weight(n, k, EXACT)) is int
    assert undiscounted().weight(n, k, FLOAT) == 1.0 and type(undiscounted().weight(n, k, FLOAT)) is float
    e = exponential(Fraction(9, 10))
    assert e.weight(n, k, EXACT) == Fraction(9**k, 10**k)
    assert type(e.weight(n, k, EXACT)) is Fraction
    wf = e.weight(n, k, FLOAT)
    assert type(wf) is float and wf == 0.9**k
    assert exponential(2).weight(n, k, EXACT) == 2**k
    assert exponential(0.5).weight(n, k, FLOAT) == 0.5**k
    assert weights(half_linear).weight(n, k, EXACT) == half_linear(n, k)
    assert weights(half_linear).weight(n, k, FLOAT) == float(half_linear(n, k))
    assert type(weights(half_linear).weight(n, k, FLOAT)) is float


def test_linear_weight_first_and_last():
    assert linear().weight(4, 0, EXACT) == 1
    assert linear().weight(4, 3, EXACT) == Fraction(1, 4)
    assert linear().weight(1, 0, EXACT) == 1


def test_exponential_float_base_in_exact_mode_is_refused():
    e = exponential(0.9)
    with pytest.raises(TypeError, match=re.escape(
            "exponential discount base b=0.9 is the float 0.9 but the system is in exact mode; "
            "pass an int or a Fraction (e.g. Fraction('0.9'))")):
        e.weight(3, 1, EXACT)
    with pytest.raises(TypeError, match=re.escape("exponential discount base b=0.9 is the float 0.9")):
        e.recursion(3, EXACT)


@pytest.mark.parametrize("value, kind, msg", [
    (0.5, TypeError, "weight w(3, 1) of discount half is the float 0.5 but the system is in exact mode"),
    (True, TypeError, "weight w(3, 1) of discount half is a bool"),
    (math.nan, ValueError, "weight w(3, 1) of discount half is nan"),
    (math.inf, ValueError, "weight w(3, 1) of discount half is inf"),
    ("1", TypeError, "weight w(3, 1) of discount half is str"),
    (None, TypeError, "weight w(3, 1) of discount half is NoneType"),
])
def test_custom_weight_checked(value, kind, msg):
    d = weights(lambda n, k: value, name="half")
    with pytest.raises(kind, match=re.escape(msg)):
        d.weight(3, 1, EXACT)


def test_custom_float_weight_is_fine_in_float_mode():
    d = weights(lambda n, k: 0.5, name="half")
    assert d.weight(3, 1, FLOAT) == 0.5
    with pytest.raises(ValueError, match=re.escape("weight w(2, 0) of discount half is nan")):
        weights(lambda n, k: math.nan, name="half").weight(2, 0, FLOAT)
    assert weights(lambda n, k: Fraction(1, 4)).weight(2, 0, FLOAT) == 0.25


# ------------------------------------------------------------------ recursions
@given(n=st.integers(1, 50))
def test_recursion_coefficients(n):
    a, c, d = linear().recursion(n, EXACT)
    assert (a, c, d) == (n, 1, n)
    assert (type(a), type(c), type(d)) == (int, int, Fraction)
    assert linear().recursion(n, FLOAT) == (float(n), 1.0, float(n))
    assert all(type(v) is float for v in linear().recursion(n, FLOAT))
    assert undiscounted().recursion(n, EXACT) == (1, 1, 1)
    assert type(undiscounted().recursion(n, EXACT)[2]) is Fraction
    assert undiscounted().recursion(n, FLOAT) == (1.0, 1.0, 1.0)
    assert exponential(Fraction(2, 3)).recursion(n, EXACT) == (1, Fraction(2, 3), 1)
    r = exponential(Fraction(2, 3)).recursion(n, FLOAT)
    assert r == (1.0, 2 / 3, 1.0) and all(type(v) is float for v in r)


def test_custom_discount_has_no_recursion():
    with pytest.raises(ValueError, match=re.escape("discount half is not recursive")):
        weights(half_linear, name="half").recursion(3, EXACT)
    with pytest.raises(ValueError, match=re.escape("discount <lambda> is not recursive")):
        as_discount(lambda n, k: 1).recursion(1, FLOAT)


def recursion_values(d, costs, arith):
    """``V_m`` for every ``m = 1..n`` along the single path with stage costs ``costs`` (brute-force recursion).

    At horizon ``m`` the path starts at time ``n - m`` and sees ``costs[n-m:]``;
    ``G_0 = 0`` and ``G_m = a_m l_{n-m} + c_m G_{m-1}``.
    """
    n = len(costs)
    G = 0
    out = []
    for m in range(1, n + 1):
        a, c, dd = d.recursion(m, arith)
        G = a * costs[n - m] + c * G
        out.append(G / dd)
    return out


bases = st.builds(Fraction, st.integers(1, 30), st.integers(1, 10))  # 1/10 <= b <= 30
families = st.one_of(st.just(linear()), st.just(undiscounted()), bases.map(exponential))
cost_lists = st.lists(st.one_of(st.integers(-9, 9), st.builds(Fraction, st.integers(-35, 35), st.integers(1, 7))), min_size=1, max_size=12)


@given(d=families, costs=cost_lists)
def test_recursion_reproduces_the_weighted_sum_exactly(d, costs):
    n = len(costs)
    values = recursion_values(d, costs, EXACT)
    for m in range(1, n + 1):
        tail = costs[n - m:]
        expected = sum((d.weight(m, k, EXACT) * tail[k] for k in range(m)), Fraction(0))
        assert values[m - 1] == expected
        assert isinstance(values[m - 1], Fraction)
    # the independent formulas, written out once more
    if d.kind == "linear":
        assert values[-1] == sum(Fraction(n - k, n) * costs[k] for k in range(n))
    elif d.kind == "undiscounted":
        assert values[-1] == sum(costs)
    else:
        assert values[-1] == sum(d.base**k * costs[k] for k in range(n))


@given(d=families, costs=cost_lists)
def test_recursion_in_float_mode_matches_the_exact_value(d, costs):
    exact = recursion_values(d, costs, EXACT)[-1]
    d_float = exponential(float(d.base)) if d.kind == "exponential" else d
    approx = recursion_values(d_float, [float(c) for c in costs], FLOAT)[-1]
    assert math.isclose(approx, float(exact), rel_tol=1e-9, abs_tol=1e-9)


def chain(costs, exact=True):
    """States 0..n, one transition i -> i+1 of cost costs[i]: a single path."""
    return FiniteSystem.from_transitions([(i, "u", i + 1, c) for i, c in enumerate(costs)],
                                         states=list(range(len(costs) + 1)), exact=exact)


@given(d=st.one_of(families, st.just(weights(half_linear, name="half-linear"))), costs=cost_lists)
def test_solve_on_a_single_path_gives_the_weighted_sum(d, costs):
    n = len(costs)
    sol = solve(chain(costs), n, d)
    for m in range(1, n + 1):
        tail = costs[n - m:]
        expected = sum((d.weight(m, k, EXACT) * tail[k] for k in range(m)), Fraction(0))
        values = sol.values(m)
        assert values[n - m] == expected
        # the states closer to the end than m steps are infeasible at horizon m
        assert all(v == math.inf for v in values[n - m + 1:])


def test_custom_weights_reproduce_a_family():
    costs = [3, Fraction(-1, 2), 4, 0, Fraction(7, 3)]
    n = len(costs)
    lin = solve(chain(costs), n, "linear")
    same = solve(chain(costs), n, weights(lambda m, k: Fraction(m - k, m), name="linear-by-hand"))
    for m in range(1, n + 1):
        assert lin.values(m).tolist() == same.values(m).tolist()
