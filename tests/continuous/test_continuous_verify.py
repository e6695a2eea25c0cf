"""Tests of finite_empc.continuous.verify_closed_loop: a candidate loop checked step by step against certified optima."""

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from finite_empc.continuous import closed_loop, oscillator_model, solve_ocp, verify_closed_loop
from finite_empc.continuous.examples import growth_model


@pytest.fixture(scope="module")
def osc():
    return oscillator_model()


@pytest.fixture(scope="module")
def threads():
    with ThreadPoolExecutor(2) as ex:
        yield ex


def _tie_model():
    from finite_empc.continuous.model import ContinuousModel
    from finite_empc.continuous.structure import LinearCubic

    A, B = np.diag([0.5, 0.5]), np.eye(2)
    return ContinuousModel("tie", lambda x, u, ops: ops.mtimes(A, x) + ops.mtimes(B, u), lambda x, u, ops: x[0] ** 3,
                           [-1.0, -1.0], [1.0, 1.0], [-0.1, -0.1], [0.1, 0.1], structure=LinearCubic(A, B, 0, 1.0))


def test_the_certified_loop_is_confirmed_and_each_step_is_an_independent_certified_optimum(osc, threads):
    cl = closed_loop(osc, "x0^1", 4, "undiscounted", steps=5, solver="global")  # moves: x0^1 is left at once
    check = verify_closed_loop(osc, "x0^1", 4, "undiscounted", cl.inputs, executor=threads)
    assert check.verdict == "confirmed" and check.decided_at is None and check.periodic_from is None
    assert len(check.steps) == 5 and [s.step for s in check.steps] == list(range(5))
    assert np.abs(check.states - cl.states).max() <= 1e-12
    for s in check.steps:
        plan = solve_ocp(osc, s.state, 4, "undiscounted", solver="global")
        assert plan.certified and abs(plan.value - s.value) <= 2e-9
        assert s.verdict == "agrees" and s.determined and s.distance <= 1e-6 and s.gap <= 1e-9
        assert math.isnan(s.candidate_value) and math.isnan(s.candidate_bound)  # no fixed-input search needed
    assert "confirmed" in check.summary() and "of the 5 given" in check.summary()


def test_a_periodic_candidate_is_checked_up_to_its_cycle_with_the_default_pool(osc):
    cl = closed_loop(osc, "x0^1", 9, "undiscounted", steps=4, solver="global")  # N = 9 waits at x0^1
    check = verify_closed_loop(osc, "x0^1", 9, "undiscounted", cl.inputs)
    assert (check.periodic_from, check.period) == (1, 1) and len(check.steps) == 1
    # a proven lower bound: the margin searches start from the optimum's tree and prove just their cutoff (2e-6)
    assert check.verdict == "confirmed" and check.steps[0].determined and check.least_margin >= 1e-6


def test_a_changed_input_is_refuted_where_it_changes(osc, threads):
    cl = closed_loop(osc, "x0^1", 4, "undiscounted", steps=4, solver="global")
    u = cl.inputs.copy()
    u[2] = -u[2]
    check = verify_closed_loop(osc, "x0^1", 4, "undiscounted", u, executor=threads)
    assert [s.verdict for s in check.steps[:2]] == ["agrees", "agrees"]
    assert check.steps[2].verdict == "differs" and check.steps[2].distance > 1e-3
    assert check.verdict == "refuted" and check.decided_at == 2 and "refuted at step 2" in check.summary()
    zero = verify_closed_loop(osc, "x0^1", 3, "undiscounted", np.zeros((2, 2)), executor=threads)
    assert zero.verdict == "refuted" and zero.decided_at == 0


