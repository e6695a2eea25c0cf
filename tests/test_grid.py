"""Tests of finite_empc.grid: axes, grids, the two transition rules, pruning, locate (refinement: test_refine.py)."""

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from finite_empc.continuous.refine import refine_orbit
from finite_empc.grid import (
    Grid,
    GriddedSystem,
    graded_axis,
    inner_linear_system,
    input_grid_system,
    prune_dead_ends,
    uniform_axis,
)
from finite_empc.models import harmonic_oscillator, oscillator_initial_states


# ------------------------------------------------------------------ independent brute force
def karp_min_mean(n, source, target, cost):
    """Minimum cycle mean by Karp's theorem (all start states at once), brute force."""
    INF = math.inf
    D = np.full((n + 1, n), INF)
    D[0] = 0.0
    for k in range(1, n + 1):
        cand = D[k - 1][source] + cost
        np.minimum.at(D[k], target, cand)
    best = INF
    for v in range(n):
        if D[n, v] == INF:
            continue
        worst = max((D[n, v] - D[k, v]) / (n - k) for k in range(n) if D[k, v] < INF)
        best = min(best, worst)
    return best


def prune_brute(n, edges):
    alive = set(range(n))
    while True:
        new = {x for x in alive if any(s == x and t in alive for s, t in edges)}
        if new == alive:
            return alive
        alive = new


# ------------------------------------------------------------------ axes
def test_uniform_axis_aligned_point_lies_exactly_on_it():
    a = (0.1 / (2 * math.pi / 6)) * -1
    axis = uniform_axis(-1, 1, spacing=0.0123, align=a, include_ends=True)
    assert a in axis  # exactly, not approximately
    assert axis[0] == -1 and axis[-1] == 1
    inner = axis[1:-1]
    assert np.allclose(np.diff(inner), 0.0123)
    assert inner[0] - 0.0123 < -1 and inner[-1] + 0.0123 > 1


def test_uniform_axis_num_and_extra_points():
    assert uniform_axis(0, 2, num=5).tolist() == [0, 0.5, 1, 1.5, 2]
    assert uniform_axis(0, 2, num=3, extra=[0.25, 1.0]).tolist() == [0, 0.25, 1, 2]  # 1.0 counts once


@pytest.mark.parametrize("kwargs, match", [
    (dict(), "exactly one"),
    (dict(spacing=0.1, num=3), "exactly one"),
    (dict(spacing=-0.1), "spacing"),
    (dict(num=1), "num"),
    (dict(spacing=0.1, align=5.0), "align"),
    (dict(spacing=0.1, extra=[3.0]), "extra point"),
])
def test_uniform_axis_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        uniform_axis(0, 1, **kwargs)


def test_graded_axis_is_geometric_around_centre():
    axis = graded_axis(0.1, 10, 2.0, first_step=1e-3, ratio=1.5)
    assert 2.0 in axis and axis[0] == 0.1 and axis[-1] == 10
    right = axis[axis >= 2.0][:-1]  # without the end point
    steps = np.diff(right)
    assert np.isclose(steps[0], 1e-3)
    assert np.allclose(steps[1:] / steps[:-1], 1.5)
    left = axis[(axis <= 2.0) & (axis > 0.1)]
    assert np.allclose(np.diff(left)[::-1][:5], steps[:5])  # symmetric near the centre


def test_graded_axis_bad_input():
    with pytest.raises(ValueError, match="center"):
        graded_axis(0, 1, 2, first_step=0.1, ratio=2)
    with pytest.raises(ValueError, match="ratio"):
        graded_axis(0, 1, 0.5, first_step=0.1, ratio=0.5)


# ------------------------------------------------------------------ grids
@settings(max_examples=50)
@given(st.lists(st.floats(-2, 2), min_size=2, max_size=6, unique=True),
       st.lists(st.floats(-2, 2), min_size=1, max_size=6, unique=True),
       st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)), min_size=1, max_size=5))
def test_nearest_matches_brute_force(a0, a1, points):
    g = Grid.from_axes(sorted(a0), sorted(a1))
    pts = g.points()
    got = g.nearest(np.array(points))
    for p, k in zip(points, got):
        d = np.sum((pts - p) ** 2, axis=1)
        assert d[k] <= d.min() + 1e-12


