"""The cut rows of one node of the certified global solver, as arrays (private).

A node of :mod:`finite_empc.continuous._bnb` relaxes each cubic term
``z_t >= x_j(k_t)^3`` on its interval ``[lo_t, hi_t]`` by cuts ``z_t >= a +
b x_j(k_t)`` (:mod:`finite_empc.continuous._envelope`): the envelope's
secant and tangents of its own interval, the tangents of its parent that are
still valid on it, and tangents at the LP point added in cutting-plane
rounds. :class:`CutSet` holds them as arrays over all terms at once (term,
kind, defining points, insertion rank), so that building a node's rows, their
float coefficients and the tangents of a round are numpy passes over the
node's terms instead of Python loops per cut.

The rows, per term (ascending): its own cuts (the secant, then tangents at
``t0``, the midpoint of ``[t0, hi]`` and ``hi``, ascending), then the
parent's tangents that are valid on it, in the parent's order, then those of
the rounds; a tangent already present is not repeated
(``tests/continuous/test_cuts.py`` compares them, row for row, with a scalar
reference: the code the search used before). Only the rows a leaf's duals use leave this
module, as the tuples the certificate stores (:meth:`CutSet.used`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["CutSet", "TANGENT", "SECANT"]

TANGENT, SECANT = 0, 1
#: Tangent points per own interval.
TANGENTS = 3


def _left(lo: np.ndarray) -> np.ndarray:
    """Where the secants of ``[lo, hi]`` start: ``lo``, or the float just below it where ``-lo/2`` is not a float
    (a subnormal ``lo`` with an odd last bit), so that ``-p/2`` is exact and the cuts stay provable."""
    return np.where((lo >= 0) | (-2 * (-lo / 2) == lo), lo, np.nextafter(lo, -np.inf))


def convex_start(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The start ``t0`` of the convex part of the envelope on ``[lo, hi]`` (``-lo/2``, or ``lo`` if ``lo >= 0``),
    NaN where the envelope is one secant (or the interval is a point)."""
    left = _left(lo)
    t0 = np.where(lo >= 0, lo, -left / 2)
    return np.where((hi > lo) & (t0 < hi), t0, np.nan)


