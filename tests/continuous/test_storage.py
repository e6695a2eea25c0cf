"""Certified polynomial storage functions (continuous.storage, continuous._polybox)."""

import dataclasses
import math
from fractions import Fraction

import numpy as np
import pytest

pytest.importorskip("scipy")

from finite_empc.continuous import ContinuousModel, oscillator_model  # noqa: E402
from finite_empc.continuous._polybox import BoxBound, dissipation_polynomial, monomials, prove_lower_bound  # noqa: E402
from finite_empc.continuous.storage import (  # noqa: E402
    OSCILLATOR_STORAGE_TOLERANCE,
    check_storage,
    oscillator_storage_coefficients,
    storage_function,
)
from finite_empc.continuous.structure import LinearCubic  # noqa: E402
from finite_empc.errors import CertificateError  # noqa: E402


def scalar_model():
    """``x+ = x/2 + u`` on ``X = [1/4, 1]``, ``U = [1/4, 1/2]``, ``l = x^3``: optimal at the steady state ``x = 1/2``.

    ``l* = 1/8`` (Jensen: ``x^3`` is convex on ``X``, and the mean of ``x`` is twice the mean of ``u >= 1/4``);
    ``lambda(x) = -3x/2`` is a storage (``g = x^3 - 3x/4 + 1/4 + 3(u - 1/4)/2 >= 0``).
    """
    return ContinuousModel(name="scalar", f=lambda x, u, ops: 0.5 * x + u, cost=lambda x, u, ops: x[0] ** 3,
                           state_lo=[0.25], state_hi=[1.0], input_lo=[0.25], input_hi=[0.5],
                           structure=LinearCubic(np.array([[0.5]]), np.array([[1.0]])))


def _g_float(structure, exps, coef, c, z):
    n = structure.state_dim
    x, y = z[:, :n], z @ np.hstack([structure.A, structure.B]).T
    E = np.array(exps, dtype=float)
    lam = lambda P: np.prod(P[:, None, :] ** E, axis=2) @ np.array(coef, dtype=float)  # noqa: E731
    return structure.scale * x[:, structure.coordinate] ** 3 - c + lam(x) - lam(y)


def test_the_dissipation_polynomial_is_g_exactly():
    st = oscillator_model().structure
    exps = monomials(2, 4, constant=False)
    rng = np.random.default_rng(3)
    coef = tuple(Fraction(float(v)) for v in rng.normal(size=len(exps)))
    g = dissipation_polynomial(st, exps, coef, Fraction(-1, 5))
    z = rng.uniform(-1, 1, (50, 4))
    exact = [float(sum(v * math.prod(Fraction(float(zi)) ** k for zi, k in zip(p, e)) for e, v in g.items()))
             for p in z]
    assert np.allclose(exact, _g_float(st, exps, [float(v) for v in coef], -0.2, z), rtol=1e-12, atol=1e-12)


def test_box_bounds_are_below_g_on_the_feasible_part_of_each_box():
    st = oscillator_model().structure
    exps = monomials(2, 6, constant=False)
    coef = oscillator_storage_coefficients()
    g = dissipation_polynomial(st, exps, [Fraction(v) for v in coef], Fraction(-0.2056))
    G = np.hstack([st.A, st.B])
    bb = BoxBound(g, G)
    rng = np.random.default_rng(0)
    zc = rng.uniform([-1, -1, -0.1, -0.1], [1, 1, 0.1, 0.1], (300, 4))
    r = rng.uniform(0.001, 0.2, (300, 1)) * np.array([1, 1, 0.1, 0.1])
    lb = bb.lower(zc, r)
    checked = empty = 0
    for i in range(len(zc)):
        z = zc[i] + rng.uniform(-1, 1, (400, 4)) * r[i]
        feasible = np.all(np.abs(z @ G.T) <= 1, axis=1)
        if np.isinf(lb[i]):
            assert not feasible.any()  # an empty box has no feasible point
            empty += 1
        elif feasible.any():
            assert lb[i] <= _g_float(st, exps, coef, -0.2056, z[feasible]).min() + 1e-15
            checked += 1
    assert checked > 100 and empty > 0