def test_grid_rejects_unsorted_axis():
    with pytest.raises(ValueError, match="axis 1"):
        Grid.from_axes([0, 1], [1, 0])
    with pytest.raises(ValueError, match="dimension"):
        Grid.from_axes([0, 1]).nearest([0.0, 1.0])


# ------------------------------------------------------------------ pruning
@settings(max_examples=80)
@given(st.integers(1, 7).flatmap(lambda n: st.tuples(
    st.just(n), st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), min_size=1, max_size=15))))
def test_prune_matches_brute_force(case):
    n, edges = case
    src = np.array([s for s, _ in edges])
    tgt = np.array([t for _, t in edges])
    alive, keep = prune_dead_ends(n, src, tgt)
    assert set(np.flatnonzero(alive).tolist()) == prune_brute(n, edges)
    assert keep.tolist() == [bool(alive[s] and alive[t]) for s, t in edges]


# ------------------------------------------------------------------ the inner rule
def shift_system(points, admissible=None, cost=None):
    g = Grid.from_axes(points)
    return inner_linear_system(g, [[0.0]], [[1.0]], input_lo=points[0], input_hi=points[-1],
                               cost=cost or (lambda x, u: (x[:, 0] - 1) ** 2 + u[:, 0]), admissible=admissible)


def test_hand_example_x_plus_u():
    # x+ = u on {0, 1, 2, 3}, u <= x + 1 (grow by at most one), cost l = -sqrt(x) + u/2:
    # steady states cost -sqrt(x) + x/2: 0, -0.5, -0.414, -0.232 -> best steady state x = 1 (-0.5);
    # the 2-cycle (1, 2): mean (-1 + 1 + -sqrt2 + 0.5)/2 = -0.457 is worse.
    s = shift_system([0.0, 1.0, 2.0, 3.0], admissible=lambda x, u: u[:, 0] <= x[:, 0] + 1,
                     cost=lambda x, u: -np.sqrt(x[:, 0]) + u[:, 0] / 2)
    assert isinstance(s, GriddedSystem) and s.rule == "inner"
    assert s.n_states == 4 and s.n_transitions == 3 + 3 + 4 + 4 - 1  # rows: 0->{0,1}, 1->{0,1,2}, 2->all, 3->all
    assert [y for _, y, _ in s.transitions_from(1)] == [0, 1, 2]  # grid order = first-listed order
    lstar = karp_min_mean(s.n_states, s.tails, s.heads, s.costs)
    assert lstar == pytest.approx(-0.5)
    ref = refine_orbit(s, [1])
    assert ref.period == 1 and ref.gap == pytest.approx(ref.grid_mean_cost - ref.l_star)


def test_inner_rule_matches_brute_force_and_inputs_are_admissible():
    A = np.array([[0.5, -0.8], [0.8, 0.5]])
    B = np.array([[0.9, -0.3], [0.2, 1.1]])
    axes = (np.linspace(-1, 1, 9), np.array([-1, -0.6, -0.1, 0.0, 0.3, 1.0]))
    g = Grid.from_axes(*axes)
    s = inner_linear_system(g, A, B, input_lo=[-0.3, -0.2], input_hi=[0.25, 0.3], cost=lambda x, u: x[:, 0] + u[:, 1])
    Binv = np.linalg.inv(B)
    pts = g.points()
    edges = [(i, j) for i, j in itertools.product(range(g.size), repeat=2)
             if np.all((Binv @ (pts[j] - A @ pts[i]) >= [-0.3 - 1e-9, -0.2 - 1e-9])
                       & (Binv @ (pts[j] - A @ pts[i]) <= [0.25 + 1e-9, 0.3 + 1e-9]))]
    alive = sorted(prune_brute(g.size, edges))
    assert s.grid_index.tolist() == alive
    want = sorted((alive.index(i), alive.index(j)) for i, j in edges if i in alive and j in alive)
    assert sorted(zip(s.tails.tolist(), s.heads.tolist())) == want
    u = s.input_values()
    assert np.all(u >= [-0.3 - 1e-9, -0.2 - 1e-9]) and np.all(u <= [0.25 + 1e-9, 0.3 + 1e-9])
    x = s.points[s.tails]
    assert np.allclose(x @ A.T + u @ B.T, s.points[s.heads])
    assert np.allclose(s.costs, x[:, 0] + u[:, 1])


