"""Tests of :mod:`finite_empc.io`: CSV and JSON transition files.

Round trips through files in ``tmp_path`` (written with the standard ``csv``
and ``json`` modules, independently of the reader), the exact/float decision,
label and cost parsing, and every malformed file: a :class:`SystemFileError`
naming the line (CSV) or item (JSON).
"""

import csv
import json
import re
from fractions import Fraction

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from finite_empc import FiniteSystem
from finite_empc.io import SystemFileError, load_system, parse_cost, parse_label


def write(path, text):
    path.write_text(text)
    return path


# ------------------------------------------------------------------ parse_label
@pytest.mark.parametrize("text, expected", [
    ("-1", -1), ("0", 0), ("+3", 3), (" 12 ", 12), ("007", 7), ("a", "a"), (" a b ", "a b"), ("1.5", "1.5"),
    ("1e3", "1e3"), ("", ""), ("1/2", "1/2"), ("- 1", "- 1"), ("x1", "x1"),
])
def test_parse_label_strings(text, expected):
    got = parse_label(text)
    assert got == expected and type(got) is type(expected)


@pytest.mark.parametrize("value, expected", [
    (3, 3), (1.5, 1.5), (None, None), (True, True),
    (["1", "a"], (1, "a")), ([1, ["2", [" b "]]], (1, (2, ("b",)))), ([], ()),
])
def test_parse_label_json_values(value, expected):
    got = parse_label(value)
    assert got == expected and type(got) is type(expected)


@given(st.integers(-10**12, 10**12))
def test_parse_label_integers(i):
    assert parse_label(str(i)) == i and type(parse_label(str(i))) is int
    assert parse_label(f"  {i}\t") == i


@given(st.text(alphabet="abcxyz_-. 0123456789", max_size=8))
def test_parse_label_non_integers_stay_stripped_text(text):
    t = text.strip()
    if re.fullmatch(r"[+-]?[0-9]+", t):
        assert parse_label(text) == int(t)
    else:
        assert parse_label(text) == t and type(parse_label(text)) is str


# ------------------------------------------------------------------ parse_cost
@pytest.mark.parametrize("value, exact, expected", [
    (3, False, 3), (-2, True, -2), ("3", False, 3), (" -4 ", False, -4), ("+5", True, 5),
    ("1/2", False, Fraction(1, 2)), (" -3 / 6 ", False, Fraction(-1, 2)), ("4/2", True, Fraction(2)),
    ("0.25", False, 0.25), ("0.25", True, Fraction(1, 4)), ("0.1", True, Fraction(1, 10)),
    ("1e3", False, 1000.0), ("1e-3", True, Fraction(1, 1000)), ("-.5", False, -0.5),
    (0.1, False, 0.1), (0.1, True, Fraction(1, 10)), (2.5, True, Fraction(5, 2)),
])
def test_parse_cost_values(value, exact, expected):
    got = parse_cost(value, exact=exact)
    assert got == expected and type(got) is type(expected)


@pytest.mark.parametrize("value, msg", [
    (True, "cost True is a bool; expected a number"),
    (False, "cost False is a bool; expected a number"),
    (None, "cost None is not a number"),
    ([1], "cost [1] is not a number"),
    ("abc", "cost 'abc' is not a number (expected e.g. 3, 1/2 or 0.25)"),
    ("", "cost '' is not a number"),
    (" 1/-2 ", "cost '1/-2' is not a number"),
    ("1/0", "cost '1/0' divides by zero"),
    (" 7 / 0 ", "cost '7 / 0' divides by zero"),
    ("inf", "cost 'inf' is not finite"),
    ("-Infinity", "cost '-Infinity' is not finite"),
    ("nan", "cost 'nan' is not finite"),
    ("1,5", "cost '1,5' is not a number"),
])
@pytest.mark.parametrize("exact", [False, True])
def test_parse_cost_refuses(value, msg, exact):
    with pytest.raises(ValueError, match=re.escape(msg)):
        parse_cost(value, exact=exact)


@given(st.integers(-10**6, 10**6), st.integers(1, 10**6))
def test_parse_cost_fraction_text(p, q):
    assert parse_cost(f"{p}/{q}") == Fraction(p, q)
    assert parse_cost(f" {p} / {q} ", exact=True) == Fraction(p, q)


@given(st.decimals(min_value=-10**6, max_value=10**6, places=4, allow_nan=False, allow_infinity=False))
def test_parse_cost_decimal_text(d):
    text = f"{d:f}"
    assume_decimal = "." in text
    exact = parse_cost(text, exact=True)
    assert exact == Fraction(text)
    assert isinstance(exact, (int, Fraction))
    inexact = parse_cost(text)
    if assume_decimal:
        assert type(inexact) is float and inexact == float(text)


