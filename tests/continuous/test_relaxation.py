"""The node LPs of the certified branch and bound (continuous/_relaxation.py): a child node started from its
parent's last LP and basis solves exactly its own LP (the same bound as a cold solve, the same rows)."""

import numpy as np
import pytest

from finite_empc.continuous import oscillator_model
from finite_empc.continuous import _bnb
from finite_empc.continuous._relaxation import Relaxation

pytest.importorskip("highspy")


@pytest.fixture(scope="module")
def osc():
    return oscillator_model()


def _children(P, lo, hi, rng, count):
    """Children of a node: one interval cut at a random point, as the search does."""
    for _ in range(count):
        t = int(rng.integers(len(lo)))
        point = lo[t] + rng.uniform(0.2, 0.8) * (hi[t] - lo[t])
        clo, chi = lo.copy(), hi.copy()
        (chi if rng.random() < 0.5 else clo)[t] = point
        yield P.box(clo, chi)


@pytest.mark.parametrize("periodic", [False, True])
def test_a_child_started_from_its_parent_solves_its_own_lp(osc, periodic):
    s, N = osc.structure, 7
    w = np.full(N, 1.0 / N) if periodic else np.ones(N)
    x0 = None if periodic else osc.initial_states["x0^2"]
    warm, cold = Relaxation(s, osc, x0, w, periodic=periodic), Relaxation(s, osc, x0, w, periodic=periodic)
    rng = np.random.default_rng(1)
    lo, hi = _bnb._root(warm)
    _, leaf, *_ = _bnb._node(warm, lo, hi, None)
    assert leaf._basis is not None and leaf._basis.cuts is leaf._all
    assert sorted(leaf._basis.row_pos[leaf._basis.row_pos >= 0].tolist()) == list(range(len(leaf._all)))
    checked = 0
    for clo, chi in _children(warm, lo, hi, rng, 6):
        _bnb._node(warm, *_bnb._root(warm), None)  # the model's last LP is another node's, not the parent's
        got = _bnb._node(warm, clo, chi, leaf._all, leaf._basis)
        ref = _bnb._node(cold, clo, chi, leaf._all, None)
        assert got[0] == pytest.approx(ref[0], abs=1e-9, rel=1e-9)  # the same LP: the same bound
        # the model holds the node's rows, each once: the dynamics, its cuts (and a lap's phase rows)
        cuts = got[1]._all
        assert warm.lp.h.getNumRow() == len(warm.b_eq) + len(cuts) + warm.phase_rows
        assert sorted(got[1]._basis.row_pos.tolist()) == sorted(
            list(range(len(cuts))) + [-1 - i for i in range(warm.phase_rows)])
        checked += 1
    assert checked == 6


def test_closed_leaves_of_a_lap_drop_what_only_children_and_warm_searches_use(osc):
    """A lap's tree is never a warm start, so its closed leaves keep only their proof (the cut set and basis that
    children start from are dropped: about half of a lap search's memory); a horizon problem's leaves keep them for
    the warm searches of the tie margins."""
    from finite_empc.continuous import optimal_periodic_orbit, solve_ocp
    from finite_empc.continuous.certificate import Leaf

    lap = optimal_periodic_orbit(osc, 5, solver="global")
    leaves = [n for n in lap.certificate.nodes if isinstance(n, Leaf)]
    assert lap.certified and len(leaves) > 1
    assert not any(hasattr(n, "_all") or hasattr(n, "_basis") for n in leaves)
    plan = solve_ocp(osc, "x0^1", 6, "undiscounted", solver="global")
    leaves = [n for n in plan.certificate.nodes if isinstance(n, Leaf)]
    assert plan.certified and len(leaves) > 1 and all(hasattr(n, "_all") for n in leaves)
