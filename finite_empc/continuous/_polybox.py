"""Exact polynomials and a proven lower bound of one over a box and a polytope (kernel of ``storage.py``).

The dissipation inequality of a polynomial storage (Assumption 'Strict
dissipativity', eq. (rot_cost)) is the statement ``g(z) >= 0`` on
``Omega = {z = (x, u): x in X, u in U, A x + B u in X}`` for the polynomial

    g(x, u) = l(x, u) - c + lambda(x) - lambda(A x + B u).

This module builds ``g`` exactly (``Fraction`` coefficients, the float64 data
taken as exact rationals) and proves a lower bound of it on ``Omega`` by
branch and bound over boxes. On a box ``zc + [-r, r]`` (dyadic ``zc``, ``r``:
exact floats), ``g(zc + d) = sum_alpha t_alpha d^alpha`` with the Taylor
coefficients ``t_alpha = sum_gamma zc^gamma K[gamma, alpha]``, and for every
``z`` in the box and in ``Omega`` and any ``mu >= 0``

    g(z) >= g(z) + sum_i mu_i (s_i G_i z - 1)                  (G = [A B], s_i = +-1)
         >= t_0 + sum_i mu_i h_i(zc) - sum_v |a_v + (G^T s mu)_v| r_v - sum_{|alpha| >= 2} |t_alpha| r^alpha,

where the term of an even monomial with ``t_alpha > 0`` is dropped (it is
``>= 0``). The multipliers ``mu`` of the two rows of ``A x + B u in X`` (the
side nearer to ``zc``) are chosen among the breakpoints of this concave
piecewise-linear function (the exact maximiser for one or two rows), so a box
that straddles the boundary of ``Omega`` is not charged for ``g`` outside it.
A box whose every point has ``|G_i z| > 1`` is empty in ``Omega``.

Arithmetic: the bounds are evaluated in float64, vectorised over blocks of
boxes, and made rigorous by a rounding-error term (Higham, *Accuracy and
Stability of Numerical Algorithms*, 2nd ed., Lemma 3.1/Eq. (3.5): a sum of
``k`` products has error at most ``gamma_k sum |terms|``, ``gamma_k = k u /
(1 - k u)``, ``u = 2^-53``, in any order of summation): each Taylor coefficient
is charged ``2 gamma_{q} (|Mz| |K|)_alpha`` with ``q`` the number of monomials
plus the degree plus 2, and the final sum ``8 gamma_{q + 32}`` times the sum of
the absolute values of its terms. ``K`` is rounded from the exact
coefficients (relative error ``u``, inside the same charge). No solver's
claim enters: the float LP or local search only chooses ``lambda``.
"""

from __future__ import annotations

import itertools
import math
from fractions import Fraction

import numpy as np

UNIT = 2.0 ** -53


def gamma(k: int) -> float:
    """Higham's ``gamma_k = k u / (1 - k u)`` (``u = 2^-53``)."""
    return k * UNIT / (1 - k * UNIT)


def monomials(dim: int, degree: int, *, constant: bool = True) -> list:
    """Exponent tuples of the monomials of degree ``<= degree`` in ``dim`` variables, by degree."""
    out = [e for d in range(0 if constant else 1, degree + 1)
           for e in itertools.product(range(d + 1), repeat=dim) if sum(e) == d]
    return out


def _add(p: dict, q: dict, factor=1) -> dict:
    r = dict(p)
    for k, v in q.items():
        r[k] = r.get(k, 0) + factor * v
    return {k: v for k, v in r.items() if v != 0}


def _mul(p: dict, q: dict) -> dict:
    r: dict = {}
    for k1, v1 in p.items():
        for k2, v2 in q.items():
            k = tuple(a + b for a, b in zip(k1, k2))
            r[k] = r.get(k, 0) + v1 * v2
    return {k: v for k, v in r.items() if v != 0}


def _power(p: dict, k: int, dim: int) -> dict:
    r = {(0,) * dim: Fraction(1)}
    for _ in range(k):
        r = _mul(r, p)
    return r