# ------------------------------------------------------------------ CSV
CSV_TEXT = """# a comment line
state,input,next_state,cost

a, 0, b, 1
a,1,a,1/2
  # an indented comment
b,0,-1,3
-1,x,a,0
"""


def test_csv_basic(tmp_path):
    s = load_system(write(tmp_path / "sys.csv", CSV_TEXT))
    assert s.exact
    assert s.states == ("a", "b", -1)
    assert s.transitions == [("a", 0, "b", 1), ("a", 1, "a", Fraction(1, 2)), ("b", 0, -1, 3), (-1, "x", "a", 0)]
    assert all(type(c) is Fraction for *_, c in s.transitions)


def test_csv_header_case_and_spaces_and_other_suffixes(tmp_path):
    text = " State , INPUT,Next_State ,cost\na,0,a,2\n"
    for name in ("s.csv", "s.txt", "s", "s.CSV"):
        s = load_system(write(tmp_path / name, text))
        assert s.transitions == [("a", 0, "a", 2)]


def test_csv_decimal_makes_a_float_system(tmp_path):
    p = write(tmp_path / "s.csv", "a,0,b,1\nb,0,a,0.1\n")
    s = load_system(p)
    assert not s.exact
    assert s.transitions == [("a", 0, "b", 1.0), ("b", 0, "a", 0.1)]
    assert all(type(c) is float for *_, c in s.transitions)
    e = load_system(p, exact=True)
    assert e.exact
    assert e.transitions == [("a", 0, "b", 1), ("b", 0, "a", Fraction(1, 10))]
    f = load_system(write(tmp_path / "t.csv", "a,0,b,1\nb,0,a,1/3\n"), exact=False)
    assert not f.exact
    assert f.transitions == [("a", 0, "b", 1.0), ("b", 0, "a", 1 / 3)]


def test_csv_quoted_fields(tmp_path):
    s = load_system(write(tmp_path / "s.csv", '"a,b",0,"a,b",1\n" 2 ","#x",2,5\n'))
    assert s.states == ("a,b", 2)
    assert s.transitions == [("a,b", 0, "a,b", 1), (2, "#x", 2, 5)]


@pytest.mark.parametrize("text, msg", [
    ("a,0,b,1\nb,0,a\n", "line 2: expected 4 fields state,input,next_state,cost, got 3: ['b', '0', 'a']"),
    ("# c\n\na,0,b,1,9\n", "line 3: expected 4 fields state,input,next_state,cost, got 5: ['a', '0', 'b', '1', '9']"),
    ("a\n", "line 1: expected 4 fields state,input,next_state,cost, got 1: ['a']"),
    ("a,0,b,1\nb,0,a,abc\n", "line 2: cost 'abc' is not a number (expected e.g. 3, 1/2 or 0.25)"),
    ("a,0,b,1/0\n", "line 1: cost '1/0' divides by zero"),
    ("state,input,next_state,cost\na,0,b,inf\n", "line 2: cost 'inf' is not finite"),
    ("a,0,b,nan\n", "line 1: cost 'nan' is not finite"),
    ("a,0,b,\n", "line 1: cost '' is not a number"),
    ("a,0,b,1\nb,0,a,2\n\na, 0 ,c,3\n", "line 4: repeats the (state, input) pair ('a', 0) of line 1"),
])
def test_csv_errors_name_the_line(tmp_path, text, msg):
    with pytest.raises(SystemFileError, match=re.escape(msg)):
        load_system(write(tmp_path / "bad.csv", text))


@pytest.mark.parametrize("text", ["", "\n\n", "# only a comment\n", "state,input,next_state,cost\n# c\n"])
def test_csv_without_transitions(tmp_path, text):
    p = write(tmp_path / "empty.csv", text)
    with pytest.raises(SystemFileError, match=re.escape(f"{p}: no transitions found")):
        load_system(p)


def test_csv_line_numbers_after_a_multiline_quoted_field(tmp_path):
    p = write(tmp_path / "s.csv", 'a,0,a,1\n"b\nc",0,a,2\nx,0,a\n')
    with pytest.raises(SystemFileError) as err:
        load_system(p)
    assert str(err.value).startswith("line 4:"), str(err.value)


def test_system_file_error_is_a_value_error():
    assert issubclass(SystemFileError, ValueError)


