"""Certificates of global optimality for the continuous horizon-``N`` problem, checked in exact arithmetic.

A :class:`Certificate` proves a lower bound on

    min_u  sum_{k=0}^{N-1} w_N(k) * scale * x_j(k)^3      (eq. (costfct), eq. (valuefct))
    s.t.   x(0) = x0,  x(k+1) = A x(k) + B u(k),  x(k) in X (k = 1..N),  u(k) in U

for a model with a :class:`~finite_empc.continuous.structure.LinearCubic`
structure (Example 'Harmonic oscillator'). The float64 data (``A``, ``B``,
the boxes, ``x0``) are taken as exact rationals and the weights are the
discount's exact values. The proof is a branch-and-bound tree over the
intervals of ``x_j(1..N-1)``:

* the root intervals contain the reachable hull ``A^k x0 + sum_i A^{k-1-i} B U``
  of ``x_j(k)``, intersected with ``X`` (recomputed exactly);
* a split node cuts one interval at a point into two children;
* a leaf carries cuts ``z_k >= a + b x_j(k)`` valid on its intervals
  (:mod:`finite_empc.continuous._envelope`, proven exactly) and LP dual
  multipliers ``lam`` (dynamics rows) and ``nu`` (cut rows). By weak duality
  with the variable bounds absorbing any dual infeasibility (Neumaier and
  Shcherbina, *Safe bounds in linear and mixed-integer linear programming*,
  Math. Program. 99, 2004), every feasible point of the leaf satisfies
  ``cost >= const + lam . b + nu . (-a) + sum_v min(r_v lo_v, r_v hi_v)``
  with ``r = c - A_eq^T lam - A_cut^T nu``, for *any* ``lam`` and ``nu <= 0``
  (positive entries of ``nu`` are treated as 0).

:func:`check_certificate` recomputes all of this in exact rational arithmetic
and returns the proven bound, the least leaf bound, as a ``Fraction``; it
raises :class:`~finite_empc.errors.CertificateError` if any part fails. A
solver's claim enters nowhere: the duals only choose which valid inequality is
summed. The rationals of the check are ``gmpy2.mpq`` where gmpy2 is installed
(the ``refine`` and ``test`` extras; GMP in C, measured 14x faster per
operation than ``Fraction``, whose normalisation dominated the check) and
``Fraction`` otherwise: one code path, the same exact values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from ..errors import CertificateError
from ._envelope import _Q, cut_is_valid, exact_cut

__all__ = ["Certificate", "Leaf", "Split", "check_certificate", "exact_orbit", "exact_states", "phase_box",
           "plan_value", "reach_hull"]


@dataclass(frozen=True)
class Split:
    """A branch: the interval of ``x_j(k)`` cut at ``point``; children ``left`` (below) and ``right`` (above)."""

    k: int
    point: float
    left: int
    right: int


@dataclass(frozen=True)
class Leaf:
    """A leaf: its cuts per ``k`` (``{k: [cut, ...]}``), dual ``lam`` (shape (N, n)), ``nu`` (one per cut, in
    order) and, for a lap with :attr:`Certificate.phase_fixed`, ``sigma`` (one per phase row ``k = 1..p-1``)."""

    cuts: dict
    lam: np.ndarray = field(repr=False)
    nu: np.ndarray = field(repr=False)
    bound: float = float("-inf")  # the float bound the search computed (informative; not trusted)
    sigma: np.ndarray | None = field(default=None, repr=False)  # phase rows' multipliers (phase_fixed laps only)


@dataclass(frozen=True)
class Certificate:
    """A branch-and-bound proof of a lower bound; verify it with :func:`check_certificate`.

    Attributes
    ----------
    A, B, coordinate, scale :
        The :class:`~finite_empc.continuous.structure.LinearCubic` data.
    state_lo, state_hi, input_lo, input_hi : ndarray
        The boxes.
    x0 : ndarray
    weights : tuple of Fraction
        ``w_N(0..N-1)``, exact.
    root_lo, root_hi : tuple of float
        Intervals of ``x_j(1..N-1)`` at the root.
    nodes : tuple
        ``Split`` and ``Leaf`` objects; ``nodes[0]`` is the root.
    bound : float
        The claimed lower bound (the checker proves at least this).
    periodic : bool
        The problem of one lap of a ``p``-periodic orbit instead
        (``p = len(weights)``, ``x_{(k+1) mod p} = A x_k + B u_k``, all ``x_k``
        free in ``X``, cubic terms ``k = 0..p-1``; ``x0`` unused, the root
        intervals must contain ``X_j``): a lower bound on ``l^p(Pi^p)`` with
        weights ``1/p`` (Definition 'Optimal periodic orbit').
    first_lo, first_hi : ndarray or None
        Bounds of the first input ``u(0)`` (shape ``(m,)``), or of the first
        ``K <= N`` inputs ``u(0..K-1)`` (shape ``(K, m)``), if they are
        restricted further than ``U`` (sub-boxes of ``U``; the certificate then
        bounds the plans whose first inputs lie in them, e.g. for a tie
        margin; ``K > 1`` for the block that p-step MPC applies).
    phase_fixed : bool
        With ``periodic``: the bound is proven over the laps whose ``x_j(0)``
        is their least ``x_j`` (rows ``x_j(0) - x_j(k) <= 0``, ``k = 1..p-1``,
        with multipliers ``Leaf.sigma <= 0``; every node's intervals are
        narrowed by :func:`phase_box` first, and a leaf whose narrowed box is
        empty holds no such lap). Every orbit has such a phase and its mean
        cost does not depend on the phase, so the bound is one on
        ``l^p(Pi^p)`` all the same, and the search does not explore each
        orbit ``p`` times.
    """

    A: np.ndarray = field(repr=False)
    B: np.ndarray = field(repr=False)
    coordinate: int
    scale: float
    state_lo: np.ndarray = field(repr=False)
    state_hi: np.ndarray = field(repr=False)
    input_lo: np.ndarray = field(repr=False)
    input_hi: np.ndarray = field(repr=False)
    x0: np.ndarray = field(repr=False)
    weights: tuple = field(repr=False)
    root_lo: tuple = field(repr=False)
    root_hi: tuple = field(repr=False)
    nodes: tuple = field(repr=False)
    bound: float
    first_lo: np.ndarray | None = field(default=None, repr=False)
    first_hi: np.ndarray | None = field(default=None, repr=False)
    periodic: bool = False
    phase_fixed: bool = False

    @property
    def horizon(self) -> int:
        return len(self.weights)

    @property
    def leaves(self) -> int:
        return sum(isinstance(n, Leaf) for n in self.nodes)


def phase_box(lo, hi) -> tuple:
    """The intervals of ``x_j(0..p-1)`` of a lap with its phase fixed (:attr:`Certificate.phase_fixed`).

    ``x_j(0)`` is the least, so ``x_j(k) >= x_j(0) >= lo_0`` and ``x_j(0) <=
    x_j(k) <= hi_k``: ``(lo_0, max(lo_k, lo_0) for k >= 1)`` and ``(min_k hi_k,
    hi_1, ...)`` as lists (floats or Fractions alike). Some ``lo > hi``: no
    such lap lies in the box. The search and the checker both apply it at
    every node.
    """
    lo, hi = list(lo), list(hi)
    return [lo[0]] + [max(v, lo[0]) for v in lo[1:]], [min(hi)] + hi[1:]


def _F(a, number=Fraction) -> list:
    return [[number(float(v)) for v in row] for row in np.atleast_2d(a)]


def _fraction(v):
    """A rational of the check (``_Q``) as a ``Fraction`` (``inf`` stays ``inf``)."""
    return v if isinstance(v, (Fraction, float)) else Fraction(int(v.numerator), int(v.denominator))


def _matvec(M, v):
    return [sum((m * x for m, x in zip(row, v)), Fraction(0)) for row in M]


def reach_hull(A, B, x0, input_lo, input_hi, j: int, N: int) -> list:
    """Exact ``[(lo_k, hi_k)]``, ``k = 1..N-1``: the hull of ``x_j(k)`` over all input sequences in ``U``."""
    A, B = _F(A), _F(B)
    uc = [(Fraction(float(a)) + Fraction(float(b))) / 2 for a, b in zip(input_lo, input_hi)]
    ur = [(Fraction(float(b)) - Fraction(float(a))) / 2 for a, b in zip(input_lo, input_hi)]
    x = [Fraction(float(v)) for v in x0]
    rows = []  # row j of A^d B, d = 0, 1, ...
    AdB = B
    out = []
    for _ in range(1, N):
        x = [a + b for a, b in zip(_matvec(A, x), _matvec(B, uc))]
        rows.append(AdB[j])
        AdB = [[sum((A[r][q] * AdB[q][c] for q in range(len(A))), Fraction(0)) for c in range(len(B[0]))]
               for r in range(len(A))]
        rad = sum((abs(m) * ur[c] for row in rows for c, m in enumerate(row)), Fraction(0))
        out.append((x[j] - rad, x[j] + rad))
    return out


def exact_states(structure, x0, inputs) -> list:
    """The states ``x(0..N)`` of ``x+ = A x + B u`` in exact arithmetic (lists of Fractions; float64 data exact)."""
    A, B = _F(structure.A), _F(structure.B)
    x = [Fraction(float(v)) for v in x0]
    out = [x]
    for u in np.asarray(inputs, dtype=float):
        x = [a + b for a, b in zip(_matvec(A, x), _matvec(B, [Fraction(float(v)) for v in u]))]
        out.append(x)
    return out


def plan_value(cert_or_structure, x0, inputs, weights, boxes) -> tuple:
    """``(value, violation)`` of an input sequence in exact arithmetic.

    ``value = sum_k w_k scale x_j(k)^3`` of the exact simulation
    (:func:`exact_states`) and ``violation`` the largest amount (a Fraction, 0
    if none) by which a state ``x(1..N)`` or an input leaves its box.
    """
    s = cert_or_structure
    state_lo, state_hi, input_lo, input_hi = ([Fraction(float(v)) for v in b] for b in boxes)
    xs = exact_states(s, x0, inputs)
    scale, j = Fraction(float(s.scale)), s.coordinate
    value = sum((Fraction(w) * scale * x[j] ** 3 for w, x in zip(weights, xs)), Fraction(0))
    viol = Fraction(0)
    for u in np.asarray(inputs, dtype=float):
        u = [Fraction(float(v)) for v in u]
        viol = max([viol] + [lo - v for lo, v in zip(input_lo, u)] + [v - hi for hi, v in zip(input_hi, u)])
    for x in xs[1:]:
        viol = max([viol] + [lo - v for lo, v in zip(state_lo, x)] + [v - hi for hi, v in zip(state_hi, x)])
    return value, viol


def _solve2(M, b):
    """``M^-1 b`` for a square Fraction matrix (Gauss-Jordan); None if ``M`` is singular."""
    n = len(M)
    aug = [list(M[i]) + [b[i]] for i in range(n)]
    for c in range(n):
        r = next((r for r in range(c, n) if aug[r][c] != 0), None)
        if r is None:
            return None
        aug[c], aug[r] = aug[r], aug[c]
        for r in range(n):
            if r != c and aug[r][c] != 0:
                f = aug[r][c] / aug[c][c]
                aug[r] = [a - f * v for a, v in zip(aug[r], aug[c])]
    return [aug[i][n] / aug[i][i] for i in range(n)]


def exact_orbit(structure, inputs, boxes, *, x0=None) -> tuple:
    """The exact periodic orbit of a lap: ``(states, inputs, mean cost, margin)`` in Fractions, or None.

    The float64 data are taken as exact. Two constructions:

    * ``x0=None``: the ``p`` inputs ``u_0..u_{p-1}`` (floats, exact) define
      exactly one ``p``-periodic orbit of ``x+ = A x + B u`` when ``I - A^p`` is
      invertible, ``x_0 = (I - A^p)^-1 sum_k A^(p-1-k) B u_k`` (None if it is
      singular). Ill-conditioned when ``A^p`` is close to the identity (the
      oscillator at every multiple of 6): a tiny closure defect of the lap is
      amplified, and the margin below shows it.
    * ``x0`` given (e.g. the lap's first state) and ``B`` square and
      invertible: from ``x_0`` the inputs ``u_0..u_{p-2}`` are simulated exactly
      and the last input is solved exactly, ``u_{p-1} = B^-1 (x_0 - A x_{p-1})``,
      so that the lap closes (well-conditioned for every ``p``).

    ``margin`` is the least distance of a state or an input (the solved one
    included) to the boundary of its box: ``>= 0`` means an orbit of the
    model, whose exact mean cost ``(1/p) sum_k scale x_j(k)^3`` is then an
    upper bound on ``l^p`` (Definition 'Optimal periodic orbit') proven in
    exact arithmetic.

    Raises
    ------
    ValueError
        ``x0`` given but ``B`` not square and invertible, or of the wrong size.
    """
    A, B = _F(structure.A), _F(structure.B)
    n = len(A)
    us = [[Fraction(float(v)) for v in u] for u in np.asarray(inputs, dtype=float)]
    p = len(us)
    if x0 is None:
        acc = [Fraction(0)] * n  # sum_k A^(p-1-k) B u_k, by Horner: acc <- A acc + B u_k
        Ap = [[Fraction(int(i == k)) for k in range(n)] for i in range(n)]
        for u in us:
            acc = [a + b for a, b in zip(_matvec(A, acc), _matvec(B, u))]
            Ap = [[sum((A[i][q] * Ap[q][k] for q in range(n)), Fraction(0)) for k in range(n)] for i in range(n)]
        start = _solve2([[Fraction(int(i == k)) - Ap[i][k] for k in range(n)] for i in range(n)], acc)
        if start is None:
            return None
    else:
        start = [Fraction(float(v)) for v in np.asarray(x0, dtype=float).ravel()]
        if len(start) != n or len(B[0]) != n:
            raise ValueError(f"exact_orbit(x0=...): needs a state of dimension {n} and a square B, got "
                             f"{len(start)} and B of shape {np.shape(structure.B)}")
    xs = [start]  # simulated in Fractions (exact_states would round x_0 to float64)
    for u in us[:-1]:
        xs.append([a + b for a, b in zip(_matvec(A, xs[-1]), _matvec(B, u))])
    if x0 is not None:
        last = _solve2(B, [a - b for a, b in zip(start, _matvec(A, xs[-1]))])
        if last is None:
            raise ValueError("exact_orbit(x0=...): B is singular; pass x0=None")
        us = us[:-1] + [last]
    state_lo, state_hi, input_lo, input_hi = ([Fraction(float(v)) for v in b] for b in boxes)
    margin = min(min(min(v - lo, hi - v) for v, lo, hi in zip(x, state_lo, state_hi)) for x in xs)
    margin = min([margin] + [min(min(v - lo, hi - v) for v, lo, hi in zip(u, input_lo, input_hi)) for u in us])
    scale, j = Fraction(float(structure.scale)), structure.coordinate
    return xs, us, sum((scale * x[j] ** 3 for x in xs), Fraction(0)) / p, margin


def _leaf_bound(cert, A, B, Ax0, const, lo, hi, leaf: Leaf, where: str) -> Fraction:
    N, n, m, j = cert.horizon, len(A), len(B[0]), cert.coordinate
    lam = np.asarray(leaf.lam, dtype=float)
    if lam.shape != (N, n) or not np.all(np.isfinite(lam)):
        raise CertificateError(f"{where}: lam must be a finite ({N}, {n}) array, got shape {lam.shape}")
    L = [[_Q(float(v)) for v in row] for row in lam]
    nu_all = np.asarray(leaf.nu, dtype=float).ravel()
    cuts = [(k, c) for k in sorted(leaf.cuts) for c in leaf.cuts[k]]
    if nu_all.size != len(cuts) or not np.all(np.isfinite(nu_all)):
        raise CertificateError(f"{where}: nu must hold one finite multiplier per cut ({len(cuts)}), got {nu_all.size}")
    scale = _Q(float(cert.scale))
    periodic = cert.periodic
    terms = range(0, N) if periodic else range(1, N)  # the k with a cubic term (and an interval)
    xs = range(0, N) if periodic else range(1, N + 1)  # the state variables x_k
    total = const if periodic else const + sum((L[0][i] * Ax0[i] for i in range(n)), _Q(0))
    rx = {k: [_Q(0)] * n for k in xs}  # reduced costs of x_k from the cut rows
    rz = {k: _Q(cert.weights[k]) * scale for k in terms}  # of z_k
    if leaf.sigma is not None:  # the phase rows x_j(0) - x_j(k) <= 0 (right-hand side 0: no constant)
        if not cert.phase_fixed:
            raise CertificateError(f"{where}: phase multipliers sigma, but the certificate is not phase_fixed")
        sigma = np.asarray(leaf.sigma, dtype=float).ravel()
        if sigma.size != N - 1 or not np.all(np.isfinite(sigma)):
            raise CertificateError(f"{where}: sigma must hold one finite multiplier per phase row ({N - 1}), "
                                   f"got {sigma.size}")
        for k, v in enumerate(sigma.tolist(), start=1):
            s = min(_Q(v), _Q(0))
            rx[0][j] -= s
            rx[k][j] += s
    for (k, cut), v in zip(cuts, nu_all):
        if not (isinstance(k, (int, np.integer)) and k in terms):
            raise CertificateError(f"{where}: a cut for k={k!r}, expected {terms.start}..{terms.stop - 1}")
        if not cut_is_valid(cut, lo[k], hi[k]):
            raise CertificateError(f"{where}: cut {cut!r} is not below x^3 on [{float(lo[k])!r}, {float(hi[k])!r}] "
                                   f"(k={k})")
        nu = min(_Q(float(v)), _Q(0))
        if nu:
            a, b = exact_cut(cut)
            total -= nu * a
            rx[k][j] -= nu * b
            rz[k] += nu
    for k in xs:
        for i in range(n):
            # x_k is the next state of dynamics row k - 1 (mod N for a lap) and the current state of row k
            r = rx[k][i] - L[(k - 1) % N][i]
            if periodic or k <= N - 1:
                r += sum((A[q][i] * L[k][q] for q in range(n)), _Q(0))
            if i == j and k in terms:
                blo, bhi = lo[k], hi[k]
            else:
                blo, bhi = _Q(float(cert.state_lo[i])), _Q(float(cert.state_hi[i]))
            total += min(r * blo, r * bhi)
    ulo = [_Q(float(v)) for v in cert.input_lo]
    uhi = [_Q(float(v)) for v in cert.input_hi]
    first = [] if cert.first_lo is None else [
        ([_Q(float(v)) for v in a], [_Q(float(v)) for v in b])
        for a, b in zip(np.atleast_2d(cert.first_lo), np.atleast_2d(cert.first_hi))]
    for k in range(N):
        lo_u, hi_u = first[k] if k < len(first) else (ulo, uhi)
        for i in range(m):
            r = sum((B[q][i] * L[k][q] for q in range(n)), _Q(0))
            total += min(r * lo_u[i], r * hi_u[i])
    for k in terms:
        total += min(rz[k] * lo[k] ** 3, rz[k] * hi[k] ** 3)
    return total


def check_certificate(cert: Certificate) -> Fraction:
    """The lower bound that ``cert`` proves, recomputed in exact arithmetic.

    Raises
    ------
    CertificateError
        Root intervals that miss part of the reachable hull, a split outside
        its interval or pointing at a missing node, a node used twice, a cut
        that is not below ``x^3`` on its leaf, malformed duals, negative
        weights, phase multipliers without ``phase_fixed`` (or ``phase_fixed``
        without ``periodic``), or a proven bound below the claimed ``cert.bound``.
    """
    return _fraction(_check(cert)[0])


def leaf_bounds(cert: Certificate, warm: Certificate | None = None, warm_bounds: dict | None = None) -> tuple:
    """``(proven bound, per-leaf bounds)`` of ``cert``, as :func:`check_certificate` proves them (private to the search).

    ``warm_bounds`` (``{index: (leaf, intervals, bound)}`` from this function on ``warm``) lets a leaf be taken
    over unchecked where ``cert`` holds the very same leaf object on the same intervals, ``cert`` has the data of
    ``warm`` and its first-input box lies inside ``warm``'s: such a leaf's bound, proven over the larger box, holds
    on the smaller one (the search of a tie margin reuses the tree of the optimum; its new leaves are all checked).
    """
    reuse = None
    if warm is not None and warm_bounds is not None and _same_problem(cert, warm) and _first_inside(cert, warm):
        reuse = warm_bounds
    best, bounds = _check(cert, reuse)
    return _fraction(best), bounds


def _same_problem(a: Certificate, b: Certificate) -> bool:
    arrays = ("A", "B", "state_lo", "state_hi", "input_lo", "input_hi", "x0")
    return (all(np.array_equal(getattr(a, f), getattr(b, f)) for f in arrays) and a.coordinate == b.coordinate
            and a.scale == b.scale and tuple(a.weights) == tuple(b.weights) and a.root_lo == b.root_lo
            and a.root_hi == b.root_hi and a.periodic == b.periodic and a.phase_fixed == b.phase_fixed)


def _first_inside(a: Certificate, b: Certificate) -> bool:
    """Whether ``a``'s first-input box lies inside ``b``'s (None: ``U``)."""
    if b.first_lo is None:
        return True
    if a.first_lo is None:
        return False
    alo, ahi, blo, bhi = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (a.first_lo, a.first_hi, b.first_lo,
                                                                              b.first_hi))
    K = max(len(alo), len(blo))
    m = alo.shape[1]

    def pad(v, fill):
        return np.vstack([v, np.tile(fill, (K - len(v), 1))]) if len(v) < K else v
    return bool(np.all(pad(alo, a.input_lo.reshape(1, m)) >= pad(blo, b.input_lo.reshape(1, m)))
                and np.all(pad(ahi, a.input_hi.reshape(1, m)) <= pad(bhi, b.input_hi.reshape(1, m))))


def _check(cert: Certificate, reuse=None) -> tuple:
    """``(least leaf bound, {leaf index: (leaf, intervals, bound)})``; see :func:`check_certificate`."""
    if not isinstance(cert, Certificate):
        raise TypeError(f"cert: expected a Certificate, got {type(cert).__name__}")
    N, j = cert.horizon, cert.coordinate
    A, B = _F(cert.A, _Q), _F(cert.B, _Q)
    weights = [Fraction(w) for w in cert.weights]
    if any(w < 0 for w in weights):
        raise CertificateError("weights: the envelope bound needs w_N(k) >= 0 for every k")
    if cert.phase_fixed and not cert.periodic:
        raise CertificateError("phase_fixed: defined for a periodic orbit only")
    first_term = 0 if cert.periodic else 1
    terms = range(first_term, N)
    if len(cert.root_lo) != len(terms) or len(cert.root_hi) != len(terms):
        raise CertificateError(f"root intervals: expected {len(terms)} of them, got {len(cert.root_lo)}")
    if cert.first_lo is not None:
        if cert.periodic:
            raise CertificateError("first_lo, first_hi: not defined for a periodic orbit")
        a, b = np.asarray(cert.first_lo, dtype=float), np.asarray(cert.first_hi, dtype=float)
        m = cert.input_lo.shape[0]
        block = a.ndim == 2 and a.shape[1] == m and 1 <= len(a) <= N  # u(0..K-1), K <= N
        if a.shape != b.shape or not (a.shape == (m,) or block) \
                or np.any(a < cert.input_lo) or np.any(b > cert.input_hi) or np.any(a > b):
            raise CertificateError(f"first_lo, first_hi: expected nonempty sub-boxes of U, of shape ({m},) or "
                                   f"(K, {m}) with K <= {N}")
    xlo, xhi = Fraction(float(cert.state_lo[j])), Fraction(float(cert.state_hi[j]))
    lo = {k: _Q(float(v)) for k, v in zip(terms, cert.root_lo)}
    hi = {k: _Q(float(v)) for k, v in zip(terms, cert.root_hi)}
    if cert.periodic:  # every x_k is free in X
        hull = [(xlo, xhi)] * len(terms)
    else:
        hull = reach_hull(cert.A, cert.B, cert.x0, cert.input_lo, cert.input_hi, j, N)
    for k, (a, b) in zip(terms, hull):
        if lo[k] > max(a, xlo) or hi[k] < min(b, xhi):
            raise CertificateError(f"root interval of x_{j}({k}) = [{float(lo[k])!r}, {float(hi[k])!r}] misses part "
                                   f"of its reachable hull [{float(max(a, xlo))!r}, {float(min(b, xhi))!r}]")
    if cert.periodic:
        Ax0, const = None, Fraction(0)
    else:
        x0 = [Fraction(float(v)) for v in cert.x0]
        Ax0 = _matvec(A, x0)
        const = weights[0] * Fraction(float(cert.scale)) * x0[j] ** 3
    if not cert.nodes:
        raise CertificateError("nodes: empty tree")
    best, seen, stack, bounds = None, set(), [(0, lo, hi)], {}
    while stack:
        i, lo_i, hi_i = stack.pop()
        if not (isinstance(i, (int, np.integer)) and 0 <= i < len(cert.nodes)) or i in seen:
            raise CertificateError(f"node {i!r}: missing or used twice")
        seen.add(i)
        node, where = cert.nodes[i], f"node {i}"
        if cert.phase_fixed:
            a, b = phase_box([lo_i[k] for k in terms], [hi_i[k] for k in terms])
            lo_i, hi_i = dict(zip(terms, a)), dict(zip(terms, b))
            if isinstance(node, Leaf) and any(lo_i[k] > hi_i[k] for k in terms):
                best = math.inf if best is None else best  # no lap of the fixed phase lies in this box
                continue
        if isinstance(node, Split):
            k, s = node.k, _Q(float(node.point))
            if not (k in terms and lo_i[k] <= s <= hi_i[k]):
                raise CertificateError(f"{where}: split of x_{j}({node.k}) at {node.point!r} outside its interval")
            stack.append((node.left, lo_i, {**hi_i, k: s}))
            stack.append((node.right, {**lo_i, k: s}, hi_i))
        elif isinstance(node, Leaf):
            key = (tuple(lo_i[k] for k in terms), tuple(hi_i[k] for k in terms))
            old = reuse.get(i) if reuse is not None else None
            if old is not None and old[0] is node and old[1] == key:
                b = old[2]
            else:
                b = _leaf_bound(cert, A, B, Ax0, const, lo_i, hi_i, node, where)
            bounds[i] = (node, key, b)
            best = b if best is None else min(best, b)
        else:
            raise CertificateError(f"{where}: expected a Split or a Leaf, got {type(node).__name__}")
    claimed = float(cert.bound)
    if math.isnan(claimed) or (claimed != -math.inf and best < Fraction(claimed)):
        raise CertificateError(f"the leaves prove {float(best)!r}, less than the claimed bound {cert.bound!r}")
    return best, bounds