def test_a_planted_tie_makes_the_candidate_one_of_the_mpc_loops(threads):
    """u_1 = -0.1 is optimal and u_2 does not matter: no margin separates the optimal first inputs, so a candidate
    that applies one of them is consistent (an MPC loop, not the only one), not confirmed; one that does not is
    refuted by the search with its first input fixed, even within the tie distance of an optimal one."""
    m = _tie_model()
    for u2 in (0.0, 0.05):  # the optimum found starts within match of the first, 0.003 from the second
        check = verify_closed_loop(m, [0.4, 0.3], 2, "undiscounted", [[-0.1, u2]], executor=threads)
        s = check.steps[0]
        assert s.certified and not s.determined and s.verdict == "near-tie"
        assert check.verdict == "consistent" and check.decided_at is None and check.near_ties == (0,)
        assert "consistent" in check.summary() and "near-tie at step 0" in check.summary()
        if s.distance > 1e-6:  # the fixed-input search ran: a plan starting with the candidate's input, tied
            assert s.candidate_value <= s.value + 1e-6 and s.candidate_bound <= s.candidate_value
    for u1 in (0.0, -0.0995):  # 0.1 and 5e-4 from the optimal u_1: x_1(1)^3 costs 0.007 and 1.5e-5 more
        check = verify_closed_loop(m, [0.4, 0.3], 2, "undiscounted", [[u1, 0.0]], executor=threads)
        s = check.steps[0]
        assert s.certified and not s.determined and s.verdict == "differs"
        assert s.candidate_bound >= s.value + 1e-6 and check.verdict == "refuted" and check.decided_at == 0


def test_candidate_inputs_are_projected_into_the_box(osc, threads):
    check = verify_closed_loop(osc, "x0^1", 2, "undiscounted", [[-0.3, 0.1]], executor=threads)
    assert check.projection == pytest.approx(0.2) and check.inputs[0].tolist() == [-0.1, 0.1]


@pytest.mark.parametrize("kwargs, exc, match", [
    (dict(inputs=np.zeros((0, 2))), ValueError, "inputs: expected shape"),
    (dict(inputs=np.zeros((3, 3))), ValueError, "inputs: expected shape"),
    (dict(inputs=[[0.0, 0.0], [np.nan, 0.0]]), ValueError, r"inputs\[1\]"),
    (dict(match=1e-2), ValueError, "match=0.01 > tie_distance"),
    (dict(tie_tolerance=0), ValueError, "tie_tolerance=0"),
    (dict(time_limit=0), ValueError, "time_limit=0"),
    (dict(horizon=0), ValueError, "horizon"),
    (dict(apply=0), ValueError, "apply"),
    (dict(apply=4), ValueError, "apply=4: expected at most horizon=3"),
])
def test_bad_input(osc, kwargs, exc, match):
    args = dict(x0="x0^1", horizon=3, discount="undiscounted", inputs=np.zeros((2, 2)))
    args.update(kwargs)
    with pytest.raises(exc, match=match):
        verify_closed_loop(osc, **args)


def test_a_model_without_the_structure_or_not_a_model():
    with pytest.raises(ValueError, match="structure"):
        verify_closed_loop(growth_model(), "x0", 2, "undiscounted", [[1.0]])
    with pytest.raises(TypeError, match="ContinuousModel"):
        verify_closed_loop(object(), "x0", 2, "undiscounted", [[1.0]])


def test_the_papers_fig_ss_loop_from_x0_2_at_short_horizons(osc, threads):
    """The paper's x0^2 loop (the corner input at every step, a 6-cycle around x0^1): the certified MPC keeps it at
    N = 3 and leaves it at step 2 at N = 9 (measured; at N = 27, the paper's horizon, see ``paper --certify``)."""
    from finite_empc.paper.certified import paper_loop_inputs

    U = paper_loop_inputs(osc, "x0^2")
    assert U.shape == (60, 2) and np.abs(U - [-0.1, 0.1]).max() <= 2e-8
    short = verify_closed_loop(osc, "x0^2", 3, "undiscounted", U, executor=threads)
    assert short.verdict == "confirmed" and (short.periodic_from, short.period) == (6, 6) and len(short.steps) == 6
    assert short.projection == pytest.approx(1e-8, rel=1e-3)
    nine = verify_closed_loop(osc, "x0^2", 9, "undiscounted", U, executor=threads)
    assert nine.verdict == "refuted" and nine.decided_at == 2
    s = nine.steps[2]
    plan = solve_ocp(osc, s.state, 9, "undiscounted", solver="global")  # independently: the optimum leaves the cycle
    assert plan.certified and np.abs(plan.inputs[0] - [-0.1, 0.1]).max() > 1e-3


