"""CSR kernels every algorithm shares (private).

A :class:`~finite_empc.system.FiniteSystem` is compiled once into CSR arrays
(``indptr``, ``heads``, ``tails``, ``costs``): the transitions of state ``i``
occupy positions ``indptr[i]:indptr[i+1]``. These vectorised kernels work on
such arrays (or on any edge list ``src -> dst``), never per transition in
Python: segment minima, row blocks, first true entry per row, forward
reachability, backward steps to a target set, predecessor lists and dead-end
pruning.

**Block sizes.** Passes over all transitions run in blocks of rows of about
``block_sizes()["rows"]`` transitions (default ``1 << 16``: the temporaries
of a block stay in cache); counting sorts run in blocks of
``block_sizes()["sort"]`` edges (default ``1 << 20``). Use the context
manager :func:`block_sizes` (exported as ``finite_empc.block_sizes``) to
change them, e.g. to test that tiny blocks give the same results.
"""

from __future__ import annotations

import contextlib
import math

import numpy as np

__all__ = ["block_sizes", "rotated", "segment_min", "row_min", "row_blocks", "segments", "first_per_row", "row_pointer",
           "reachable", "steps_to", "predecessors", "prune", "index_dtype"]

_SIZES = {"rows": 1 << 16, "sort": 1 << 20}


@contextlib.contextmanager
def block_sizes(rows: int | None = None, sort: int | None = None):
    """Temporarily set the block sizes of the blocked passes (a context manager).

    Parameters
    ----------
    rows : int, optional
        Transitions per block of rows (DP steps, Howard's passes, certificates).
    sort : int, optional
        Edges per block of the counting sorts (pruning, predecessor lists).

    Examples
    --------
    >>> from finite_empc import block_sizes
    >>> with block_sizes(rows=1, sort=2):
    ...     pass
    """
    from ._args import check_horizon

    old = dict(_SIZES)
    try:
        if rows is not None:
            _SIZES["rows"] = check_horizon(rows, "rows")
        if sort is not None:
            _SIZES["sort"] = check_horizon(sort, "sort")
        yield dict(_SIZES)
    finally:
        _SIZES.update(old)