class CutSet:
    """Cut rows over the terms ``0..T-1``: arrays ``term``, ``kind`` (TANGENT/SECANT), ``p``, ``q`` (a tangent's
    point is ``p``, ``q`` NaN; a secant runs from ``p`` to ``q``), ``rank`` (order within a term), sorted by
    ``(term, rank)``: the LP's row order."""

    __slots__ = ("term", "kind", "p", "q", "rank", "lo", "hi", "t0")

    def __init__(self, term, kind, p, q, rank, lo, hi, t0):
        order = np.lexsort((rank, term))
        self.term, self.kind, self.p, self.q, self.rank = (np.asarray(a)[order] for a in (term, kind, p, q, rank))
        self.lo, self.hi, self.t0 = lo, hi, t0

    def __len__(self) -> int:
        return len(self.term)

    @classmethod
    def for_node(cls, lo: np.ndarray, hi: np.ndarray, parent: "CutSet | None" = None) -> "CutSet":
        """The node's own envelope cuts on ``[lo, hi]`` and the parent's tangents valid there (see the module)."""
        lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        terms = np.arange(len(lo))
        valid = hi > lo
        left, t0 = _left(lo), convex_start(lo, hi)
        conv = ~np.isnan(t0)
        single = valid & ~conv                      # one secant from left to hi
        sec = conv & (lo < 0)                       # the secant from left to t0, then tangents
        mid = (hi - t0) / 2 + t0                    # np.linspace(t0, hi, 3)[1]
        pts = np.sort(np.column_stack([t0, mid, hi]), axis=1) + 0.0
        keep = np.column_stack([conv, conv & (pts[:, 1] != pts[:, 0]), conv & (pts[:, 2] != pts[:, 1])])
        tt, slot = np.nonzero(keep)
        parts = [(terms[single], SECANT, left[single], hi[single], np.zeros(single.sum())),
                 (terms[sec], SECANT, left[sec], t0[sec], np.zeros(sec.sum())),
                 (tt, TANGENT, pts[tt, slot], np.full(len(tt), np.nan), 1.0 + slot)]
        if parent is not None and len(parent):
            tang = parent.kind == TANGENT
            pt, pp = parent.term[tang], parent.p[tang]
            ok = conv[pt] & (t0[pt] <= pp) & (pp <= hi[pt])
            pt, pp = pt[ok], pp[ok]
            parts.append((pt, TANGENT, pp, np.full(len(pt), np.nan), TANGENTS + 1.0 + np.arange(len(pt))))
        term = np.concatenate([a[0] for a in parts]).astype(np.intp)
        kind = np.concatenate([np.full(len(a[0]), a[1], dtype=np.int8) for a in parts])
        p = np.concatenate([a[2] for a in parts]).astype(float)
        q = np.concatenate([a[3] for a in parts]).astype(float)
        rank = np.concatenate([a[4] for a in parts]).astype(float)
        # a tangent that is already present (same term and point) is dropped; the first occurrence stays
        first = _first_occurrences(term, kind, p, rank)
        return cls(term[first], kind[first], p[first], q[first], rank[first], lo, hi, t0)

    def add_tangents(self, points: np.ndarray, want: np.ndarray):
        """Add the tangent at ``points[t]`` for each term with ``want[t]`` where it is valid and new (one cutting-plane
        round, appended after the term's cuts). Returns None if none was added, else the new position of each row
        (the rows before the call, then the added ones in term order)."""
        points = np.asarray(points, dtype=float) + 0.0
        t = np.flatnonzero(want & ~np.isnan(self.t0))
        t = t[(self.t0[t] <= points[t]) & (points[t] <= self.hi[t])]
        if not len(t):
            return None
        present = np.zeros(len(points), dtype=bool)
        present[self.term[(self.kind == TANGENT) & (self.p == points[self.term])]] = True
        t = t[~present[t]]
        if not len(t):
            return None
        top = self.rank.max() + 1.0
        term = np.r_[self.term, t]
        order = np.lexsort((np.r_[self.rank, top + np.arange(len(t))], term))
        self.term = term[order]
        self.kind = np.r_[self.kind, np.full(len(t), TANGENT, dtype=np.int8)][order]
        self.p = np.r_[self.p, points[t]][order]
        self.q = np.r_[self.q, np.full(len(t), np.nan)][order]
        self.rank = np.r_[self.rank, top + np.arange(len(t))][order]
        inv = np.empty(len(order), dtype=np.intp)
        inv[order] = np.arange(len(order))
        return inv

    def coefficients(self) -> tuple:
        """``(a, b)`` of the rows ``z >= a + b x`` in floats (``_envelope.exact_cut``'s formulas)."""
        tang = self.kind == TANGENT
        p, q = self.p, np.where(tang, 0.0, self.q)
        b_sec = q * q + p * q + p * p
        cube = np.float_power(p, 3)  # C pow, as Python's float ** 3 (numpy's ** 3 differs in the last bit)
        a = np.where(tang, -2.0 * cube, cube - b_sec * p)
        b = np.where(tang, 3.0 * p * p, b_sec)
        return a, b

    def key_array(self) -> np.ndarray:
        """One key per row, ``(term, kind, p, q)`` (``q = 0`` for a tangent) as a 32-byte record: equal bytes,
        equal rows (``.tolist()`` gives hashable ``bytes``)."""
        q = np.where(self.kind == TANGENT, 0.0, self.q)
        K = np.ascontiguousarray(np.column_stack([self.term.astype(float), self.kind.astype(float), self.p, q]))
        return K.view(np.dtype((np.void, 32))).ravel()

    def used(self, rows: np.ndarray, ks: np.ndarray) -> dict:
        """``{k: [cut, ...]}`` of the given rows (in row order) as the certificate's tuples; ``ks[t]`` is the stage
        of term ``t``."""
        out = {}
        for r in np.asarray(rows, dtype=np.intp).tolist():
            k = int(ks[self.term[r]])
            cut = ("tangent", float(self.p[r])) if self.kind[r] == TANGENT else (
                "secant", float(self.p[r]), float(self.q[r]))
            out.setdefault(k, []).append(cut)
        return out


def _first_occurrences(term, kind, p, rank) -> np.ndarray:
    """Indices of the rows to keep: all secants, and per ``(term, p)`` the tangent of least rank."""
    idx = np.arange(len(term))
    tang = np.flatnonzero(kind == TANGENT)
    if not len(tang):
        return idx
    o = tang[np.lexsort((rank[tang], p[tang], term[tang]))]
    new = np.r_[True, (term[o][1:] != term[o][:-1]) | (p[o][1:] != p[o][:-1])]
    keep = np.ones(len(term), dtype=bool)
    keep[o[~new]] = False
    return idx[keep]