def test_a_p_step_loop_is_checked_per_solve_with_its_whole_block(osc, threads):
    """p-step MPC (apply = 2, N = 5) solves at t = 0, 2, 4 and applies two inputs each time: the certified p-step loop is
    confirmed block by block, and a change in the second input of a block is refuted at that block's solve."""
    cl = closed_loop(osc, "x0^1", 5, "undiscounted", steps=6, apply=2, solver="global")
    check = verify_closed_loop(osc, "x0^1", 5, "undiscounted", cl.inputs, apply=2, executor=threads)
    assert check.apply == 2 and [s.step for s in check.steps] == [0, 2, 4]
    assert check.verdict == "confirmed" and "solves of 2 inputs each" in check.summary()
    for s in check.steps:
        assert s.input.shape == (2, 2) and s.first_input.shape == (2, 2) and s.verdict == "agrees"
        plan = solve_ocp(osc, s.state, 5, "undiscounted", solver="global")
        assert np.abs(plan.inputs[:2] - s.input).max() <= 1e-6
    u = cl.inputs.copy()
    u[3] = -u[3]  # the second input of the block applied at t = 2
    bad = verify_closed_loop(osc, "x0^1", 5, "undiscounted", u, apply=2, executor=threads)
    assert bad.verdict == "refuted" and bad.decided_at == 2 and bad.steps[1].distance > 1e-3
    one = verify_closed_loop(osc, "x0^1", 5, "undiscounted", u, executor=threads)  # as 1-step MPC: another loop
    assert [s.step for s in one.steps][:2] == [0, 1] and one.apply == 1


def test_a_free_last_input_of_the_block_makes_p_step_mpc_set_valued(osc, threads):
    """With apply = N the block's last input u(N-1) enters no stage cost (only x(N), which costs nothing): the p-step
    MPC is set-valued, which only the block margin sees (the candidate applies one of its blocks: consistent, not
    confirmed); the first-input check (apply = 1) of the same state decides."""
    plan = solve_ocp(osc, "x0^1", 3, "undiscounted", solver="global")
    block = verify_closed_loop(osc, "x0^1", 3, "undiscounted", plan.inputs, apply=3, executor=threads)
    s = block.steps[0]
    assert s.certified and not s.determined and s.verdict == "near-tie"
    assert block.verdict == "consistent" and block.decided_at is None and block.near_ties == (0,)
    other = plan.inputs.copy()
    other[2] = -other[2] if np.abs(other[2]).max() > 0.01 else [0.1, 0.1]  # another last input: as good
    assert verify_closed_loop(osc, "x0^1", 3, "undiscounted", other, apply=3, executor=threads).verdict == "consistent"
    first = verify_closed_loop(osc, "x0^1", 3, "undiscounted", plan.inputs[:1], executor=threads)
    assert first.steps[0].determined and first.verdict == "confirmed"


def test_a_periodic_p_step_candidate_repeats_at_solve_times():
    from finite_empc.continuous.verify import _cycle

    X = np.array([[0.0], [1.0], [0.0], [1.0], [0.0]])  # period 2 at every time, but at the solve times of apply = 4?
    assert _cycle(X, 1e-12) == (2, 2)
    assert _cycle(X, 1e-12, 4) == (4, 4)  # x(4) = x(0): a period of one solve
    assert _cycle(X, 1e-12, 3) is None  # x(3) != x(0)