def test_inner_rule_translation_invariant():
    # x+ = x + u is translation invariant: shifting the grid gives the same labelled system
    axis = np.array([0.0, 0.3, 0.5, 0.9, 1.0])
    base = inner_linear_system(Grid.from_axes(axis, axis), np.eye(2), np.eye(2), input_lo=-0.45, input_hi=0.45,
                               state_cost=lambda x: x[:, 0] ** 2)
    moved = inner_linear_system(Grid.from_axes(axis + 3.0, axis - 2.0), np.eye(2), np.eye(2), input_lo=-0.45,
                                input_hi=0.45, state_cost=lambda x: (x[:, 0] - 3.0) ** 2)
    assert moved.tails.tolist() == base.tails.tolist() and moved.heads.tolist() == base.heads.tolist()
    assert np.allclose(moved.costs, base.costs)


def test_inner_rule_extra_points_order_invariant():
    a = uniform_axis(0, 1, num=4, extra=[0.1, 0.95, 0.5])
    b = uniform_axis(0, 1, num=4, extra=[0.5, 0.1, 0.95])
    assert a.tolist() == b.tolist()


def test_state_cost_is_stored_once_per_state():
    s = shift_system([0.0, 0.5, 1.0])
    t = inner_linear_system(Grid.from_axes([0.0, 0.5, 1.0]), [[0.0]], [[1.0]], input_lo=0, input_hi=1,
                            state_cost=lambda x: x[:, 0] ** 3)
    assert s.state_costs is None
    assert t.state_costs.tolist() == [0.0, 0.125, 1.0]
    assert np.array_equal(t.costs, t.state_costs[t.tails])


def test_inner_rule_bad_input():
    g = Grid.from_axes([0.0, 1.0])
    with pytest.raises(ValueError, match="singular"):
        inner_linear_system(g, [[0.0]], [[0.0]], input_lo=0, input_hi=1, state_cost=lambda x: x[:, 0])
    with pytest.raises(ValueError, match="shape"):
        inner_linear_system(g, np.eye(2), np.eye(2), input_lo=0, input_hi=1, state_cost=lambda x: x[:, 0])
    with pytest.raises(ValueError, match="exactly one"):
        inner_linear_system(g, [[0.0]], [[1.0]], input_lo=0, input_hi=1)
    with pytest.raises(ValueError, match="no admissible transition|dead end"):
        inner_linear_system(g, [[0.0]], [[1.0]], input_lo=5, input_hi=6, state_cost=lambda x: x[:, 0])


def test_tiny_oscillator_grid_is_an_upper_bound():
    s = harmonic_oscillator(spacing=0.1, orbit_points=False)
    u = s.input_values()
    assert np.abs(u).max() <= 0.1 + 1e-9  # every transition is a feasible move
    assert np.abs(s.points).max() <= 1.0
    lstar_grid = karp_min_mean(s.n_states, s.tails, s.heads, s.costs)
    assert lstar_grid >= -0.205615697834115  # the paper's l* (Fig. 'optimal_period_length')
    assert lstar_grid < 0


def test_int32_arrays_are_not_copied():
    s = harmonic_oscillator(spacing=0.1, orbit_points=False)
    assert s.tails.dtype == np.int32 and s.heads.dtype == np.int32
    assert s.inputs is s.heads  # input label = next state, shared


# ------------------------------------------------------------------ locate
def test_locate_initial_states_exactly_on_grid():
    s = harmonic_oscillator(spacing=0.05, orbit_points=False)
    for name, x in oscillator_initial_states().items():
        i = s.locate(x)
        assert np.allclose(s.points[i], x, atol=1e-12), name