def test_missing_file_is_an_os_error(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_system(tmp_path / "nope.csv")
    with pytest.raises(FileNotFoundError):
        load_system(str(tmp_path / "nope.json"))


# ------------------------------------------------------------------ JSON
def test_json_lists_and_objects(tmp_path):
    data = [["a", 0, "b", 1],
            {"state": "b", "input": "u", "next_state": "a", "cost": "1/2", "note": "extra keys are ignored"},
            [[1, "p"], "-2", "a", 3],
            ["-7", [0, 1], [1, "p"], -1]]
    s = load_system(write(tmp_path / "s.json", json.dumps(data)))
    assert s.exact
    assert s.states == ("a", "b", (1, "p"), -7)
    assert s.transitions == [("a", 0, "b", 1), ("b", "u", "a", Fraction(1, 2)), ((1, "p"), -2, "a", 3),
                             (-7, (0, 1), (1, "p"), -1)]


def test_json_float_costs_and_exact(tmp_path):
    p = write(tmp_path / "s.JSON", json.dumps([["a", 0, "a", 0.1], ["a", 1, "a", 2]]))
    s = load_system(p)
    assert not s.exact and s.transitions == [("a", 0, "a", 0.1), ("a", 1, "a", 2.0)]
    e = load_system(p, exact=True)
    assert e.exact and e.transitions == [("a", 0, "a", Fraction(1, 10)), ("a", 1, "a", 2)]
    i = load_system(write(tmp_path / "i.json", "[[0, 0, 0, 5]]"), exact=False)
    assert not i.exact and i.transitions == [(0, 0, 0, 5.0)]


def test_json_number_labels_stay_numbers(tmp_path):
    s = load_system(write(tmp_path / "s.json", json.dumps([[1.5, 2, "1.5", 1]])))
    assert s.states == (1.5, "1.5")
    assert type(s.transitions[0][1]) is int


@pytest.mark.parametrize("text, msg", [
    ('[["a", 0, "a", 1],\n ["b" 0]]', "line 2: invalid JSON: Expecting ','"),
    ("", "line 1: invalid JSON: Expecting value"),
    ('{"state": "a"}', "expected a JSON list of transitions"),
    ("3", "expected a JSON list of transitions"),
    ('[["a", 0, "a", 1], ["a", 1]]', "item 1: expected [state, input, next_state, cost], got ['a', 1]"),
    ('[["a", 0, "a", 1, 2]]', "item 0: expected [state, input, next_state, cost], got ['a', 0, 'a', 1, 2]"),
    ('["a,0,a,1"]', "item 0: expected [state, input, next_state, cost], got 'a,0,a,1'"),
    ('[{"state": "a", "input": 0, "next_state": "a"}]', "item 0: missing key(s) ['cost']"),
    ('[["a", 0, "a", 1], {"input": 0, "cost": 1}]', "item 1: missing key(s) ['state', 'next_state']"),
    ('[["a", 0, "a", true]]', "item 0: cost True is a bool; expected a number"),
    ('[["a", 0, "a", null]]', "item 0: cost None is not a number"),
    ('[["a", 0, "a", [1]]]', "item 0: cost [1] is not a number"),
    ('[["a", 0, "a", "x"]]', "item 0: cost 'x' is not a number"),
    ('[["a", 0, "a", "1/0"]]', "item 0: cost '1/0' divides by zero"),
    ('[["a", 0, "a", 1], ["a", "0", "a", 2]]', "item 1: repeats the (state, input) pair ('a', 0) of item 0"),
    ("[]", "no transitions found"),
])
def test_json_errors_name_the_item(tmp_path, text, msg):
    with pytest.raises(SystemFileError, match=re.escape(msg)):
        load_system(write(tmp_path / "bad.json", text))


@pytest.mark.parametrize("text, shown", [('[["a", 0, "a", NaN]]', "nan"), ('[["a", 0, "a", 1e400]]', "inf"),
                                         ('[["a", 0, "a", -Infinity]]', "-inf")])
def test_json_non_finite_float_costs(tmp_path, text, shown):
    p = write(tmp_path / "nf.json", text)
    with pytest.raises(SystemFileError, match=re.escape(f"cost of transition #0 ('a', 0, 'a', {shown}) is {shown}")):
        load_system(p)
    with pytest.raises(SystemFileError, match=r"^item 0: "):
        load_system(p, exact=True)


@pytest.mark.parametrize("text", ['[[{"a": 1}, 0, 0, 1]]', '[[0, [1, {"a": 2}], 0, 1]]'])
def test_json_unhashable_label_is_a_system_file_error(tmp_path, text):
    with pytest.raises(SystemFileError, match=r"item 0"):
        load_system(write(tmp_path / "d.json", text))


def test_json_unhashable_next_state_is_a_system_file_error(tmp_path):
    # only the (state, input) pair is hashed by the reader; the next state reaches FiniteSystem's own check
    p = write(tmp_path / "d.json", '[[0, 0, 0, 1], [0, 1, {"b": 0}, 1]]')
    with pytest.raises(SystemFileError, match=re.escape(
            "transition #1 (0, 1, {'b': 0}, 1): next state {'b': 0} is unhashable (dict)")):
        load_system(p)


# ------------------------------------------------------------------ round trips
text_labels = st.text(alphabet="abcxyz_ ,\"'", min_size=1, max_size=4).map(str.strip).filter(
    lambda t: t and not t.startswith("#") and t.lower() not in ("state", "input", "next_state", "cost"))
labels = st.one_of(st.integers(-5, 20), text_labels)
exact_costs = st.one_of(st.integers(-100, 100), st.builds(Fraction, st.integers(-120, 120), st.integers(1, 12)))
float_costs = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)


