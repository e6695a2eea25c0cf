"""A certified polynomial storage function: a proven lower bound on ``l^p`` for every period at once.

Assumption 'Strict dissipativity' asks for a storage ``lambda`` with rotated
cost (eq. (rot_cost)) ``l(x, u) - l* + lambda(x) - lambda(f(x, u)) >= 0``. If
any ``lambda`` and any number ``c`` satisfy

    g(x, u) = l(x, u) - c + lambda(x) - lambda(A x + B u) >= 0   on  Omega = {x in X, u in U, A x + B u in X},

then every ``p``-periodic orbit costs ``sum_k l = sum_k g + p c >= p c`` (the
storage telescopes around the lap), so ``l^p(Pi^p) >= c`` for **every**
``p`` (Definition 'Optimal periodic orbit'), and ``l* >= c``. With an exact
orbit of period ``p*`` whose mean cost is within the tolerance of ``c``, this
certifies that ``p*`` is an optimal period and ``l* = l^{k p*}`` for every
``k`` to that gap: the paper's claim "the optimal period length is
``p* = 6``" (Example 'Harmonic oscillator', Fig. 'optimal_period_length').

:func:`storage_function` finds a polynomial ``lambda`` (degree 6 by default)
by linear programming on sample points (cutting planes: the violations that
the proof search or a local search finds are added), with the orbit's KKT
conditions as equalities so that the orbit's transitions are local minima of
``g``, and then proves ``g >= bound - c`` on all of ``Omega`` with the branch
and bound of :mod:`finite_empc.continuous._polybox` (``g`` expanded exactly
in ``Fraction`` s; float64 box bounds with a rigorous rounding-error term).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from ._polybox import BoxBound, dissipation_polynomial, monomials, prove_lower_bound
from .certificate import exact_orbit
from .certify import round_down, round_up
from .structure import require_structure

__all__ = ["ContinuousStorage", "storage_function", "check_storage", "oscillator_storage_coefficients",
           "OSCILLATOR_STORAGE_TOLERANCE"]

#: Samples drawn per cutting-plane round, and the cap of the squared scaled orbit distance in the margin rows.
SAMPLES = 200_000
DISTANCE_CAP = 0.0025
#: The ``tolerance`` to prove :func:`oscillator_storage_coefficients` with (``c`` = the orbit's mean minus half of
#: it). They were fitted at ``5e-11`` (session 19); proven at ``1e-10`` they leave room for a lap whose exact mean
#: lies a few ``1e-11`` above the optimal one (measured: the proof fails at ``5e-11`` from such a lap).
OSCILLATOR_STORAGE_TOLERANCE = 1e-10


@dataclass(frozen=True)
class ContinuousStorage:
    """A polynomial storage with a proven dissipation inequality; see :func:`storage_function`.

    Attributes
    ----------
    bound : float
        Proven lower bound on ``l^p(Pi^p)`` for every period ``p`` (and on
        ``l*``), rounded down: ``c`` plus the least leaf bound of the proof.
    l_star : float
        Mean cost of the exact orbit (an upper bound on ``l*``), rounded up.
    period : int
        Its period.
    gap : float
        ``l_star - bound`` (rounded up).
    certified : bool
        Proof complete and ``gap <= tolerance``.
    exponents, coefficients : tuple
        ``lambda(x) = sum coefficients[i] x^exponents[i]`` (``Fraction`` s).
    c : Fraction
        The level in ``g``.
    leaves, boxes : int
        Branch-and-bound leaves and boxes of the proof.
    rounds : int
        Cutting-plane rounds of the fit.
    margin : float
        The fit's margin ``m`` in ``g >= m min(dist^2, cap)`` on its samples
        (not proven; a hint of strictness).
    tolerance, seconds
    """

    bound: float
    l_star: float
    period: int
    gap: float
    certified: bool
    exponents: tuple = field(repr=False)
    coefficients: tuple = field(repr=False)
    c: Fraction = field(repr=False)
    leaves: int = 0
    boxes: int = 0
    rounds: int = 0
    margin: float = 0.0
    tolerance: float = 1e-9
    seconds: float = 0.0
    structure: object = field(default=None, repr=False)
    domain: tuple = field(default=(), repr=False)

    def storage(self, x) -> np.ndarray:
        """``lambda(x)`` (float64) at points ``x`` of shape ``(..., n)``."""
        x = np.asarray(x, dtype=float)
        E = np.array(self.exponents, dtype=float)
        return np.prod(x[..., None, :] ** E, axis=-1) @ np.array([float(a) for a in self.coefficients])


def oscillator_storage_coefficients() -> tuple:
    """The degree-6 ``lambda`` that :func:`storage_function` found for Example 'Harmonic oscillator' (stored).

    ``finite_empc/paper_data/oscillator_storage.json`` holds the floats (hex,
    exact) fitted by ``storage_function(oscillator_model(),
    optimal_periodic_orbit(oscillator_model(), 6), tolerance=5e-11)``; passing
    them back as ``coefficients=`` with ``tolerance=``
    :data:`OSCILLATOR_STORAGE_TOLERANCE` skips the fit and proves a gap below
    ``1e-10`` (with the default ``1e-9`` the proof stops refining earlier and
    proves a gap below ``1e-9``). A stored number proves nothing by itself:
    the proof is redone on every call.
    """
    import json
    from importlib import resources

    data = json.loads(resources.files("finite_empc").joinpath("paper_data", "oscillator_storage.json").read_text())
    return tuple(float.fromhex(v) for v in data["coefficients"])


class _Fit:
    """The LP of the cutting planes: ``max m`` s.t. ``g(z_i) >= m d_i`` on samples, KKT equalities at the orbit."""

    def __init__(self, structure, domain, exponents, c, orbit_z, rng):
        self.s, self.domain, self.c, self.rng = structure, domain, float(c), rng
        self.E = np.array(exponents, dtype=float)
        self.n = structure.state_dim
        self.G = np.hstack([structure.A, structure.B])
        self.lo, self.hi = domain
        self.scale = 2 / (self.hi - self.lo)
        self.orbit_z = orbit_z

    def phi(self, P):
        return np.prod(P[..., None, :] ** self.E, axis=-1)

    def dphi(self, P, v):
        e = self.E.copy()
        k = e[:, v].copy()
        e[:, v] = np.maximum(e[:, v] - 1, 0)
        return k * np.prod(P[..., None, :] ** e, axis=-1)

    def distance(self, z):
        d = (((z[:, None, :] - self.orbit_z[None]) * self.scale) ** 2).sum(-1).min(1)
        return np.minimum(d, DISTANCE_CAP)

    def rows(self, z):
        n = self.n
        x, y = z[:, :n], z @ self.G.T
        cost = self.s.scale * x[:, self.s.coordinate] ** 3 - self.c
        return self.phi(x) - self.phi(y), cost

    def values(self, z, a, m=0.0):
        R, b = self.rows(z)
        return R @ a + b - m * self.distance(z)

    def feasible(self, z):
        y = z @ self.G.T
        return (np.all((z >= self.lo) & (z <= self.hi), axis=1)
                & np.all((y >= self.lo[:self.n]) & (y <= self.hi[:self.n]), axis=1))

    def kkt(self, width):
        """Equality rows ``grad g(z*) + sum mu grad h = 0`` at the orbit's transitions (``mu >= 0`` columns)."""
        n, dim = self.n, len(self.lo)
        blocks = []
        for z in self.orbit_z:
            y = self.G @ z
            act = []
            for v in range(dim):
                for bound, sgn in ((self.lo[v], -1.0), (self.hi[v], 1.0)):
                    if abs(z[v] - bound) <= 1e-9:
                        act.append(sgn * np.eye(dim)[v])
            for i in range(n):
                for bound, sgn in ((self.lo[i], -1.0), (self.hi[i], 1.0)):
                    if abs(y[i] - bound) <= 1e-9:
                        act.append(sgn * self.G[i])
            blocks.append(act)
        nmu = sum(len(b) for b in blocks)
        rows, rhs, col = [], [], width
        for z, act in zip(self.orbit_z, blocks):
            x, y = z[:n], self.G @ z
            Dx = np.stack([self.dphi(x, v) for v in range(n)])
            Dy = np.stack([self.dphi(y, v) for v in range(n)])
            M = np.zeros((dim, width + nmu))
            M[:, :len(self.E)] = np.vstack([Dx, np.zeros((dim - n, len(self.E)))]) - self.G.T @ Dy
            for gv in act:
                M[:, col] = gv
                col += 1
            grad_cost = np.zeros(dim)
            grad_cost[self.s.coordinate] = 3 * self.s.scale * x[self.s.coordinate] ** 2
            rows.append(M)
            rhs.append(-grad_cost)
        return np.vstack(rows), np.concatenate(rhs), nmu

    def solve(self, samples):
        from scipy.optimize import linprog

        na = len(self.E)
        A_eq, b_eq, nmu = self.kkt(na + 1)
        R, b = self.rows(samples)
        A_ub = np.hstack([-R, self.distance(samples)[:, None], np.zeros((len(samples), nmu))])
        cost = np.zeros(na + 1 + nmu)
        cost[na] = -1.0
        bounds = [(-1e3, 1e3)] * na + [(None, 1.0)] + [(0, None)] * nmu
        res = linprog(cost, A_ub=A_ub, b_ub=b, A_eq=A_eq, b_eq=b_eq, bounds=bounds, method="highs",
                      options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10})
        if res.status != 0:
            raise RuntimeError(f"storage_function: the fit LP failed ({res.message})")
        return res.x[:na], float(res.x[na])

    def candidates(self, count):
        rng, lo, hi, n = self.rng, self.lo, self.hi, self.n

        def snap(v, a, b, p):
            s = rng.uniform(size=v.shape)
            return np.where(s < p / 2, a, np.where(s < p, b, v))

        z = snap(rng.uniform(lo, hi, (count, len(lo))), lo, hi, 0.3)
        near = self.orbit_z[rng.integers(0, len(self.orbit_z), count // 4)]
        near = near + rng.normal(0, 1, near.shape) * (hi - lo) / 40 * rng.uniform(1e-4, 1, (len(near), 1))
        out = [z, np.clip(near, lo, hi)]
        B = self.s.B
        if B.shape[0] == B.shape[1]:
            x = snap(rng.uniform(lo[:n], hi[:n], (count, n)), lo[:n], hi[:n], 0.3)
            y = snap(rng.uniform(lo[:n], hi[:n], (count, n)), lo[:n], hi[:n], 0.4)
            u = np.linalg.solve(B, (y - x @ self.s.A.T).T).T
            out.append(np.hstack([x, u]))
        z = np.vstack(out)
        return z[self.feasible(z)]

    def polish(self, starts, a, m):
        """Local minima of ``g - m d`` from ``starts`` (SLSQP on Omega); the feasible ones."""
        from scipy.optimize import minimize

        G, n = self.G, self.n
        cons = [{"type": "ineq", "fun": lambda z: np.concatenate([self.hi[:n] - G @ z, G @ z - self.lo[:n]])}]
        out = []
        for z0 in starts:
            z0 = np.clip(z0, self.lo, self.hi)
            res = minimize(lambda z: self.values(z[None], a, m)[0], z0, method="SLSQP",
                           bounds=list(zip(self.lo, self.hi)), constraints=cons,
                           options={"ftol": 1e-15, "maxiter": 200})
            z = np.clip(res.x, self.lo, self.hi)
            if self.feasible(z[None])[0]:
                out.append(z)
        return np.array(out).reshape(-1, len(self.lo))


def _violations(fit, z, a, m, rng, keep: int = 2500, polish: int = 30):
    """Feasible points of ``z`` where ``g < m d`` (the worst ``keep`` and ``keep`` random ones), and local minima
    polished from the worst ``polish``."""
    z = z[fit.feasible(z)]
    v = fit.values(z, a, m)
    z, v = z[v < 0], v[v < 0]
    order = np.argsort(v)
    rest = order[keep:]
    pick = np.concatenate([order[:keep], rng.permutation(rest)[:keep]])
    return np.vstack([z[pick], fit.polish(z[order[:polish]], a, m)])


def _orbit_lap(orbit):
    if hasattr(orbit, "states") and hasattr(orbit, "inputs"):
        return np.asarray(orbit.states, dtype=float), np.asarray(orbit.inputs, dtype=float)
    states, inputs = orbit
    return np.asarray(states, dtype=float), np.asarray(inputs, dtype=float)


def storage_function(model, orbit, *, degree: int = 6, tolerance: float = 1e-9, rounds: int = 60,
                     coefficients=None, max_boxes: int = 3_000_000, seed: int = 0,
                     progress=None) -> ContinuousStorage:
    """Find and prove a polynomial storage for ``model``: a lower bound on ``l^p`` for every ``p``.

    Parameters
    ----------
    model : ContinuousModel
        With a :class:`~finite_empc.continuous.structure.LinearCubic` structure
        (Example 'Harmonic oscillator') and a square invertible ``B``.
    orbit : PeriodicOrbit or (states, inputs)
        A (locally) optimal orbit, e.g. ``optimal_periodic_orbit(model, 6)``:
        made exact (:func:`~finite_empc.continuous.certificate.exact_orbit`
        from its first state), its mean cost is the upper bound, and its
        transitions are where ``g`` is made to touch zero.
    degree : int
        Degree of the polynomial ``lambda`` (default 6).
    tolerance : float
        Wanted gap ``l_star - bound`` (default ``1e-9``).
    rounds : int
        Cutting-plane rounds before giving up (then ``certified=False`` with
        the bound reached, or ``-inf`` if no proof completed).
    coefficients : sequence of float, optional
        A known ``lambda`` (one float per monomial of
        :func:`~finite_empc.continuous._polybox.monomials` ``(n, degree)``
        without the constant, e.g. :func:`oscillator_storage_coefficients`):
        no fit, only the proof (seconds instead of minutes).
    max_boxes : int
        Box budget of the final proof (the rounds' proofs use a twentieth).
    seed : int
        Of the samples.
    progress : callable, optional
        ``progress(round, margin, status)``, status a short string.

    Returns
    -------
    ContinuousStorage

    Raises
    ------
    ValueError
        Bad ``degree`` / ``tolerance``, an orbit that is not a lap of the
        model (its exact orbit leaves the boxes), or a model without the
        structure.
    """
    t_start = time.perf_counter()
    if not (isinstance(degree, (int, np.integer)) and degree >= 2):
        raise ValueError(f"storage_function(degree={degree!r}): expected an int >= 2")
    if not (math.isfinite(tolerance) and tolerance > 0):
        raise ValueError(f"storage_function(tolerance={tolerance!r}): expected a finite number > 0")
    structure = require_structure(model)
    n = structure.state_dim
    if structure.B.shape[0] != structure.B.shape[1] or np.linalg.matrix_rank(structure.B) < n:
        raise ValueError("storage_function: needs a square invertible B (the exact orbit is closed through it)")
    boxes = (model.state_lo, model.state_hi, model.input_lo, model.input_hi)
    states, inputs = _orbit_lap(orbit)
    exact = exact_orbit(structure, inputs, boxes, x0=states[0])
    if exact is None or exact[3] < 0:
        raise ValueError("storage_function: the orbit's exact lap leaves the state or input box "
                         f"(margin {None if exact is None else float(exact[3]):.3g}); pass a lap of the model")
    xs, us, mean, _ = exact
    period = len(xs)
    lo = np.concatenate([model.state_lo, model.input_lo]).astype(float)
    hi = np.concatenate([model.state_hi, model.input_hi]).astype(float)
    centre, radius = (lo + hi) / 2, (hi - lo) / 2
    if any(Fraction(float(c)) - Fraction(float(r)) != Fraction(float(a)) or
           Fraction(float(c)) + Fraction(float(r)) != Fraction(float(b))
           for c, r, a, b in zip(centre, radius, lo, hi)):
        raise ValueError("storage_function: the boxes' centres and half-widths must be exact floats")
    slack = Fraction(tolerance) / 2
    c = mean - slack
    c_float = float(c)
    exps = monomials(n, degree, constant=False)
    orbit_z = np.array([[float(v) for v in x] + [float(v) for v in u] for x, u in zip(xs, us)])
    rng = np.random.default_rng(seed)
    fit = _Fit(structure, (lo, hi), exps, c_float, orbit_z, rng)
    target = -float(tolerance - slack) * 0.9
    G = np.hstack([structure.A, structure.B])
    if coefficients is not None:
        given = np.asarray(coefficients, dtype=float)
        if given.shape != (len(exps),) or not np.all(np.isfinite(given)):
            raise ValueError(f"storage_function(coefficients=...): expected {len(exps)} finite floats (the "
                             f"monomials of degree 1..{degree} in {n} variables), got shape {given.shape}")
        rounds = 1
    else:
        samples = np.vstack([orbit_z, fit.candidates(SAMPLES)])  # the lap's own rows: g >= 0 at each transition
    m = float("nan")
    last = None
    for it in range(1, rounds + 1):
        if coefficients is None:
            a, m = fit.solve(samples)
        else:
            a = given
        coefficients = tuple(Fraction(float(v)) for v in a)
        bound = BoxBound(dissipation_polynomial(structure, exps, coefficients, c), G)
        budget = max_boxes if it == rounds else max_boxes // 20
        least, leaves, nboxes, oc, _, _ = prove_lower_bound(bound, centre, radius, target, max_boxes=budget)
        last = (coefficients, least, leaves, nboxes, len(oc) == 0)
        if progress is not None:
            progress(it, m, "proved" if len(oc) == 0 else f"{len(oc)} open boxes")
        if len(oc) == 0 or it == rounds:
            break
        coefficients = None
        samples = np.vstack([samples, _violations(fit, fit.candidates(SAMPLES), a, m, rng),
                             _violations(fit, np.clip(oc, lo, hi), a, m, rng)])
    coefficients, least, leaves, nboxes, complete = last
    if complete:
        proven = c + Fraction(least) if math.isfinite(least) else c
        bound_f = round_down(proven)
        gap = round_up(mean - Fraction(bound_f))
    else:
        bound_f, gap = -math.inf, math.inf
    return ContinuousStorage(bound=bound_f, l_star=round_up(mean), period=period, gap=gap,
                             certified=bool(complete and gap <= tolerance), exponents=tuple(exps),
                             coefficients=coefficients, c=c, leaves=leaves, boxes=nboxes, rounds=it,
                             margin=float(m), tolerance=tolerance, seconds=time.perf_counter() - t_start,
                             structure=structure, domain=(tuple(lo), tuple(hi)))


def check_storage(storage: ContinuousStorage, *, max_boxes: int = 10_000_000) -> float:
    """Re-prove ``storage`` from its coefficients alone; return the proven bound on ``l^p`` (every ``p``).

    Rebuilds ``g`` exactly from ``coefficients`` and ``c`` and runs the box
    branch and bound again (deterministic) with the target that the stored
    bound needs.

    Raises
    ------
    CertificateError
        If the proof does not complete or proves less than ``storage.bound``.
    """
    from ..errors import CertificateError

    if not math.isfinite(storage.bound):
        raise CertificateError(f"check_storage: the storage has no proven bound (bound {storage.bound!r}: its proof "
                               "did not complete)")
    lo, hi = (np.array(v, dtype=float) for v in storage.domain)
    G = np.hstack([storage.structure.A, storage.structure.B])
    g = dissipation_polynomial(storage.structure, storage.exponents, storage.coefficients, storage.c)
    target = round_down(Fraction(storage.bound) - storage.c)
    least, _, _, oc, _, _ = prove_lower_bound(BoxBound(g, G), (lo + hi) / 2, (hi - lo) / 2, target,
                                              max_boxes=max_boxes)
    if len(oc):
        raise CertificateError(f"check_storage: {len(oc)} boxes stay below the stored bound {storage.bound!r}")
    proven = storage.c + Fraction(least)
    if proven < Fraction(storage.bound):
        raise CertificateError(f"check_storage: proven {float(proven)!r} < stored bound {storage.bound!r}")
    return round_down(proven)