def _linear(row, dim: int) -> dict:
    return {tuple(int(i == v) for i in range(dim)): Fraction(float(c)) for v, c in enumerate(row) if c != 0}


def dissipation_polynomial(structure, exponents, coefficients, c: Fraction) -> dict:
    """``g(x, u) = scale x_j^3 - c + lambda(x) - lambda(A x + B u)`` exactly, as ``{exponent: Fraction}``.

    ``lambda(x) = sum_e coefficients[e] x^e`` (``exponents`` over the state,
    ``coefficients`` Fractions); variables ``z = (x, u)``.
    """
    n, m = structure.state_dim, structure.input_dim
    dim = n + m
    G = np.hstack([structure.A, structure.B])
    xs = [_linear([int(v == i) for v in range(dim)], dim) for i in range(n)]
    ys = [_linear(G[i], dim) for i in range(n)]
    j = structure.coordinate
    g = {(0,) * dim: -Fraction(c)}
    g = _add(g, {k: Fraction(float(structure.scale)) * v for k, v in _power(xs[j], 3, dim).items()})
    for e, a in zip(exponents, coefficients):
        if a == 0:
            continue
        px, py = {(0,) * dim: Fraction(1)}, {(0,) * dim: Fraction(1)}
        for i, k in enumerate(e):
            px, py = _mul(px, _power(xs[i], k, dim)), _mul(py, _power(ys[i], k, dim))
        g = _add(_add(g, px, a), py, -a)
    return g


class BoxBound:
    """Proven lower bounds of an exact polynomial ``g`` on boxes intersected with ``{|G_i z| <= 1}``.

    Parameters
    ----------
    g : dict
        ``{exponent: Fraction}`` (:func:`dissipation_polynomial`).
    G : ndarray, shape (q, dim)
        Rows of the polytope ``-1 <= G z <= 1`` (the next state in ``X``,
        scaled to the unit box).
    """

    def __init__(self, g: dict, G):
        self.dim = len(next(iter(g)))
        self.degree = max(sum(e) for e in g)
        self.exps = monomials(self.dim, self.degree)
        index = {e: i for i, e in enumerate(self.exps)}
        q = len(self.exps)
        K = np.zeros((q, q))
        for gam in self.exps:
            for al in self.exps:
                b = tuple(x + y for x, y in zip(al, gam))
                if b in g:
                    K[index[gam], index[al]] = float(g[b] * math.prod(math.comb(bb, aa) for bb, aa in zip(b, al)))
        self.K, self.absK = K, np.abs(K)
        self.E = np.array(self.exps, dtype=float)
        self.high = self.E.sum(1) >= 2
        self.even = np.all(self.E % 2 == 0, axis=1)
        self.linear = [index[tuple(int(i == v) for i in range(self.dim))] for v in range(self.dim)]
        self.G = np.asarray(G, dtype=float)
        self.err_t = 2 * gamma(q + self.degree + 2)
        self.err_sum = 8 * gamma(q + 32)

    def taylor(self, zc):
        """Float Taylor coefficients at the centres and their rigorous error bounds."""
        Mz = np.prod(zc[:, None, :] ** self.E[None], axis=2)
        return Mz @ self.K, self.err_t * (np.abs(Mz) @ self.absK)

    def lower(self, zc, r):
        """Proven lower bounds of ``g`` on the boxes ``zc + [-r, r]`` within the polytope (``inf``: empty)."""
        T, err = self.taylor(zc)
        R = np.prod(r[:, None, :] ** self.E[None], axis=2)
        absT = np.abs(T)
        drop = self.even[None, :] & (T > 0)
        high = np.where(drop, 0.0, absT)[:, self.high]
        ho = (high * R[:, self.high]).sum(1)
        a = T[:, self.linear]
        Gz = zc @ self.G.T
        sign = np.where(Gz >= 0, 1.0, -1.0)
        h = sign * Gz - 1.0
        grad = sign[:, :, None] * self.G[None]
        spread = np.abs(self.G)[None] * r[:, None, :]
        gz_err = gamma(self.dim + 2) * (np.abs(zc) @ np.abs(self.G).T + spread.sum(2))
        empty = np.any(np.abs(Gz) - spread.sum(2) - gz_err > 1.0, axis=1)
        best, best_mu = self._lagrangian(T[:, 0], a, h, grad, r)
        S = (absT[:, 0] + (best_mu * (np.abs(Gz) + 1 + gz_err)).sum(1)
             + ((np.abs(a) + np.abs(np.einsum("nj,nji->ni", best_mu, grad))) * r).sum(1) + (absT * R).sum(1))
        lb = best - ho - (err * R).sum(1) - self.err_sum * S - (best_mu * gz_err).sum(1)
        lb[empty] = np.inf
        return lb

    def _lagrangian(self, t0, a, h, grad, r):
        n, q = h.shape
        cands = [np.zeros((n, q))]
        dim = a.shape[1]
        with np.errstate(divide="ignore", invalid="ignore"):
            for j in range(q):
                for v in range(dim):
                    mu = np.zeros((n, q))
                    mu[:, j] = np.where(grad[:, j, v] != 0, -a[:, v] / grad[:, j, v], 0.0)
                    cands.append(mu)
            if q == 2:
                for v, w in itertools.permutations(range(dim), 2):
                    M2 = np.stack([grad[:, :, v], grad[:, :, w]], axis=1)
                    det = M2[:, 0, 0] * M2[:, 1, 1] - M2[:, 0, 1] * M2[:, 1, 0]
                    ok = np.abs(det) > 1e-14
                    mu = np.zeros((n, q))
                    rhs0, rhs1 = -a[:, v], -a[:, w]
                    mu[ok, 0] = (rhs0 * M2[:, 1, 1] - rhs1 * M2[:, 0, 1])[ok] / det[ok]
                    mu[ok, 1] = (M2[:, 0, 0] * rhs1 - M2[:, 1, 0] * rhs0)[ok] / det[ok]
                    cands.append(mu)
        best = np.full(n, -np.inf)
        best_mu = np.zeros((n, q))
        for mu in cands:
            mu = np.where(np.isfinite(mu), np.clip(mu, 0.0, None), 0.0)
            val = t0 + (mu * h).sum(1) - (np.abs(a + np.einsum("nj,nji->ni", mu, grad)) * r).sum(1)
            better = val > best
            best = np.where(better, val, best)
            best_mu[better] = mu[better]
        return best, best_mu


