"""The search of :func:`~finite_empc.orbits._closed_walks.least_closed_walks` (private).

:class:`_Search` runs blocks of start states, each a sparse (min,+) DP over
walk lengths with pruning; :func:`_hub_bounds` seeds the best walks per length
from the closed walks through a few hub states; :func:`_search_all` runs every
start. The method, its exactness and its cost are described in the module
docstring of :mod:`finite_empc.orbits._closed_walks`.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ._walk_bounds import (
    BIG,
    CHUNK,
    _chunks,
    _Cuts,
    _finite,
    _full,
    _landmark_lb,
    _lb_ok,
    _le,
    _Local,
    _max,
    _representatives,
)

INF = math.inf
_EPS = float(np.finfo(float).eps)

#: A block of ``b`` start states keeps ``b * n`` scratch cells per array.
BLOCK_CELLS = 1 << 22
#: At most this many start states per block.
MAX_BLOCK = 8


class _Search:
    """Blocks of start states, each a sparse (min,+) DP over walk lengths with pruning (see the module docstring)."""

    def __init__(self, g: _Local, P: int, cuts: _Cuts, db, df, q: int):
        self.g, self.P, self.cuts, self.db, self.df, self.q = g, P, cuts, db, df, q
        self.U = _full(P + 1, INF, g.dtype)             # reduced cost of the best closed walk found, per length
        self.best = _full(P + 1, INF, g.dtype)          # per length: least raw total found ...
        self.best_start = np.full(P + 1, -1, dtype=np.intp)  # ... and the lowest (local) start attaining it
        self.work = {"candidates": 0, "entries": 0, "bound_pairs": 0, "starts": 0, "blocks": 0}
        a = g.arith
        if g.exact:
            self.margin = 0
        else:
            dmax = 0.0
            for d in (db, df):
                fin = d[d < BIG / 2]
                if len(fin):
                    dmax = max(dmax, float(np.abs(fin).max()))
            lam = float(np.abs(g.lam).max()) if g.N else 0.0
            negs = max([g.neg] + [float(x) for x in cuts.neg])
            dmu = max([float(np.abs(d).max()) if len(d) else 0.0 for d in cuts.delta])
            # round-off of the per-cut costs r_c along lifted shortest paths (at most q N transitions)
            self.margin = (64 * _EPS * (P * (g.scale + abs(float(g.lstar))) + 4 * lam + 4 * dmax)
                           + 8 * _EPS * q * g.N * (g.scale + abs(float(g.lstar)) + 2 * lam + 2 * dmu)
                           + (P + q * g.N + 2) * negs * 2)
        self.atol, self.rtol = (0.0, 0.0) if g.exact else (a.atol, a.rtol)
        p = np.arange(1, P + 1)
        self._p_by_residue = p[np.argsort(p % q, kind="stable")]
        res = self._p_by_residue % q
        self._residue_starts = np.flatnonzero(np.r_[True, res[1:] != res[:-1]])
        self._residue_of_group = res[self._residue_starts]
        # start-level residue bounds of the closed walks through each state
        S = np.arange(g.N)
        cut_of = cuts.index_of(S)
        # per state: its cut's bound and (cut 0 is the whole considered part, mu = 0, delta = 0) the bound with
        # the optimal orbit's landmark
        self.lb_self, self.lb_self0 = (np.empty((g.N, q), dtype=g.dtype) if not g.exact
                                       else _full((g.N, q), 0, object) for _ in range(2))
        for lo in range(0, g.N, 1 << 14):
            hi = min(g.N, lo + (1 << 14))
            self.lb_self[lo:hi] = _landmark_lb(db, df, S[lo:hi], S[lo:hi], q, g.dtype, which=cut_of[lo:hi])
            self.lb_self0[lo:hi] = _landmark_lb(db[:1], df[:1], S[lo:hi], S[lo:hi], q, g.dtype)
        self.work["bound_pairs"] += 2 * g.N

    # ------------------------------------------------------------------
    def uplus(self, U=None):
        """``U_p`` plus the float slack (ties within the tie tolerance, chains of ties, round-off)."""
        U = self.U if U is None else U
        if self.g.exact:
            return U
        p = np.arange(self.P + 1)
        raw = np.where(np.isfinite(U), U + p * float(self.g.lstar), 0.0)
        tie = self.atol + self.rtol * np.abs(raw)
        return U + (self.P + 3) * tie + self.margin

    def offer(self, p: int, value_reduced):
        self.U[p] = min(self.U[p], value_reduced)

    def _record(self, k: int, vals: np.ndarray, starts: np.ndarray):
        """Closed walks of length ``k`` found (raw totals ``vals`` from the local ``starts``): keep the least total,
        the lowest start among equal ones (exact comparisons of the computed totals, both modes)."""
        i = min(range(len(vals)), key=lambda j: (vals[j], int(starts[j])))
        val, st = vals[i], int(starts[i])
        if val < self.best[k] or (val == self.best[k] and st < self.best_start[k]):
            self.best[k], self.best_start[k] = val, st
        self.offer(k, val - k * self.g.lstar)

    def start_bounds(self, S: np.ndarray) -> np.ndarray:
        """``(len(S), P + 1)`` lower bounds on the reduced cost of a closed walk of length ``p`` with lowest state ``s``."""
        g, q, P = self.g, self.q, self.P
        ci = self.cuts.index_of(S)
        p = np.arange(P + 1)
        lb = self.lb_self[S][:, p % q]
        lb0 = self.lb_self0[S][:, p % q]
        mu = [self.cuts.mu[i] for i in ci.tolist()]
        out = np.empty((len(S), P + 1), dtype=g.dtype) if not g.exact else _full((len(S), P + 1), 0, object)
        for i, m in enumerate(mu):
            if m == INF or self.cuts.dead[ci[i]][S[i]]:
                out[i] = INF                           # no cycle through S[i] among the states >= its cut
                continue
            cut = p * m if not g.exact else np.array([k * m for k in range(P + 1)], dtype=object)
            out[i] = _max(lb0[i], cut + lb[i])         # residue part (in G_c, costs r_c) plus cut part
        out[:, 0] = INF
        return out

    # ------------------------------------------------------------------
    def run(self, S: np.ndarray, thresholds=None, store: bool = False):
        """Run the DP from the start states ``S`` (ascending local indices) together.

        ``thresholds``: optional ``(P + 1,)`` reduced bounds replacing the
        running ``U`` (for tracing a walk); ``store``: keep the frontier of
        every step (single start only). Returns the stored frontiers.
        """
        g, q, P, cuts = self.g, self.q, self.P, self.cuts
        N, dtype, exact = g.N, g.dtype, g.exact
        b = len(S)
        S = np.asarray(S, dtype=np.intp)
        LBst = self.start_bounds(S)
        fixed = thresholds is not None

        def active():
            up = self.uplus(thresholds if fixed else None)
            return _lb_ok(LBst) & _le(LBst, up[None, :]), up

        act, up = active()
        has = act.any(axis=1)
        if not has.any():
            return []
        S = S[has]
        LBst = LBst[has]
        act = act[has]
        b = len(S)
        self.work["starts"] += b
        self.work["blocks"] += 1
        ci = cuts.index_of(S)
        mu_b = [cuts.mu[i] for i in ci.tolist()]
        mu_arr = np.array(mu_b, dtype=dtype)
        pmax = np.array([int(np.flatnonzero(a).max()) for a in act], dtype=np.intp)
        lamS = g.lam[S]
        # per (start, state) caches
        cells = b * N
        LBc = np.zeros((q, cells), dtype=dtype) if not exact else _full((q, cells), 0, object)
        LB0 = np.zeros((q, cells), dtype=dtype) if not exact else _full((q, cells), 0, object)
        have = np.zeros(cells, dtype=bool)
        buf = _full(cells, INF, dtype)
        scratch = np.empty(cells, dtype=np.int64)
        delta_s = np.array([cuts.delta[c][s] for c, s in zip(ci.tolist(), S.tolist())], dtype=dtype)
        # entries: (sid, v, raw prefix cost)
        sid = np.arange(b, dtype=np.intp)
        v = S.copy()
        F = _full(b, 0, dtype) if exact else np.zeros(b)
        stored = [(v.copy(), F.copy())] if store else []
        k = 0
        while len(v) and k < int(pmax.max()):
            # expand the out-transitions of the frontier, staying at states >= the start
            sid, v, F = self._expand(S, sid, v, F, buf, scratch)
            k += 1
            if not len(v):
                break
            self.work["entries"] += len(v)
            if store:
                stored.append((v.copy(), F.copy()))
            # closed walks of length k
            if k <= P:
                cl = np.flatnonzero(v == S[sid])
                if len(cl):
                    vals = F[cl]
                    if not fixed:
                        self._record(k, vals, S[sid[cl]])
            if not fixed:
                act, up = active()
            # prune: the walk must still be able to close for some length p > k within U_p
            still = pmax[sid] > k
            if not still.all():
                sid, v, F = sid[still], v[still], F[still]
            if not len(v):
                break
            A1, A2 = self._tables(k, act, up, mu_arr)          # (q, b) each
            cid = ci[sid]
            dead = cuts.dead2[cid, v]
            R = F - k * g.lstar + lamS[sid] - g.lam[v]
            RD = R + (cuts.delta2[cid, v] - delta_s[sid])
            a1, a2 = A1[:, sid], A2[:, sid]                      # (q, K): residue-major, fast reductions
            # cheap test first (the landmark bound is >= 0): some residue must allow both
            pre = ~dead & (_le(R[None, :], a1) & _le(RD[None, :], a2)).any(axis=0)
            if not pre.all():
                sid, v, F, R, RD = sid[pre], v[pre], F[pre], R[pre], RD[pre]
                a1, a2 = a1[:, pre], a2[:, pre]
            flat = sid.astype(np.int64) * N + v
            need = np.flatnonzero(~have[flat])
            if len(need):
                self.work["bound_pairs"] += len(need)
                for lo2 in range(0, len(need), 1 << 15):
                    nn = need[lo2:lo2 + (1 << 15)]
                    LBc[:, flat[nn]] = _landmark_lb(self.db, self.df, S[sid[nn]], v[nn], q, dtype,
                                                    which=ci[sid[nn]]).T
                    LB0[:, flat[nn]] = _landmark_lb(self.db[:1], self.df[:1], S[sid[nn]], v[nn], q, dtype).T
                have[flat[need]] = True
            lbv, lb0 = LBc[:, flat], LB0[:, flat]
            keep = (_lb_ok(lbv) & _le(RD[None, :] + lbv, a2) & _lb_ok(lb0) & _le(R[None, :] + lb0, a1)).any(axis=0)
            sid, v, F = sid[keep], v[keep], F[keep]
        return stored

    def _expand(self, S, sid, v, F, buf, scratch):
        """One DP step for the entries ``(sid, v, F)`` (sorted by ``(sid, v)``): the new entries, sorted.

        The frontier's out-transitions (staying at states ``>=`` the start, and
        ``r <= T`` in a threshold round) are scattered with ``minimum.at`` into
        ``buf`` (one cell per start and state), in chunks of :data:`CHUNK`.
        """
        g = self.g
        N = g.N
        starts = g.ptr[v]
        lens = g.ptr[v + 1] - starts
        total = int(lens.sum())
        self.work["candidates"] += total
        if not total:
            return sid[:0], v[:0], F[:0]
        base = sid.astype(np.int64) * N
        keys = []
        for a0, a1 in _chunks(lens, CHUNK):
            ln = lens[a0:a1]
            n = int(ln.sum())
            offs = np.cumsum(ln) - ln
            e = np.repeat(starts[a0:a1] - offs, ln) + np.arange(n, dtype=np.intp)
            key = np.repeat(base[a0:a1], ln) + g.heads[e]
            val = np.repeat(F[a0:a1], ln) + g.costs[e]
            np.minimum.at(buf, key, val)
            keys.append(key)
        n = sum(len(x) for x in keys)
        if not n:
            return sid[:0], v[:0], F[:0]
        if n * 4 >= len(buf):
            key = np.flatnonzero(_finite(buf)) if g.exact else np.flatnonzero(buf < INF)
        else:
            key = np.concatenate(keys) if len(keys) > 1 else keys[0]
            key = key[_representatives(key, scratch)]
            key.sort()
        Fn = buf[key]
        buf[key] = INF
        sid, v = np.divmod(key, N)
        sid, v = sid.astype(np.intp), v.astype(np.intp)
        ok = v >= S[sid]                  # walks whose lowest state is the start: states >= it only
        if not ok.all():
            sid, v, Fn = sid[ok], v[ok], Fn[ok]
        return sid, v, Fn

    def _tables(self, k, act, up, mu_arr):
        """Per start and residue ``c``: the largest ``U_p + slack`` (``A1``) and ``U_p + slack - (p - k) mu`` (``A2``)
        over the lengths ``p > k`` still active with ``p - k = c (mod q)`` (``-inf`` if none)."""
        q = self.q
        b = act.shape[0]
        p = self._p_by_residue                       # lengths 1..P sorted by p mod q
        col = np.asarray(act[:, p], dtype=bool) & (p > k)[None, :]
        if self.g.dtype == object:
            val = np.where(col, up[p][None, :], -INF).astype(object)
            rem = np.array([x - k for x in p.tolist()], dtype=object)
            val2 = val - rem[None, :] * mu_arr[:, None]
        else:
            val = np.where(col, up[p][None, :], -INF)
            with np.errstate(invalid="ignore"):
                val2 = val - (p - k)[None, :] * mu_arr[:, None]
            val2[np.isnan(val2)] = -INF
        A1 = _full((b, q), -INF, val.dtype)
        A2 = _full((b, q), -INF, val.dtype)
        r1 = np.maximum.reduceat(val, self._residue_starts, axis=1)
        r2 = np.maximum.reduceat(val2, self._residue_starts, axis=1)
        cls = (self._residue_of_group - k) % q
        A1[:, cls] = r1
        A2[:, cls] = r2
        return np.ascontiguousarray(A1.T), np.ascontiguousarray(A2.T)

    # ------------------------------------------------------------------

    def trace(self, s: int, ps, totals):
        """Walks for the lengths ``ps`` from start ``s``: the current implementation's rule (last transition
        first: among the transitions into the current state whose candidate value ties with the least one, the
        first listed), on the DP restricted to the walks that can still tie. Returns ``{p: [local edges]}``."""
        g, P = self.g, self.P
        th = _full(P + 1, -INF, g.dtype)
        for p in ps:
            th[p] = totals[p] - p * g.lstar
        try:
            return self._trace(s, ps, self.run(np.array([s]), thresholds=th, store=True))
        except (IndexError, ValueError):  # never expected: then without pruning (the old DP's cost)
            th[list(ps)] = INF
            return self._trace(s, ps, self.run(np.array([s]), thresholds=th, store=True))

    def _trace(self, s, ps, frontiers):
        g = self.g
        arith = g.arith
        out = {}
        for p in ps:
            v, walk = s, []
            for k in range(p, 0, -1):
                vk, Fk = frontiers[k]
                best = Fk[np.searchsorted(vk, v)]
                u, Fu = frontiers[k - 1]
                ein = g.redge[g.rptr[v]:g.rptr[v + 1]]        # transitions into v, by CSR position
                tl = g.tails[ein]
                j = np.minimum(np.searchsorted(u, tl), max(len(u) - 1, 0))
                ok = (u[j] == tl) if len(u) else np.zeros(len(tl), dtype=bool)
                ein, j = ein[ok], j[ok]
                cand = Fu[j] + g.costs[ein]
                tied = np.asarray(arith.is_tied(cand, np.broadcast_to(np.asarray([best], dtype=g.dtype), cand.shape)),
                                  dtype=bool)
                e0 = int(ein[tied][0])
                walk.append(e0)
                v = int(g.tails[e0])
            walk.reverse()
            out[p] = walk
        return out



def _hub_bounds(search: _Search, hubs):
    """Upper bounds from the closed walks through a few hub states (dense single-column DPs, ``P`` steps each)."""
    g, P = search.g, search.P
    if not hubs or not g.M:
        return 0
    src = g.tails[g.redge]
    cst = g.costs[g.redge]
    heads_with = np.flatnonzero(np.diff(g.rptr) > 0)
    seg = g.rptr[heads_with]
    work = 0
    for h in hubs:
        D = _full(g.N, INF, g.dtype)
        D[h] = 0
        for k in range(1, P + 1):
            Dn = _full(g.N, INF, g.dtype)
            Dn[heads_with] = np.minimum.reduceat(D[src] + cst, seg)
            D = Dn
            work += g.M
            if D[h] != INF:
                search.offer(k, D[h] - k * g.lstar)
    return work


def _search_all(search: _Search, candidates: np.ndarray, progress=None):
    """Every start state: first, per length, one with the least start-level bound (they find good walks early,
    which tightens ``U``), then all others in index order, in blocks of consecutive states."""
    g, P = search.g, search.P
    cand = np.asarray(candidates, dtype=np.intp)
    if not len(cand):
        return
    LB = search.start_bounds(cand)
    seeds = set()
    for p in range(1, P + 1):
        col = LB[:, p]
        fin = np.flatnonzero(_lb_ok(col))
        if len(fin):
            vals = col[fin]
            i = int(np.argmin(vals)) if not g.exact else min(range(len(fin)), key=lambda r: vals[r])
            seeds.add(int(cand[fin[i]]))
    del LB
    b = max(1, min(MAX_BLOCK, BLOCK_CELLS // max(g.N, 1)))
    for s in sorted(seeds):
        search.run(np.array([s]))
    rest = np.setdiff1d(cand, np.array(sorted(seeds), dtype=np.intp))
    t0 = time.perf_counter()
    last = t0
    for lo in range(0, len(rest), b):
        search.run(rest[lo:lo + b])
        if progress is not None and time.perf_counter() - last > 10:
            last = time.perf_counter()
            progress(f"search: {min(lo + b, len(rest))}/{len(rest)} start states, {last - t0:.0f} s, "
                     f"{search.work['candidates'] / max(search.g.M, 1):.0f} x M transitions expanded")