def test_locate_falls_back_to_nearest_remaining_state():
    s = shift_system([0.0, 1.0, 2.0], admissible=lambda x, u: u[:, 0] >= 1)  # every state can move to 1 or 2
    # state 0 has no admissible move here, so it is pruned:
    t = inner_linear_system(Grid.from_axes([0.0, 1.0, 2.0]), [[0.0]], [[1.0]], input_lo=0, input_hi=2,
                            state_cost=lambda x: x[:, 0], admissible=lambda x, u: x[:, 0] > 0.5)
    assert s.n_states == 3
    assert t.n_states == 2 and t.grid_index.tolist() == [1, 2]
    assert t.locate([-5.0]) == 0 and t.points[0].tolist() == [1.0]
    with pytest.raises(ValueError, match="coordinates"):
        t.locate([1.0, 2.0])


# ------------------------------------------------------------------ the input-grid rule
def test_input_grid_matches_brute_force_and_permutation_of_inputs():
    g = Grid.from_axes(np.linspace(0, 1, 6))
    f = lambda x, u: 0.8 * x + u  # noqa: E731
    U = [-0.3, 0.0, 0.17, 0.4]
    s = input_grid_system(g, f, U, cost=lambda x, u: x[:, 0] - u[:, 0] ** 2)
    pts = g.points()[:, 0]
    brute = []
    for i, x in enumerate(pts):
        for k, u in enumerate(U):
            y = 0.8 * x + u
            if -1e-12 <= y <= 1 + 1e-12:
                brute.append((i, k, int(np.argmin(np.abs(pts - y))), x - u * u))
    alive = sorted(prune_brute(len(pts), [(a, c) for a, _, c, _ in brute]))
    want = [(alive.index(a), k, alive.index(c), cost) for a, k, c, cost in brute if a in alive and c in alive]
    got = [(x, u, y, c) for x, u, y, c in s.transitions]
    assert [w[:3] for w in want] == [g_[:3] for g_ in got]
    assert np.allclose([w[3] for w in want], [g_[3] for g_ in got])
    perm = [2, 0, 3, 1]
    t = input_grid_system(g, f, [U[p] for p in perm], cost=lambda x, u: x[:, 0] - u[:, 0] ** 2)
    as_set = lambda sys, inp: sorted((x, inp[u], y, round(c, 12)) for x, u, y, c in sys.transitions)  # noqa: E731
    assert as_set(s, U) == as_set(t, [U[p] for p in perm])