def prove_lower_bound(bound: BoxBound, centre, radius, target: float, *, max_boxes: int = 2_000_000,
                      block: int = 20_000):
    """Branch and bound: a proven ``min g`` over the leaves, or the open boxes where ``target`` failed.

    Splits every box whose bound is below ``target`` in half along its
    relatively widest side (exact: dyadic halving), from the root box
    ``centre + [-radius, radius]``.

    Returns
    -------
    (least_leaf_bound, leaves, boxes, open_centres, open_radii, open_bounds)
        ``open_*`` empty iff the search is complete; ``least_leaf_bound`` is
        then a lower bound of ``g`` on the whole domain (``inf`` if empty).
    """
    zc = np.asarray(centre, dtype=float)[None].copy()
    r = np.asarray(radius, dtype=float)[None].copy()
    r0 = r[0].copy()
    least, leaves, boxes = math.inf, 0, 0
    while len(zc):
        lb = np.concatenate([bound.lower(zc[i:i + block], r[i:i + block]) for i in range(0, len(zc), block)])
        boxes += len(zc)
        done = lb >= target
        if done.any():
            least = min(least, float(lb[done].min()))
            leaves += int(done.sum())
        zc, r, lb = zc[~done], r[~done], lb[~done]
        if not len(zc):
            break
        if boxes + 2 * len(zc) > max_boxes:
            return least, leaves, boxes, zc, r, lb
        side = np.argmax(r / r0, axis=1)
        rows = np.arange(len(r))
        half = r[rows, side] / 2
        r = r.copy()
        r[rows, side] = half
        step = np.zeros_like(zc)
        step[rows, side] = half
        zc, r = np.vstack([zc - step, zc + step]), np.vstack([r, r])
    empty = np.zeros((0, zc.shape[1]))
    return least, leaves, boxes, empty, empty, np.zeros(0)