@st.composite
def transition_lists(draw, costs):
    states = draw(st.lists(labels, min_size=1, max_size=5, unique=True))
    inputs = draw(st.lists(labels, min_size=1, max_size=3, unique=True))
    pairs = draw(st.lists(st.tuples(st.sampled_from(states), st.sampled_from(inputs)), min_size=1, max_size=10,
                          unique=True))
    return [(x, u, draw(st.sampled_from(states)), draw(costs)) for x, u in pairs]


def cost_text(c):
    return f"{c.numerator}/{c.denominator}" if isinstance(c, Fraction) else repr(c)


def write_csv(path, transitions, header):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        if header:
            w.writerow(["state", "input", "next_state", "cost"])
        for x, u, y, c in transitions:
            w.writerow([x, u, y, cost_text(c)])


ROUND_TRIP = settings(max_examples=60, suppress_health_check=[HealthCheck.function_scoped_fixture])


@ROUND_TRIP
@given(ts=transition_lists(exact_costs), header=st.booleans())
def test_csv_round_trip_exact(tmp_path, ts, header):
    p = tmp_path / "rt.csv"
    write_csv(p, ts, header)
    s = load_system(p)
    assert s.exact
    assert s.transitions == ts
    assert s.transitions == FiniteSystem.from_transitions(ts).transitions
    assert s.states == FiniteSystem.from_transitions(ts).states


@ROUND_TRIP
@given(ts=transition_lists(float_costs))
def test_csv_round_trip_float(tmp_path, ts):
    p = tmp_path / "rt.csv"
    write_csv(p, ts, True)
    s = load_system(p)
    assert not s.exact  # every float's repr is a decimal ("2.0", "1e-07")
    assert s.transitions == ts
    assert all(type(c) is float for *_, c in s.transitions)
    e = load_system(p, exact=True)
    assert e.exact and e.transitions == [(x, u, y, Fraction(repr(c))) for x, u, y, c in ts]
    f = load_system(p, exact=False)
    assert not f.exact and f.transitions == [(x, u, y, float(c)) for x, u, y, c in ts]


json_labels = st.recursive(labels, lambda inner: st.lists(inner, max_size=2).map(tuple), max_leaves=3)


@st.composite
def json_transition_lists(draw, costs):
    states = draw(st.lists(json_labels, min_size=1, max_size=5, unique=True))
    inputs = draw(st.lists(json_labels, min_size=1, max_size=3, unique=True))
    pairs = draw(st.lists(st.tuples(st.sampled_from(states), st.sampled_from(inputs)), min_size=1, max_size=10,
                          unique=True))
    return [(x, u, draw(st.sampled_from(states)), draw(costs)) for x, u in pairs]


def to_json(label):
    return [to_json(t) for t in label] if isinstance(label, tuple) else label


@ROUND_TRIP
@given(ts=json_transition_lists(st.one_of(exact_costs, float_costs)), as_objects=st.booleans())
def test_json_round_trip(tmp_path, ts, as_objects):
    items = []
    for x, u, y, c in ts:
        cj = cost_text(c) if isinstance(c, Fraction) else c
        row = [to_json(x), to_json(u), to_json(y), cj]
        items.append(dict(zip(["state", "input", "next_state", "cost"], row)) if as_objects else row)
    p = tmp_path / "rt.json"
    p.write_text(json.dumps(items))
    s = load_system(p)
    all_exact = not any(isinstance(c, float) for *_, c in ts)
    assert s.exact is all_exact
    assert s.transitions == [(x, u, y, c if all_exact else float(c)) for x, u, y, c in ts]
    e = load_system(p, exact=True)
    assert e.transitions == [(x, u, y, Fraction(repr(c)) if isinstance(c, float) else c) for x, u, y, c in ts]
    assert all(not isinstance(c, float) for *_, c in e.transitions)


def test_round_trip_of_a_library_system(tmp_path):
    from finite_empc.models import motivating_example

    system = motivating_example()
    p = tmp_path / "m.csv"
    write_csv(p, system.transitions, True)
    back = load_system(p)
    assert back.exact == system.exact
    assert back.transitions == system.transitions
    q = tmp_path / "m.json"
    q.write_text(json.dumps([[to_json(x), to_json(u), to_json(y), cost_text(Fraction(c))]
                             for x, u, y, c in system.transitions]))
    assert load_system(q).transitions == system.transitions