def segment_min(ptr: np.ndarray, cand: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``out[i] = min cand[ptr[i]:ptr[i+1]]`` for the non-empty segments (the others are left as they are)."""
    nonempty = np.flatnonzero(ptr[1:] > ptr[:-1])
    if len(nonempty):
        out[nonempty] = np.minimum.reduceat(cand, ptr[nonempty])
    return out


def row_min(indptr: np.ndarray, cand: np.ndarray, fill=math.inf) -> np.ndarray:
    """Least value per row of a per-transition array (axis 0); ``fill`` (default ``inf``) for empty rows.

    ``cand`` may have further axes (one minimum per row and column) and any
    dtype (float64, object, integer).
    """
    out = np.empty((len(indptr) - 1,) + cand.shape[1:], dtype=cand.dtype)
    out[...] = fill
    return segment_min(indptr, cand, out)


def row_blocks(indptr: np.ndarray, block: int | None = None) -> np.ndarray:
    """Row cuts ``0 = r_0 < ... < r_m = n``; rows ``r_j:r_{j+1}`` hold about ``block`` transitions (rows never split)."""
    block = _SIZES["rows"] if block is None else block
    n = len(indptr) - 1
    inner = np.searchsorted(indptr, np.arange(block, indptr[-1], block), side="right") - 1
    return np.unique(np.concatenate(([0], inner, [n])))


def segments(indptr: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """CSR positions of all transitions of ``rows`` (concatenated, in row order)."""
    rows = np.asarray(rows, dtype=np.intp)
    starts = indptr[rows]
    lens = indptr[rows + 1] - starts
    total = int(lens.sum())
    if total == 0:
        return np.empty(0, dtype=np.intp)
    offs = np.cumsum(lens) - lens
    return np.repeat(starts - offs, lens) + np.arange(total, dtype=np.intp)


def first_per_row(mask: np.ndarray, indptr: np.ndarray) -> np.ndarray:
    """Per row, the first position where ``mask`` holds (``-1`` if none)."""
    pos = np.flatnonzero(mask)
    n = len(indptr) - 1
    out = np.full(n, -1, dtype=np.intp)
    if len(pos) == 0:
        return out
    j = np.searchsorted(pos, indptr[:-1])
    ok = j < len(pos)
    ok[ok] = pos[j[ok]] < indptr[1:][ok]
    out[ok] = pos[j[ok]]
    return out


def row_pointer(rows: np.ndarray, n: int) -> np.ndarray:
    """CSR row pointer of a sorted (or any) list of row indices: ``ptr[i+1] - ptr[i]`` = count of ``i``."""
    out = np.zeros(n + 1, dtype=np.intp)
    np.cumsum(np.bincount(rows, minlength=n), out=out[1:])
    return out


def reachable(system, start: int) -> np.ndarray:
    """Bool per state: reachable from state index ``start`` (frontier BFS, vectorised)."""
    seen = np.zeros(system.n_states, dtype=bool)
    seen[start] = True
    frontier = np.array([start], dtype=np.intp)
    while len(frontier):
        nxt = np.unique(system.heads[segments(system.indptr, frontier)])
        frontier = nxt[~seen[nxt]]
        seen[frontier] = True
    return seen


def index_dtype(n: int):
    return np.int32 if n < 2**31 - 1 else np.intp


def predecessors(n: int, src: np.ndarray, dst: np.ndarray, keep=None):
    """Predecessor lists of the edges ``src -> dst`` (where ``keep``): ``(ptr, s_by_d)``.

    ``s_by_d[ptr[y]:ptr[y+1]]`` are the sources of the edges into ``y`` in edge
    order. A counting sort done in blocks of ``block_sizes()['sort']`` edges, so no
    edge-sized int64 array (an ``argsort`` of all edges) is ever allocated;
    ``s_by_d`` keeps the dtype of ``src`` (int32 for the systems' arrays).
    """
    E = len(src)
    sb = _SIZES["sort"]
    cnt = np.zeros(n, dtype=np.intp)
    for lo in range(0, E, sb):
        d = dst[lo:lo + sb]
        if keep is not None:
            d = d[keep[lo:lo + sb]]
        cnt += np.bincount(d, minlength=n)
    ptr = np.zeros(n + 1, dtype=np.intp)
    np.cumsum(cnt, out=ptr[1:])
    out = np.empty(int(ptr[-1]), dtype=src.dtype)
    fill = ptr[:-1].copy()
    for lo in range(0, E, sb):
        d, s = dst[lo:lo + sb], src[lo:lo + sb]
        if keep is not None:
            k = keep[lo:lo + sb]
            d, s = d[k], s[k]
        if not len(d):
            continue
        o = np.argsort(d, kind="stable")
        ds = d[o]
        uq, first, counts = np.unique(ds, return_index=True, return_counts=True)
        rank = np.arange(len(ds)) - np.repeat(first, counts)
        out[fill[ds] + rank] = s[o]
        fill[uq] += counts
    return ptr, out


def prune(n: int, src: np.ndarray, dst: np.ndarray, alive: np.ndarray):
    """States of ``alive`` with an infinite walk along edges ``src -> dst`` inside ``alive``.

    Returns ``(alive, rounds)``: the surviving mask and, per pruned state, the
    round in which it was removed (its successors were all removed in earlier
    rounds or survive); ``-1`` for survivors and states never alive.
    Work ``O(E)`` in total plus a few numpy calls per round. Memory: one
    edge-sized bool mask (none if every state is alive); the edge arrays are
    never copied, and the predecessor lists (:func:`_pred_csr`) are only built
    when some state must be pruned.
    """
    alive = alive.copy()
    rounds = np.full(n, -1, dtype=np.intp)
    sb = _SIZES["sort"]
    keep = None if alive.all() else alive[src] & alive[dst]
    cnt = np.zeros(n, dtype=np.intp)
    for lo in range(0, len(src), sb):
        s = src[lo:lo + sb]
        cnt += np.bincount(s if keep is None else s[keep[lo:lo + sb]], minlength=n)
    dead = np.flatnonzero(alive & (cnt == 0))
    if len(dead) == 0:
        return alive, rounds
    ptr, s_by_d = predecessors(n, src, dst, keep)
    r = 0
    while len(dead):
        alive[dead] = False
        rounds[dead] = r
        preds = s_by_d[segments(ptr, dead)]
        np.subtract.at(cnt, preds, 1)
        u = np.unique(preds)
        dead = u[alive[u] & (cnt[u] == 0)]
        r += 1
    return alive, rounds




def steps_to(n: int, src: np.ndarray, dst: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Least number of steps along edges ``src -> dst`` from each state to ``targets`` (``-1``: unreachable).

    A backward breadth-first search, vectorised over frontiers, on the
    predecessor lists (:func:`predecessors`): ``O(E)`` work in total.
    """
    dist = np.full(n, -1, dtype=np.int64)
    frontier = np.unique(np.asarray(targets, dtype=np.intp))
    dist[frontier] = 0
    if not len(frontier):
        return dist
    ptr, s_by_d = predecessors(n, src, dst)
    k = 0
    while len(frontier):
        k += 1
        preds = np.unique(s_by_d[segments(ptr, frontier)])
        frontier = preds[dist[preds] < 0]
        dist[frontier] = k
    return dist


def rotated(costs: np.ndarray, tails: np.ndarray, heads: np.ndarray, l_star, lam: np.ndarray) -> np.ndarray:
    """``l - l* + lambda(x) - lambda(f(x, u))`` per transition (eq. (rot_cost)), the formula's one home.

    The rotated cost of the paper and the reduced cost of a minimum-mean-cycle
    certificate are the same expression. ``costs``, ``tails``, ``heads`` may be
    slices of the CSR arrays (a block, or selected positions); ``lam`` is the
    storage per state index, of the costs' dtype.
    """
    return costs - l_star + lam.take(tails) - lam.take(heads)
