"""The node relaxation of the certified branch and bound: one horizon-``N`` problem's LP (private).

:class:`Relaxation` holds the float LP data of one problem of
:mod:`finite_empc.continuous._bnb` (built once per search) in multiple-shooting
form:

* unknowns ``x_1..x_N``, ``u_0..u_{N-1}`` and ``z_1..z_{N-1}`` (``z_k`` stands
  for ``x_j(k)^3``), minimise ``sum_k w_k scale z_k``;
* the dynamics as equalities, the boxes and a node's intervals as bounds,
  ``z_k in [lo_k^3, hi_k^3]``;
* the node's cut rows (:class:`~finite_empc.continuous._cuts.CutSet`).

It solves a node's LPs on one persistent HiGHS model
(:mod:`finite_empc.continuous._lp`; a node starts from its parent's last LP
and basis, :class:`Start`; a cutting-plane round appends its rows), falls back
to scipy's ``linprog`` (a fresh model, an elastic LP for an infeasible node,
HiGHS's default tolerances), turns the duals into the weak-duality bound that
the certificate will prove, and simulates plans.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ._cuts import CutSet
from ._lp import INFEASIBLE, OPTIMAL, node_lp
from .certificate import phase_box

__all__ = ["Relaxation", "Result", "Start", "linprog_api", "HIGHS", "PERIODIC_DEFECT", "PHASE_FIX", "ELASTIC"]

#: HiGHS options of the node LPs: tight tolerances, so that the duals give a bound close to the LP value.
HIGHS = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}
#: A lap from an LP point counts as an orbit if it is periodic to this (its value is then an estimate).
PERIODIC_DEFECT = 1e-9
#: Fix the phase of a lap (``Certificate.phase_fixed``): its ``x_j(0)`` is its least ``x_j``, so the search does not
#: explore each orbit ``p`` times, once per phase.
PHASE_FIX = True
#: Penalty per unit of branching-bound violation in the elastic LP of an infeasible node (times the largest weight).
ELASTIC = 1e4


def linprog_api():
    try:
        from scipy.optimize import linprog
        from scipy.sparse import coo_matrix
    except ImportError as err:  # pragma: no cover - scipy is in the refine and test extras
        raise ImportError("solver='global' needs scipy (pip install 'finite_empc[refine]')") from err
    return linprog, coo_matrix


class Result(NamedTuple):
    """The parts of an LP result the search reads (as scipy's ``OptimizeResult``)."""

    status: int
    x: np.ndarray
    message: str


class Relaxation:
    """The float LP data of one horizon-``N`` problem (built once per search)."""

    def __init__(self, s, model, x0, w, first=None, periodic=False):
        self.s, self.model, self.w = s, model, np.asarray(w, dtype=float)
        self.periodic = bool(periodic)
        self.x0 = None if periodic else np.asarray(x0, dtype=float)
        self.N, self.n, self.m, self.j = len(w), s.state_dim, s.input_dim, s.coordinate
        N, n, m = self.N, self.n, self.m
        # the cubic terms: k = 1..N-1 (x_0 is given) or, for one lap of an orbit, k = 0..N-1; x row of k = k - off
        self.off = 0 if periodic else 1
        self.ks = np.arange(self.off, N)
        self.T = len(self.ks)
        self.nx, self.nu = N * n, N * m
        self.V = N * n + N * m + self.T
        _, coo = linprog_api()
        rows, cols, vals = [], [], []
        for k in range(N):
            for i in range(n):
                r = k * n + i
                rows.append(r), cols.append(self.xi((k + 1) % N if periodic else k + 1, i)), vals.append(1.0)
                for q in range(n):
                    if (periodic or k >= 1) and s.A[i, q] != 0:
                        rows.append(r), cols.append(self.xi(k, q)), vals.append(-s.A[i, q])
                for q in range(m):
                    if s.B[i, q] != 0:
                        rows.append(r), cols.append(self.ui(k, q)), vals.append(-s.B[i, q])
        self.A_eq = coo((vals, (rows, cols)), shape=(N * n, self.V)).tocsr()
        self.A_eqT = self.A_eq.T.tocsr()
        self.b_eq = np.zeros(N * n)
        if not periodic:
            self.b_eq[:n] = s.A @ self.x0
        self.tw = self.w[self.ks]  # the weights of the cubic terms
        self.c = np.zeros(self.V)
        self.c[self.nx + self.nu:] = self.tw * s.scale
        self.const = 0.0 if periodic else self.w[0] * s.scale * self.x0[self.j] ** 3
        lo, hi = np.full(self.V, -np.inf), np.full(self.V, np.inf)  # z_k: set per node
        lo[:self.nx], hi[:self.nx] = np.tile(model.state_lo, N), np.tile(model.state_hi, N)
        lo[self.nx:self.nx + self.nu] = np.tile(model.input_lo, N)
        hi[self.nx:self.nx + self.nu] = np.tile(model.input_hi, N)
        self.first = None
        if first is not None:  # sub-boxes of U for u(0) (shape (m,)) or for u(0..K-1) (shape (K, m))
            self.first = tuple(np.asarray(v, dtype=float).copy() for v in first)
            K = self.first[0].size // self.m
            lo[self.nx:self.nx + K * self.m], hi[self.nx:self.nx + K * self.m] = (v.ravel() for v in self.first)
        self.lo, self.hi = lo, hi
        self.xj_cols = (self.ks - self.off) * n + self.j
        # one lap of an orbit: its phase is fixed so that x_j(0) is its least x_j (rows x_j(0) - x_j(k) <= 0)
        self.phase_rows = R = N - 1 if periodic and PHASE_FIX else 0
        cols = np.array([[self.xi(0, self.j), self.xi(k, self.j)] for k in range(1, R + 1)], dtype=np.intp)
        self.A_phase = coo((np.tile([1.0, -1.0], R), (np.repeat(np.arange(R), 2), cols.ravel())),
                           shape=(R, self.V)).tocsr()
        self.lp = node_lp(self.c, self.A_eq, self.b_eq, lo, hi, HIGHS["primal_feasibility_tolerance"])
        self._elastic_lp = self._elastic_eq = None  # built at the first infeasible node
        self.row_pos = None  # per cut row of the persistent model: its CutSet row (-1 - i: phase row i)

    def xi(self, k, i):
        return (k - self.off) * self.n + i

    def ui(self, k, i):
        return self.nx + k * self.m + i

    def zi(self, k):
        return self.nx + self.nu + k - self.off

    def box(self, lo_k, hi_k):
        """A node's intervals, narrowed by :func:`~finite_empc.continuous.certificate.phase_box` for a lap."""
        if not self.phase_rows:
            return lo_k, hi_k
        lo, hi = phase_box(lo_k.tolist(), hi_k.tolist())
        return np.array(lo), np.array(hi)

    def node_bounds(self, lo_k, hi_k):
        """Variable bounds of a node: the boxes, its intervals of ``x_j(1..N-1)``, ``z_k in [lo_k^3, hi_k^3]``."""
        lo, hi = self.lo.copy(), self.hi.copy()
        lo[self.xj_cols], hi[self.xj_cols] = lo_k, hi_k
        lo[self.nx + self.nu:], hi[self.nx + self.nu:] = lo_k ** 3, hi_k ** 3
        return lo, hi

    def rows(self, cuts, only=None):
        """The cut rows ``z_k >= a + b x_j(k)`` as ``b x_j(k) - z_k <= -a`` in CSR arrays (two entries per row) and
        their right-hand sides, in the CutSet's order, then a lap's phase rows; ``only``: just these CutSet rows."""
        a, b = cuts.coefficients()
        term = cuts.term
        if only is not None:
            a, b, term = a[only], b[only], term[only]
        m = len(term)
        ks = self.ks[term]
        indices = np.column_stack([self.xi(ks, self.j), self.zi(ks)]).ravel()
        data = np.column_stack([b, -np.ones(m)]).ravel()
        indptr = np.arange(0, 2 * m + 1, 2)
        b_cut = -a
        if self.phase_rows and only is None:  # the phase rows after the cut rows (their duals: the leaf's sigma)
            P_ = self.A_phase
            indptr = np.concatenate([indptr, 2 * m + P_.indptr[1:]])
            indices, data = np.concatenate([indices, P_.indices]), np.concatenate([data, P_.data])
            b_cut = np.concatenate([b_cut, np.zeros(self.phase_rows)])
        return (indptr, indices, data), b_cut

    def solve(self, lo_k, hi_k, cuts, elastic=False, fresh=False, loose=False, start=None, added=None):
        """One LP on the node's :class:`~finite_empc.continuous._cuts.CutSet` ``cuts``: ``(res, lam, nu)``, the
        duals of the dynamics and of the cut rows (in the CutSet's order, then a lap's phase rows; None if the LP
        failed). :meth:`bound` turns them into the leaf's bound.

        ``start``: the parent's :class:`Start`; the persistent model goes back
        to the parent's last LP and its basis, then trades the parent's rows
        for the node's (:meth:`_from_parent`; new rows start basic).
        ``added``: ``(positions, rows before)`` from ``CutSet.add_tangents``:
        a cutting-plane round, whose new rows are appended to the persistent
        model, which goes on from its basis (``self.row_pos`` tracks which
        CutSet row each model row is).

        ``fresh``: on a new model (scipy's ``linprog``) instead of the persistent
        HiGHS one; ``loose``: with HiGHS's default tolerances instead of
        :data:`HIGHS` (the retries of :func:`_node` when an LP fails).
        ``elastic``: every state bound becomes a row with a penalised slack, so
        that an infeasible node still has duals (and a large bound).
        """
        node_lo, node_hi = self.node_bounds(lo_k, hi_k)
        if not elastic and not fresh and self.lp is not None:
            if added is not None:
                inv, before = added
                new = inv[before:]
                A_new, b_new = self.rows(cuts, new)
                status, x, lam, duals = self.lp.solve(None, None, A_new, b_new, append=True)
                pos = self.row_pos
                self.row_pos = np.concatenate([np.where(pos >= 0, inv[np.maximum(pos, 0)], pos), new])
            elif start is not None:
                restore, delete, self.row_pos, new = self._from_parent(start, cuts)
                A_new, b_new = self.rows(cuts, new)
                status, x, lam, duals = self.lp.solve(node_lo, node_hi, A_new, b_new, restore=restore, delete=delete)
            else:
                A_cut, b_cut = self.rows(cuts)
                status, x, lam, duals = self.lp.solve(node_lo, node_hi, A_cut, b_cut)
                self.row_pos = np.concatenate([np.arange(len(cuts)), -1 - np.arange(self.phase_rows)])
            res = Result(status, x, "HiGHS (highspy): " + ("infeasible" if status == INFEASIBLE else "failed"))
            if status != OPTIMAL:
                return res, None, None
            nu = np.empty(len(cuts) + self.phase_rows)
            cut = self.row_pos >= 0
            nu[self.row_pos[cut]] = duals[cut]
            nu[len(cuts) - 1 - self.row_pos[~cut]] = duals[~cut]
            return res, lam, nu
        A_cut, b_cut = self.rows(cuts)
        indptr, indices, data = A_cut
        if elastic and not fresh and not loose and self.lp is not None:
            lp, A_ub, b_ub, lo, hi = self._elastic(A_cut, b_cut, node_lo, node_hi)
            status, x, lam, nu = lp.solve(lo, hi, A_ub, b_ub)
            res = Result(status, x, "HiGHS (highspy), elastic: " + ("infeasible" if status == INFEASIBLE else "failed"))
            if status != OPTIMAL:
                return res, None, None
            return res, lam, nu[:len(b_cut)]
        linprog, coo = linprog_api()
        from scipy.sparse import csr_matrix

        if elastic:
            lp, A_ub, b_ub, lo, hi = self._elastic(A_cut, b_cut, node_lo, node_hi, model=False)
            indptr_, indices_, data_ = A_ub
            A_ub = csr_matrix((data_, indices_, indptr_), shape=(len(indptr_) - 1, self.V + 2 * self.nx))
            A_eq, c = self._elastic_eq
        else:
            A_ub, b_ub, A_eq, c, lo, hi = (csr_matrix((data, indices, indptr), shape=(len(indptr) - 1, self.V)), b_cut,
                                           self.A_eq, self.c, node_lo, node_hi)
        res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=self.b_eq, bounds=np.column_stack([lo, hi]),
                      method="highs", options={} if loose else HIGHS)
        if res.status != 0:
            return res, None, None
        return res, np.asarray(res.eqlin.marginals, dtype=float), np.asarray(res.ineqlin.marginals, dtype=float)[
            :len(b_cut)]

    def bound(self, cuts, lam, nu, lo_k, hi_k):
        """``(lam (N, n), nu <= 0, bound)`` of an LP's duals on the node (:meth:`_dual_bound` with its rows)."""
        A_cut, b_cut = self.rows(cuts)
        return self._dual_bound(lam, nu, A_cut, b_cut, *self.node_bounds(lo_k, hi_k))

    def final_basis(self, cuts) -> Start:
        """The persistent model's state after a node's last LP, for its children (:meth:`_from_parent`)."""
        pos = self.row_pos
        return Start(cuts, pos.astype(np.int32), self.lp.basis())

    def _from_parent(self, start: Start, cuts):
        """How a node's first LP starts from its parent's last one: ``(restore, delete, row_pos, new)``, the
        parent's rows in the model's order and its basis, the model rows to delete (those the node does not have),
        the node's CutSet row of each model row afterwards, and the node's rows to add (see ``NodeLP.solve``)."""
        parent, pos = start.cuts, start.row_pos.astype(np.intp)
        A, b = self.rows(parent)  # every row has two entries (a cut's x_j and z, a phase row's two x_j): reorder
        order = np.where(pos >= 0, pos, len(parent) - 1 - pos)
        if len(A[1]) != 2 * len(order):
            raise AssertionError(f"node LP rows with {len(A[1])} entries, expected two per row ({len(order)})")
        indices, data = A[1].reshape(-1, 2)[order].ravel(), A[2].reshape(-1, 2)[order].ravel()
        restore = ((np.arange(0, 2 * len(order) + 1, 2), indices, data), b[order], start.basis)
        cut = np.flatnonzero(pos >= 0)
        where = {k: i for i, k in enumerate(cuts.key_array().tolist())}  # key bytes -> the node's CutSet row
        keys = parent.key_array()[pos[cut]].tolist()  # the parent's CutSet is final once its basis is taken
        child = np.fromiter((where.get(k, -1) for k in keys), dtype=np.intp, count=len(cut))
        stays = child >= 0
        delete = cut[~stays]
        mapped = pos.copy()
        mapped[cut[stays]] = child[stays]
        have = np.zeros(len(cuts), dtype=bool)
        have[child[stays]] = True
        new = np.flatnonzero(~have)
        row_pos = np.concatenate([np.delete(mapped, delete), new])
        return restore, delete, row_pos, new

    def _elastic(self, A_cut, b_cut, node_lo, node_hi, model=True):
        """The elastic LP of a node: every state bound as rows ``x >= lo - s``, ``x <= hi + t`` with the slacks
        penalised in the objective, after the cut rows. ``(its persistent HiGHS model or None, rows as CSR arrays,
        right-hand sides, column bounds)``; the model is built at the first infeasible node (``model=False``: only the
        data, for ``linprog``)."""
        nx, E, V = self.nx, 2 * self.nx, self.V
        if self._elastic_eq is None:
            from scipy.sparse import coo_matrix, hstack

            A_eq = hstack([self.A_eq, coo_matrix((self.A_eq.shape[0], E))]).tocsr()
            c = np.r_[self.c, np.full(E, ELASTIC * max(1.0, self.w.max()) * self.s.scale)]
            self._elastic_eq = (A_eq, c)
        lo, hi = node_lo.copy(), node_hi.copy()
        lo[:nx], hi[:nx] = -np.inf, np.inf
        xlo, xhi = self.model.state_lo[self.j], self.model.state_hi[self.j]
        # z_k free above (a cut valid on the node's interval may exceed hi_k^3 outside it), and bounded below
        # by far less than the cuts reach where the dynamics can take x_j (|u| bounded)
        lo[nx + self.nu:], hi[nx + self.nu:] = -1e3 * (1 + max(abs(xlo), abs(xhi))) ** 3, np.inf
        lo, hi = np.r_[lo, np.zeros(E)], np.r_[hi, np.full(E, np.inf)]
        indptr, indices, data = A_cut
        r = np.arange(E)
        # row 2i: -x_i - s_2i <= -lo_i; row 2i + 1: x_i - s_2i+1 <= hi_i (two entries per row)
        s_idx = np.column_stack([np.repeat(np.arange(nx), 2), V + r]).ravel()
        s_val = np.column_stack([np.tile([-1.0, 1.0], nx), -np.ones(E)]).ravel()
        rows = (np.r_[indptr, indptr[-1] + 2 + 2 * r], np.r_[indices, s_idx], np.r_[data, s_val])
        b_ub = np.r_[b_cut, np.ravel(np.column_stack([-node_lo[:nx], node_hi[:nx]]))]
        if model and self._elastic_lp is None:
            A_eq, c = self._elastic_eq
            self._elastic_lp = node_lp(c, A_eq, self.b_eq, lo, hi, HIGHS["primal_feasibility_tolerance"])
        return (self._elastic_lp if model else None), rows, b_ub, lo, hi

    def _dual_bound(self, lam, nu, A_cut, b_cut, lo, hi):
        """``(lam (N, n), nu <= 0, bound)``: the weak-duality bound of the duals with the node's bounds (floats).

        ``nu`` holds the cut rows' duals, then the phase rows' (for a lap)."""
        nu = np.minimum(nu, 0.0)
        indptr, indices, data = A_cut  # CSR arrays: A_cut^T nu by a bincount over the entries
        cut_r = np.bincount(indices, weights=data * np.repeat(nu, np.diff(indptr)), minlength=self.V)
        r = self.c - self.A_eqT @ lam - cut_r
        bound = self.const + lam @ self.b_eq + nu @ b_cut + np.minimum(r * lo, r * hi).sum()
        return lam.reshape(self.N, self.n), nu, float(bound)

    def split(self, y):
        x = y[:self.nx].reshape(self.N, self.n)
        u = y[self.nx:self.nx + self.nu].reshape(self.N, self.m)
        z = y[self.nx + self.nu:self.V]
        return x, u, z

    def candidate(self, x, u):
        """A plan from an LP point: its inputs, or for an orbit the lap ``(states, inputs)``."""
        return (x, u) if self.periodic else u

    def trace(self, plan):
        """``x_j`` at the cubic terms of a plan (for branching around it)."""
        if self.periodic:
            return plan[0][:, self.j]
        return self.simulate(plan)[1:self.N, self.j]

    def simulate(self, u):
        """States ``x_0..x_N`` of inputs ``u`` by the structure's ``A x + B u`` (the dynamics the certificate
        proves; ``check_structure`` holds the model's ``f`` to them), a numpy loop without the model's checks."""
        A, B = self.s.A, self.s.B
        xs = np.empty((self.N + 1, self.n))
        xs[0] = x = self.x0
        for k in range(self.N):
            xs[k + 1] = x = A @ x + B @ u[k]
        return xs

    def plan(self, u):
        """``(value, plan)``: inputs clipped into ``U`` and simulated (inf if a state leaves ``X``).

        For an orbit, ``u`` is a lap ``(states, inputs)``: its value is inf
        unless it is periodic to :data:`PERIODIC_DEFECT` inside the boxes.
        """
        model = self.model
        if self.periodic:
            x, u = (np.asarray(v, dtype=float) for v in u)
            x = np.clip(x.reshape(self.N, self.n), model.state_lo, model.state_hi)
            u = model.clip_input(u.reshape(self.N, self.m))
            defect = float(np.max(np.abs(np.roll(x, -1, axis=0) - model.step(x, u))))
            if defect > PERIODIC_DEFECT:
                return math.inf, (x, u)
            r = int(np.argmin(x[:, self.j]))  # the phase of the search: x_j(0) least (the same orbit)
            x, u = np.roll(x, -r, axis=0), np.roll(u, -r, axis=0)
            return float(np.dot(self.tw * self.s.scale, x[:, self.j] ** 3)), (x, u)
        u = model.clip_input(np.asarray(u, dtype=float).reshape(self.N, self.m))
        if self.first is not None:
            K = self.first[0].size // self.m
            u[:K] = np.clip(u[:K], *(v.reshape(K, self.m) for v in self.first))
        xs = self.simulate(u)
        if model.admissible is not None:
            if model.trajectory_violation(xs, u) > 0:
                return math.inf, u
        elif not (np.all(np.isfinite(xs)) and np.all(xs >= model.state_lo) and np.all(xs <= model.state_hi)):
            return math.inf, u  # (u is clipped into U)
        return float(self.const + np.dot(self.w[1:] * self.s.scale, xs[1:self.N, self.j] ** 3)), u


class Start(NamedTuple):
    """What a child needs to start from its parent's last LP: the parent's CutSet, the CutSet row of each of the
    persistent model's cut rows (``-1 - i``: phase row ``i``) and the final ``HighsBasis``. (The cut rows' keys,
    which match the parent's rows to the child's, are taken from the CutSet when a child starts: stored per node,
    they were a quarter of the search's memory.)"""

    cuts: CutSet
    row_pos: np.ndarray
    basis: object
