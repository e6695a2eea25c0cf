"""The node LPs of the certified global solver on one persistent HiGHS model (private).

:class:`NodeLP` keeps the columns and the dynamics rows of one horizon-``N``
problem in a ``highspy.Highs`` object; a node changes the column bounds and
replaces the cut rows, and HiGHS re-solves from the previous basis (a warm
start: neighbouring nodes differ in a few bounds and cuts). scipy's
``linprog`` builds and checks a new model per call, which costs more than the
solve on these small LPs. Without highspy, :func:`node_lp` returns None and
the caller uses ``linprog``.

A node starts from its parent's final basis: the model is put back into the
parent's last LP (its rows and its ``HighsBasis``), the rows the child does not
have are deleted and its new ones added, and HiGHS keeps the statuses of the
rows that stay (new rows start basic). Measured (undiscounted N = 21 from
``x0^1``): 48 simplex iterations per node LP when each LP started from the
previous one's statuses with its cut rows re-added, 6.6-8.3 from the
parent's basis; the node LPs took 5.0 s instead of 8.3 s.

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
        self.h, self.inf, self.status = h, highspy.kHighsInf, highspy.HighsModelStatus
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

    def _add(self, A_cut, b_cut) -> None:
        """Append cut rows (CSR arrays ``(indptr, indices, data)`` or a scipy sparse matrix) ``<= b_cut``."""
        if isinstance(A_cut, tuple):
            indptr, indices, data = A_cut
        else:
            A = A_cut.tocsr()
            indptr, indices, data = A.indptr, A.indices, A.data
        m = len(indptr) - 1
        if m:
            self.h.addRows(m, np.full(m, -self.inf), np.asarray(b_cut, dtype=float), int(indptr[-1]),
                           np.asarray(indptr[:-1], dtype=np.int32), np.asarray(indices, dtype=np.int32),
                           np.asarray(data, dtype=float))
        self.cuts += m

    def _clear(self) -> None:
        if self.cuts:
            self.h.deleteRows(self.cuts, np.arange(self.base, self.base + self.cuts, dtype=np.int32))
            self.cuts = 0

    def solve(self, lo, hi, A_cut, b_cut, *, append=False, restore=None, delete=None):
        """``(status, x, row duals of the dynamics, row duals of the cuts)``; ``status`` OPTIMAL, INFEASIBLE or FAILED.

        The model's cut rows are replaced by ``A_cut x <= b_cut`` (CSR arrays ``(indptr, indices, data)`` or a scipy
        sparse matrix) and the column bounds set to ``lo``, ``hi``; the simplex starts from the basis HiGHS kept
        (the columns' and the dynamics rows' statuses of the previous LP). Other starts:

        * ``append``: the rows are added after the model's cut rows (bounds unchanged, ``lo``, ``hi`` unused): a
          cutting-plane round, continuing from the model's basis;
        * ``restore = (rows, b, basis)``: the model is first put back into the state of an earlier LP (its cut
          rows in its order, and its final basis from :meth:`basis`), then the cut rows at the positions
          ``delete`` are deleted and ``A_cut`` is appended; HiGHS keeps the statuses of the rows that stay, and
          the new rows start basic (a child node starting from its parent's basis).

        The duals of the cut rows are in the model's order (the rows that stayed, then the new ones)."""
        h = self.h
        if restore is not None:
            rows, b, basis = restore
            self._clear()
            self._add(rows, b)
            h.setBasis(basis)
            if delete is not None and len(delete):
                h.deleteRows(len(delete), (self.base + np.asarray(delete)).astype(np.int32))
                self.cuts -= len(delete)
        elif not append:
            self._clear()
        if not append:
            h.changeColsBounds(len(self.cols), self.cols, np.asarray(lo, dtype=float), np.asarray(hi, dtype=float))
        self._add(A_cut, b_cut)
        h.run()
        status = h.getModelStatus()
        if status == self.status.kInfeasible:
            return INFEASIBLE, None, None, None
        if status != self.status.kOptimal:
            return FAILED, None, None, None
        sol = h.getSolution()
        duals = np.asarray(sol.row_dual, dtype=float)
        return OPTIMAL, np.asarray(sol.col_value, dtype=float), duals[:self.base], duals[self.base:]

    def basis(self):
        """The model's current simplex basis (a ``HighsBasis``, for ``restore``)."""
        return self.h.getBasis()
