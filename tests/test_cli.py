"""The command line: each subcommand, --json, and bad transition files."""

import json
import re
from fractions import Fraction

import pytest

from finite_empc.cli import main
from finite_empc.io import SystemFileError, load_system

MOTIVATING_CSV = "state,input,next_state,cost\n-1,-1,-1,1\n-1,0,0,1\n0,1,1,0\n1,0,0,3/2\n"


@pytest.fixture
def csv_file(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text(MOTIVATING_CSV)
    return p


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_load_csv_and_json_agree(tmp_path, csv_file):
    j = tmp_path / "m.json"
    j.write_text(json.dumps([[-1, -1, -1, 1], {"state": -1, "input": 0, "next_state": 0, "cost": 1},
                             [0, 1, 1, 0], [1, 0, 0, "3/2"]]))
    a, b = load_system(csv_file), load_system(j)
    assert a.transitions == b.transitions
    assert a.exact and a.transitions[-1][3] == Fraction(3, 2)


def test_decimals_float_unless_exact(tmp_path):
    p = tmp_path / "d.csv"
    p.write_text("a,0,a,0.1\n")
    assert not load_system(p).exact
    s = load_system(p, exact=True)
    assert s.exact and s.transitions[0][3] == Fraction(1, 10)


@pytest.mark.parametrize("text,where,what", [
    ("a,0,a\n", "line 1", "expected 4 fields"),
    ("# c\na,0,a,1\na,1,b,x\n", "line 3", "not a number"),
    ("a,0,a,1\na,0,b,2\n", "line 2", "repeats the (state, input) pair"),
    ("a,0,a,nan\n", "line 1", "not finite"),
    ("a,0,a,1/0\n", "line 1", "divides by zero"),
    ("", "", "no transitions"),
])
def test_bad_csv_names_line(tmp_path, capsys, text, where, what):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(SystemFileError, match=re.escape(what)) as err:
        load_system(p)
    assert where in str(err.value)
    code, out, errtext = run(capsys, "orbit", p)
    assert code == 2 and out == "" and what in errtext


@pytest.mark.parametrize("text,what", [
    ("{", "invalid JSON"), ('{"a": 1}', "expected a JSON list"), ("[[1, 2, 3]]", "item 0"),
    ('[{"state": 1}]', "missing key"),
])
def test_bad_json(tmp_path, text, what):
    p = tmp_path / "bad.json"
    p.write_text(text)
    with pytest.raises(SystemFileError, match=what):
        load_system(p)


def test_missing_file(capsys, tmp_path):
    code, out, err = run(capsys, "orbit", tmp_path / "nope.csv")
    assert code == 2 and out == "" and "nope.csv" in err


def test_solve_human_and_json(capsys, csv_file):
    code, out, _ = run(capsys, "solve", csv_file, "--horizon", 3, "--discount", "undiscounted", "--x0", -1)
    assert code == 0 and "(infeasible)" not in out
    assert "optimal open loop" in out
    code, out, _ = run(capsys, "solve", csv_file, "--horizon", 3, "--discount", "undiscounted", "--x0", -1, "--json")
    data = json.loads(out)
    assert data["values"][2] == {"n": 3, "value": 2, "first_inputs": [-1]}
    assert data["open_loop"]["inputs"] == [-1, 0, 1]
    code, out, _ = run(capsys, "solve", csv_file, "--horizon", 2, "--discount", "exponential:1/2", "--json")
    assert [d["state"] for d in json.loads(out)["values"]] == [-1, 0, 1]


def test_solve_errors(capsys, csv_file):
    code, out, err = run(capsys, "solve", csv_file, "--horizon", 3, "--x0", 7)
    assert code == 2 and "not a state" in err and out == ""
    code, out, err = run(capsys, "solve", csv_file, "--horizon", 3, "--discount", "cubic")
    assert code == 2 and "--discount" in err


def test_orbit(capsys, csv_file):
    code, out, _ = run(capsys, "orbit", csv_file, "--json")
    data = json.loads(out)
    assert data["l_star"] == "3/4" and data["period"] == 2 and data["margin"] == "1/4"
    assert data["states"] == [0, 1]
    code, out, _ = run(capsys, "orbit", csv_file)
    assert "strictly dissipative" in out


def test_closed_loop_schemes(capsys, csv_file):
    code, out, _ = run(capsys, "closed-loop", csv_file, "--x0", -1, "--horizon", 3, "--scheme", "undiscounted", "--json")
    data = json.loads(out)
    assert set(data["states"]) == {-1} and data["average_cost"] == 1
    code, out, _ = run(capsys, "closed-loop", csv_file, "--x0", -1, "--horizon", 3, "--scheme", "linear", "--json")
    assert json.loads(out)["average_cost"] == "3/4"
    code, out, _ = run(capsys, "closed-loop", csv_file, "--x0", -1, "--horizon", 3, "--scheme", "pstep", "--json")
    data = json.loads(out)
    assert data["apply"] == 2 and data["average_cost"] == "3/4"
    code, out, err = run(capsys, "closed-loop", csv_file, "--x0", -1, "--horizon", 3, "--apply", 4)
    assert code == 2 and "--apply" in err


def test_demo(capsys):
    code, out, _ = run(capsys, "demo", "--horizon", 5, "--json")
    data = json.loads(out)
    assert [r["linear"] for r in data["rows"]] == [0, "-1/2", "-1/6", "-3/8", "-1/5"]
    assert data["max_deviation_from_paper"] < 1e-12