@pytest.mark.parametrize("build", ["inner", "input grid"])
def test_direct_constructor_path_gives_the_same_system(monkeypatch, build):
    import finite_empc.grid.rules as grid_module

    def make():
        if build == "inner":
            return harmonic_oscillator(spacing=0.1, orbit_points=False)
        g = Grid.from_axes(np.linspace(0, 1, 7))
        return input_grid_system(g, lambda x, u: 0.9 * x + u, [-0.2, 0.0, 0.1, 0.25], cost=lambda x, u: x[:, 0] * u[:, 0])

    a = make()
    monkeypatch.setattr(grid_module, "DIRECT_ABOVE", 0)
    b = make()
    assert type(a) is type(b)
    for name in ("indptr", "tails", "heads", "costs", "inputs", "points", "grid_index"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.states == b.states and a.transitions == b.transitions
    assert a.arithmetic == b.arithmetic


def test_non_finite_cost_is_named():
    g = Grid.from_axes([0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match="cost of transition"), np.errstate(divide="ignore", invalid="ignore"):
        inner_linear_system(g, [[0.0]], [[1.0]], input_lo=0, input_hi=2, state_cost=lambda x: np.log(x[:, 0] - 1))


# ------------------------------------------------------------------ the model, the inputs, the spacing: fields
def test_model_is_a_frozen_grid_model_with_the_continuous_problem():
    import dataclasses

    from finite_empc.grid import GridModel

    A = np.array([[0.5, -0.8], [0.8, 0.5]])
    B = np.array([[0.9, -0.3], [0.2, 1.1]])
    g = Grid.from_axes(np.linspace(-1, 1, 5), np.linspace(-1, 1, 4))
    s = inner_linear_system(g, A, B, input_lo=-0.3, input_hi=0.3, cost=lambda x, u: x[:, 0] + u[:, 1])
    m = s.model
    assert isinstance(m, GridModel) and m.linear and m.tol == 1e-9
    assert m.state_lo.tolist() == [-1, -1] and m.state_hi.tolist() == [1, 1]
    assert m.input_lo.tolist() == [-0.3, -0.3] and m.input_hi.tolist() == [0.3, 0.3]
    assert np.array_equal(m.A, A) and np.allclose(m.Binv @ B, np.eye(2))
    x = np.array([[0.1, 0.2]])
    u = np.array([[0.05, -0.1]])
    assert np.allclose(m.f(x, u), x @ A.T + u @ B.T)
    assert np.allclose(m.required_input(x, m.f(x, u)), u)
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.A = np.eye(2)
    with pytest.raises(ValueError):
        m.state_lo[0] = 5.0  # read-only
    t = input_grid_system(Grid.from_axes(np.linspace(0, 1, 5)), lambda x, u: x + u, [-0.3, 0.0, 0.3],
                          cost=lambda x, u: u[:, 0] ** 2)
    assert not t.model.linear and t.model.A is None and t.model.input_lo.tolist() == [-0.3]
    with pytest.raises(ValueError, match="linear"):
        t.model.required_input(x[:, :1], x[:, :1])


def test_grid_model_checks_its_fields():
    from finite_empc.grid import GridModel

    ok = dict(f=lambda x, u: u, cost=lambda x, u: x[:, 0], state_lo=[0.0], state_hi=[1.0], input_lo=[0.0],
              input_hi=[1.0])
    with pytest.raises(ValueError, match="both"):
        GridModel(**ok, A=[[1.0]])
    with pytest.raises(ValueError, match="shapes"):
        GridModel(**ok, A=np.eye(2), B=np.eye(2))
    with pytest.raises(TypeError, match="cost"):
        GridModel(**{**ok, "cost": 3.0})
    with pytest.raises(ValueError, match="finite"):
        GridModel(**{**ok, "state_hi": [np.inf]})


@pytest.mark.parametrize("rule", ["inner", "input grid"])
def test_input_values_are_one_float_array_computed_once(rule):
    if rule == "inner":
        s = harmonic_oscillator(spacing=0.2, orbit_points=False)
    else:
        s = input_grid_system(Grid.from_axes(np.linspace(0, 1, 6)), lambda x, u: 0.8 * x + u, [-0.3, 0.0, 0.17, 0.4],
                              cost=lambda x, u: x[:, 0] - u[:, 0] ** 2)
    u = s.input_values()
    assert u.dtype == float and u.shape == (s.n_transitions, s.model.input_dim)
    assert s.input_values() is u and not u.flags.writeable
    pos = [0, s.n_transitions - 1, 3]
    assert np.array_equal(s.input_values(pos), u[pos])
    x = s.points[s.tails]
    if rule == "inner":
        assert np.allclose(s.model.f(x, u), s.points[s.heads])
    else:
        assert np.array_equal(u[:, 0], np.array([-0.3, 0.0, 0.17, 0.4])[s.inputs.astype(int)])


def test_spacing_is_a_constructor_field():
    s = harmonic_oscillator(spacing=0.2, orbit_points=False)
    assert isinstance(s.spacing, tuple) and len(s.spacing) == 2 and max(s.spacing) <= 0.2
    t = inner_linear_system(Grid.from_axes([0.0, 0.5, 1.0]), [[0.0]], [[1.0]], input_lo=0, input_hi=1,
                            state_cost=lambda x: x[:, 0], spacing=[0.5])
    assert t.spacing == (0.5,)
    assert shift_system([0.0, 1.0]).spacing is None
    assert s.with_tolerance(1e-6).spacing == s.spacing and s.with_tolerance(1e-6).model is s.model


def test_prune_removes_a_long_chain_of_dead_ends():
    # 0 -> 1 -> ... -> n-1 (a dead end), and a self-loop at 0: only 0 survives, after n - 1 rounds
    n = 200
    src = np.concatenate([np.arange(n - 1), [0]])
    tgt = np.concatenate([np.arange(1, n), [0]])
    alive, keep = prune_dead_ends(n, src, tgt)
    assert np.flatnonzero(alive).tolist() == [0]
    assert keep.tolist() == [False] * (n - 1) + [True]
    # every state alive: nothing to prune, every transition kept
    alive, keep = prune_dead_ends(3, np.array([0, 1, 2]), np.array([1, 2, 0]))
    assert alive.all() and keep.all()