def test_prove_lower_bound_on_a_known_minimum():
    # g = (z0 - 1/4)^2 + z1^2 - 1/16 on [-1, 1]^2 with the polytope |z0 + z1| <= 1: least value -1/16
    g = {(2, 0): Fraction(1), (1, 0): Fraction(-1, 2), (0, 0): Fraction(0), (0, 2): Fraction(1)}
    least, leaves, boxes, oc, _, _ = prove_lower_bound(BoxBound(g, [[1.0, 1.0]]), [0.0, 0.0], [1.0, 1.0], -0.0625 - 1e-6)
    assert len(oc) == 0 and -0.0625 - 1e-6 <= least <= -0.0625 and leaves > 1
    # a target above the minimum cannot be proven: the search leaves open boxes
    *_, oc, _, lb = prove_lower_bound(BoxBound(g, [[1.0, 1.0]]), [0.0, 0.0], [1.0, 1.0], -0.0625 + 1e-6,
                                      max_boxes=5000)
    assert len(oc) > 0


def test_the_scalar_storage_is_found_and_proven():
    st = storage_function(scalar_model(), ([[0.5]], [[0.25]]), degree=2)
    assert st.certified and st.period == 1 and st.l_star == 0.125
    assert 0.125 - 1e-9 <= st.bound <= 0.125 and st.gap <= 1e-9
    assert check_storage(st) == st.bound


def test_the_oscillator_storage_certifies_every_period():
    m = oscillator_model()
    lap = (np.array([[-1.0, -0.5222173794721058], [-0.012793631693718074, -0.9966882762796542],
                     [0.7263147338246081, -0.47447089680754817], [0.726314734128306, 0.47447089663220776],
                     [-0.012793631390019227, 0.9966882764549947], [-1.0, 0.522217379822787]]),
           np.array([[0.1, 0.1], [-0.1, 0.1], [0.0, 0.1], [0.1, 0.1], [-0.1, 0.1], [0.0, 0.1]]))
    st = storage_function(m, lap, coefficients=oscillator_storage_coefficients(),
                          tolerance=OSCILLATOR_STORAGE_TOLERANCE)
    assert st.certified and st.period == 6 and st.gap <= 1e-10
    assert -0.2056156788 < st.bound < st.l_star < -0.2056156786  # the paper's l* = -0.2056157
    # every certified l^p of the branch and bound (p = 1..5 of the paper run) lies above it: here p = 1
    assert check_storage(st) == st.bound
    with pytest.raises(CertificateError):
        check_storage(dataclasses.replace(st, bound=st.bound + 1e-6), max_boxes=50_000)
    bad = list(st.coefficients)
    bad[0] += Fraction(1, 1000)
    with pytest.raises(CertificateError):
        check_storage(dataclasses.replace(st, coefficients=tuple(bad)), max_boxes=50_000)


def test_a_storage_without_a_complete_proof_is_refused():
    # a lambda that cannot make g >= 0 (zero storage: g = x^3 - c < 0 below the orbit's state): no proof, no bound
    m = scalar_model()
    st = storage_function(m, ([[0.5]], [[0.25]]), degree=2, coefficients=[0.0, 0.0], max_boxes=2_000)
    assert not st.certified and st.bound == -math.inf
    with pytest.raises(CertificateError, match="no proven bound"):
        check_storage(st)


def test_bad_input_is_named():
    m = scalar_model()
    with pytest.raises(ValueError, match="degree"):
        storage_function(m, ([[0.5]], [[0.25]]), degree=1)
    with pytest.raises(ValueError, match="tolerance"):
        storage_function(m, ([[0.5]], [[0.25]]), tolerance=0.0)
    with pytest.raises(ValueError, match="leaves the state or input box"):
        storage_function(m, ([[2.0]], [[0.25]]))
    with pytest.raises(ValueError, match="coefficients"):
        storage_function(m, ([[0.5]], [[0.25]]), degree=2, coefficients=[1.0])
