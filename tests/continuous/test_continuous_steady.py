"""mpc_steady_state: the growth model's closed-loop steady states against Fig. 'conv_speed' of the paper."""

import math

import numpy as np
import pytest

pytest.importorskip("casadi")

from finite_empc.continuous.examples import growth_model
from finite_empc.continuous.steady import SteadyStateError, mpc_steady_state
from finite_empc.paper.data import paper_by_horizon

XS = 1.7 ** (1 / 0.66)
L_STAR = -math.log(5 * XS**0.34 - XS)


@pytest.fixture(scope="module")
def model():
    return growth_model()


@pytest.mark.parametrize(("discount", "N"), [("linear", 2), ("linear", 10), ("linear", 100), ("undiscounted", 3)])
def test_matches_the_paper(model, discount, N):
    paper = paper_by_horizon("conv_speed")[discount]
    if N not in paper:  # N = 100 is not printed: the neighbours 92 and 109 bracket it
        lo, hi = max(n for n in paper if n < N), min(n for n in paper if n > N)
        ss_lo, ss_hi = (mpc_steady_state(model, n, discount, x0=[2.2]) for n in (lo, hi))
        for n, ss in ((lo, ss_lo), (hi, ss_hi)):
            assert abs((ss.average_cost - L_STAR) / paper[n] - 1) < 1e-5
    ss = mpc_steady_state(model, N, discount, x0=[1.0])
    assert ss.solver == "ipopt" and ss.tolerance == 1e-14 and ss.horizon == N and ss.discount == discount
    assert ss.residual <= ss.xtol and ss.plan.max_violation == 0.0
    x = float(ss.state[0])
    assert ss.plan.states[0, 0] == x and abs(ss.plan.inputs[0, 0] - x) <= ss.xtol
    assert ss.average_cost == pytest.approx(float(model.stage_cost([x], ss.plan.inputs[0])), abs=0)
    if N in paper:
        assert abs((ss.average_cost - L_STAR) / paper[N] - 1) < 1e-5
    else:
        assert ss_lo.average_cost > ss.average_cost > ss_hi.average_cost


def test_plain_iteration_and_a_warm_start_agree(model):
    a = mpc_steady_state(model, 10, x0=[1.0], accelerate=False, max_steps=200)
    b = mpc_steady_state(model, 10, x0=[1.8], rate=0.34, seed=np.full((10, 1), 1.8))
    assert abs(a.state[0] - b.state[0]) < 1e-12 and b.solves < a.solves


def test_bad_horizon(model):
    with pytest.raises(ValueError, match="horizon"):
        mpc_steady_state(model, 0)
    with pytest.raises(TypeError, match="horizon"):
        mpc_steady_state(model, 2.5)


def test_not_settling_is_a_clear_error(model):
    with pytest.raises(SteadyStateError, match="did not settle within 3 solves"):
        mpc_steady_state(model, 10, x0=[1.0], accelerate=False, max_steps=3)
