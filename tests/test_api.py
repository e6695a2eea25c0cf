"""The public face: every main verb is a top-level function, subpackages resolve lazily, one name per concept."""

import inspect
import subprocess
import sys
from fractions import Fraction

import numpy as np
import pytest

import finite_empc as fe
from finite_empc.models import motivating_example

VERBS = ["solve", "cost", "trajectory", "optimal_orbit", "orbit_costs", "storage_function", "reachability",
         "rotated_cost", "closed_loop", "horizon_sweep"]


@pytest.mark.parametrize("name", VERBS)
def test_main_verbs_are_top_level_functions(name):
    assert inspect.isfunction(getattr(fe, name)), f"finite_empc.{name} is not a function"


def test_closed_loop_is_callable_from_the_top_level():
    r = fe.closed_loop(motivating_example(), -1, horizon=3, steps=4)
    assert isinstance(r, fe.ClosedLoop) and r.discount == fe.linear() and isinstance(r.discount, fe.Discount)
    assert r.average_cost == Fraction(3, 4) and r.excess_average_cost == 0


def test_submodules_resolve_lazily_without_importing_hypothesis_or_matplotlib():
    code = ("import sys, finite_empc as fe\n"
            "assert 'hypothesis' not in sys.modules and 'matplotlib' not in sys.modules, 'eager import'\n"
            "for name in ('models', 'theory', 'grid', 'strategies', 'mpc', 'orbits', 'continuous', 'errors'):\n"
            "    assert getattr(fe, name).__name__ == 'finite_empc.' + name\n"
            "assert 'hypothesis' in sys.modules\n")
    subprocess.run([sys.executable, "-c", code], check=True)
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        fe.nonexistent  # noqa: B018


def test_discount_forms_are_uniform():
    s = motivating_example()
    for form in ("linear", fe.linear, fe.linear()):
        assert fe.solve(s, 3, form).discount == fe.linear()
    assert fe.solve(s, 3, "exponential:1/2").discount == fe.exponential(Fraction(1, 2))
    with pytest.raises(ValueError, match="needs a base b > 0, e.g. 'exponential:9/10'"):
        fe.solve(s, 3, "exponential")
    with pytest.raises(ValueError, match="needs a base"):
        fe.solve(s, 3, fe.exponential)
    with pytest.raises(ValueError, match="unknown discount 'geometric'"):
        fe.solve(s, 3, "geometric")


def test_results_are_result_objects():
    s = motivating_example()
    sol = fe.solve(s, 3)
    ol = sol.open_loop(-1, 3)
    assert isinstance(ol, fe.OpenLoop) and ol.states[0] == -1 and len(ol.inputs) == 3
    states, inputs = ol  # still unpacks
    tr = fe.trajectory(s, -1, ol.inputs)
    assert isinstance(tr, fe.Trajectory) and tr.states == ol.states and len(tr.costs) == 3
    sweep = fe.horizon_sweep(s, -1, [2, 3], T0=2)
    assert isinstance(sweep, fe.SweepResult) and len(sweep) == 6
    assert sweep.series("excess", "undiscounted") == {2: 0, 3: Fraction(1, 4)}
    assert isinstance(sweep["excess"], np.ndarray)
    with pytest.raises(KeyError, match="no column 'nope'"):
        sweep["nope"]


def test_errors_can_be_caught_apart_from_bad_arguments():
    s = fe.FiniteSystem.from_transitions([("a", 0, "b", 1)])
    sol = fe.solve(s, 2, "undiscounted")
    with pytest.raises(fe.InfeasibleError, match="horizon=2 is infeasible from state 'a'"):
        sol.open_loop("a", 2)
    with pytest.raises(fe.InfeasibleError, match="closed loop infeasible"):
        fe.closed_loop(s, "a", horizon=1, steps=2, l_star=0)
    assert issubclass(fe.InfeasibleError, ValueError) and issubclass(fe.CertificateError, RuntimeError)


def test_one_name_for_l_star_and_ties():
    s = motivating_example()
    orbit = fe.optimal_orbit(s)
    assert orbit.l_star == Fraction(3, 4) and not hasattr(orbit, "mean_cost")
    assert "l_star" in inspect.signature(fe.closed_loop).parameters
    assert "ties" in inspect.signature(fe.closed_loop).parameters
    assert "ties" in inspect.signature(fe.horizon_sweep).parameters
    assert fe.orbit_costs(s, 4).at_period(2) == Fraction(3, 4)
