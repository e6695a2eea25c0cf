"""The node LPs of the certified global solver on one persistent HiGHS model (private).

:class:`NodeLP` keeps the columns and the dynamics rows of one horizon-``N``
problem in a ``highspy.Highs`` object; a node changes the column bounds and
replaces the cut rows, and HiGHS re-solves from the previous basis (a warm
start: neighbouring nodes differ in a few bounds and cuts). scipy's
``linprog`` builds and checks a new model per call, which costs more than the
solve on these small LPs. Without highspy, :func:`node_lp` returns None and
the caller uses ``linprog``.

A node may pass a starting basis (its parent's final one, mapped to its rows
by the caller; rows without a status start basic): HiGHS takes it as an
*alien* basis and repairs it where it is not a basis of the new rows. Measured
(undiscounted N = 21 from ``x0^1``): 48 simplex iterations per node LP when
each LP started from the previous one's statuses with its cut rows re-added
(basic), 6.6 from the parent's basis; the node LPs took 5.0 s instead of 8.3 s.

The duals follow HiGHS's convention ``col_dual = c - A^T row_dual``, the same
as ``linprog``'s marginals: ``row_dual <= 0`` on an active ``<=`` row.
"""

from __future__ import annotations

import numpy as np

__all__ = ["NodeLP", "node_lp", "OPTIMAL", "INFEASIBLE", "FAILED"]

OPTIMAL, INFEASIBLE, FAILED = 0, 2, 4


def node_lp(c, A_eq, b_eq, lo, hi, tolerance: float):
    """A :class:`NodeLP`, or None if highspy is not installed."""
    try:
        import highspy
    except ImportError:
        return None
    return NodeLP(highspy, c, A_eq, b_eq, lo, hi, tolerance)


_BANNER_SHOWN = []


def _highs(highspy):
    """A new ``Highs`` object; the first one of a process prints HiGHS's banner to fd 1, which is silenced."""
    if _BANNER_SHOWN:
        return highspy.Highs()
    import os
    import sys

    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            h = highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    _BANNER_SHOWN.append(True)
    return h


class NodeLP:
    """``min c x`` s.t. ``A_eq x = b_eq``, cut rows ``A_cut x <= b_cut``, ``lo <= x <= hi`` (bounds and cuts per solve)."""

    def __init__(self, highspy, c, A_eq, b_eq, lo, hi, tolerance):
        h = _highs(highspy)
        for key, value in (("output_flag", False), ("primal_feasibility_tolerance", tolerance),
                           ("dual_feasibility_tolerance", tolerance)):
            h.setOptionValue(key, value)
        self.h, self.inf, self.status, self.highspy = h, highspy.kHighsInf, highspy.HighsModelStatus, highspy
        self.basic = highspy.HighsBasisStatus.kBasic
        V = len(c)
        self.cols = np.arange(V, dtype=np.int32)
        ok = highspy.HighsStatus.kOk
        A = A_eq.tocsr()
        b = np.asarray(b_eq, dtype=float)
        calls = (h.addVars(V, np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)),
                 h.changeColsCost(V, self.cols, np.asarray(c, dtype=float)),
                 h.addRows(A.shape[0], b, b, A.nnz, A.indptr[:-1].astype(np.int32), A.indices.astype(np.int32),
                           A.data.astype(float)))
        if any(s != ok for s in calls) or h.getNumCol() != V or h.getNumRow() != A.shape[0]:
            raise RuntimeError(f"HiGHS rejected the node LP's columns or rows (statuses {calls})")
        self.base, self.cuts = A.shape[0], 0

    def solve(self, lo, hi, A_cut, b_cut, start=None):
        """``(status, x, row duals of the dynamics, row duals of the cuts, basis)``; ``status`` OPTIMAL, INFEASIBLE or
        FAILED.

        ``A_cut``: the cut rows as a scipy sparse matrix or as CSR arrays ``(indptr, indices, data)``. ``start``:
        ``(column statuses, row statuses)``, lists of ``HighsBasisStatus`` (rows: the dynamics, then the cut rows),
        the starting basis; ``basis``: the final one in the same form (None unless OPTIMAL)."""
        h = self.h
        h.changeColsBounds(len(self.cols), self.cols, np.asarray(lo, dtype=float), np.asarray(hi, dtype=float))
        if self.cuts:
            h.deleteRows(self.cuts, np.arange(self.base, self.base + self.cuts, dtype=np.int32))
        if isinstance(A_cut, tuple):
            indptr, indices, data = A_cut
        else:
            A = A_cut.tocsr()
            indptr, indices, data = A.indptr, A.indices, A.data
        m = len(indptr) - 1
        if m:
            h.addRows(m, np.full(m, -self.inf), np.asarray(b_cut, dtype=float), int(indptr[-1]),
                      np.asarray(indptr[:-1], dtype=np.int32), np.asarray(indices, dtype=np.int32),
                      np.asarray(data, dtype=float))
        self.cuts = m
        if start is not None:
            basis = self.highspy.HighsBasis()
            basis.col_status, basis.row_status = start
            basis.alien = True
            h.setBasis(basis)
        h.run()
        status = h.getModelStatus()
        if status == self.status.kInfeasible:
            return INFEASIBLE, None, None, None, None
        if status != self.status.kOptimal:
            return FAILED, None, None, None, None
        sol = h.getSolution()
        duals = np.asarray(sol.row_dual, dtype=float)
        b = h.getBasis()
        basis = (b.col_status, b.row_status)
        return OPTIMAL, np.asarray(sol.col_value, dtype=float), duals[:self.base], duals[self.base:], basis
