"""Lower bounds for :mod:`finite_empc.orbits._closed_walks` (private): residue landmarks and cuts.

Every bound is on the *reduced* cost ``R = sum r`` of a walk, with the
reduced costs ``r = l - l* + lambda(x) - lambda(f(x, u)) >= 0`` of the
certificate of :func:`~finite_empc.orbits.optimal_orbit` (eq. (rot_cost),
Definition 'Optimal periodic orbit'); see the module docstring of
:mod:`finite_empc.orbits._closed_walks` for how the search uses them.

* *Residues*: on the lifted graph ``G x Z_q`` (``q``: the optimal orbit's
  period, or its largest divisor ``<= MAX_RESIDUES``) exact distances to and
  from a landmark (label-correcting searches) bound a walk of length
  ``= c (mod q)`` from ``v`` to ``s`` by the triangle inequality
  (:func:`_landmark_lb`);
* *Cuts*: the subsystem of the states ``>= c`` has its own ``l*_c >= l*``, so
  a closed walk of length ``p`` there costs ``>= p (l*_c - l*)`` (:class:`_Cuts`);
* *Cut landmarks*: per cut, the residue landmark bound on ``G_c x Z_q`` with
  the cut's own reduced costs ``r_c >= 0`` (:func:`_cut_landmarks`), so that
  the cut part and the residue part *add*: a closed walk of length ``p`` with
  lowest state ``s >= c`` costs ``>= p (l*_c - l*) + LB_c(s -> s, p mod q)``.
  Near the optimal orbit ``l*_c - l*`` is tiny and the whole system's
  landmark (cut 0) is the stronger one; further out the cut's is. The search
  uses both.

All helpers work on float64 and on object arrays of int/Fraction alike.
"""

from __future__ import annotations

import math

import numpy as np

from .._csr import rotated
from ..system import FiniteSystem
from .orbit import optimal_orbit

INF = math.inf

#: Candidate transitions expanded per vectorised chunk (bounds the temporaries).
CHUNK = 1 << 19
#: Residues are taken modulo the period of the optimal orbit, or of its largest divisor <= this.
MAX_RESIDUES = 12
#: Consecutive cuts are at least this factor apart (in local state index).
CUT_GROWTH = 1.5
#: At most this many cuts (each costs one ``optimal_orbit`` on a subsystem).
MAX_CUTS = 24
#: Label-correcting searches relax, per round, the active nodes within this many median transition costs of
#: the least active label (the others wait; 0: all at once).
WIDTH = 0.5
#: Float mode: infinite landmark distances are stored as this (so that ``BIG - BIG = 0`` carries no information).
BIG = 1e300


def _full(n, value, dtype):
    out = np.empty(n, dtype=dtype)
    out[...] = value
    return out


def _finite(a: np.ndarray) -> np.ndarray:
    if a.dtype == object:
        return np.fromiter((not (isinstance(x, float) and math.isinf(x)) for x in a.ravel()), dtype=bool,
                           count=a.size).reshape(a.shape)
    return np.isfinite(a)


def _le(a, b) -> np.ndarray:
    return np.asarray(a <= b, dtype=bool)


def _segments(ptr: np.ndarray, rows: np.ndarray):
    """CSR positions of all entries of ``rows`` (concatenated in row order) and the row lengths."""
    rows = np.asarray(rows, dtype=np.intp)
    starts = ptr[rows]
    lens = ptr[rows + 1] - starts
    total = int(lens.sum())
    if total == 0:
        return np.empty(0, dtype=np.intp), lens
    offs = np.cumsum(lens) - lens
    return np.repeat(starts - offs, lens) + np.arange(total, dtype=np.intp), lens


def _chunks(lens: np.ndarray, limit: int):
    """Split consecutive rows into chunks of at most ``limit`` entries (a row is never split)."""
    if len(lens) == 0:
        return []
    cum = np.cumsum(lens)
    out, lo, base = [], 0, 0
    while lo < len(lens):
        hi = int(np.searchsorted(cum, base + limit, side="right"))
        hi = max(hi, lo + 1)
        out.append((lo, hi))
        base = int(cum[hi - 1])
        lo = hi
    return out


def _representatives(key: np.ndarray, scratch: np.ndarray) -> np.ndarray:
    """Indices of one occurrence of each distinct value of ``key`` (``scratch``: int array, size > max key)."""
    idx = np.arange(len(key), dtype=np.int64)
    scratch[key] = idx
    return np.flatnonzero(scratch[key] == idx)


def _diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a - b`` for distance tables: ``inf - finite = inf``, ``finite - inf = -inf``, ``inf - inf = -inf``."""
    if a.dtype != object:
        with np.errstate(invalid="ignore"):
            d = a - b
        d[np.isnan(d)] = -INF
        return d
    af, bf = _finite(a), _finite(b)
    d = _full(a.shape, -INF, object)
    both = af & bf
    d[both] = a[both] - b[both]
    d[~af & bf] = INF
    return d


def _lb_ok(lb: np.ndarray) -> np.ndarray:
    """Lower bounds that do not mean "no such walk" (float: below ``BIG / 2``; exact: finite)."""
    return np.asarray(lb < BIG / 2, dtype=bool) if lb.dtype != object else _finite(lb)


def _max(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.maximum(a, b) if a.dtype != object else np.where(_le(b, a), a, b)



class _Local:
    """The part of the system on which closed walks can lie, with local state indices.

    Local index order equals global index order, and local transitions keep the
    CSR order of the system (rows by state, then CSR position), so "lowest
    index" and "first listed" mean the same locally and globally.
    """

    def __init__(self, system: FiniteSystem, orbit):
        arith = system.arithmetic
        self.system, self.arith = system, arith
        self.dtype = arith.dtype
        self.exact = arith.exact
        n = system.n_states
        cons = np.asarray(orbit.considered, dtype=bool)
        t, h = system.tails, system.heads
        ok = cons[t] & cons[h]
        alive = self._core(n, t, h, ok, cons.copy())
        keep = alive[t] & alive[h]
        if alive.all() and keep.all():
            self.states = np.arange(n)
            self.gpos = None
            self.tails, self.heads, self.costs = t, h, system.costs
            self.ptr = system.indptr
        else:
            states = np.flatnonzero(alive)
            it = np.int32 if max(n, system.n_transitions) < 2**31 - 1 else np.intp
            loc = np.full(n, -1, dtype=it)
            loc[states] = np.arange(len(states), dtype=it)
            gpos = np.flatnonzero(keep)
            self.states = states
            self.gpos = gpos
            self.tails = loc[t[gpos]]
            self.heads = loc[h[gpos]]
            self.costs = system.costs[gpos]
            self.ptr = np.zeros(len(states) + 1, dtype=np.intp)
            np.cumsum(np.bincount(self.tails, minlength=len(states)), out=self.ptr[1:])
        self.N = len(self.states)
        self.M = len(self.heads)
        lstar = getattr(orbit, "l_star", None)
        if lstar is None:
            lstar = orbit.mean_cost
        self.lstar = arith.number(lstar, "l*")
        lam = _full(self.N, 0, self.dtype) if self.exact else np.zeros(self.N)
        pot = orbit.potential
        lam[:] = [arith.number(pot[system.states[i]], "potential") for i in self.states.tolist()]
        self.lam = lam
        # reduced costs r = l - l* + lambda(x) - lambda(f) >= 0 (float: >= -tiny)
        red = rotated(self.costs, self.tails, self.heads, self.lstar, lam)
        self.red = red
        self.neg = 0 if self.exact else (float(max(0.0, -red.min())) if self.M else 0.0)
        # reverse CSR: transitions sorted by head, then CSR position
        self.redge = np.argsort(self.heads, kind="stable").astype(np.int32 if self.M < 2**31 - 1 else np.intp)
        self.rptr = np.zeros(self.N + 1, dtype=np.intp)
        np.cumsum(np.bincount(self.heads, minlength=self.N), out=self.rptr[1:])
        self.scale = float(np.abs(np.asarray(system.costs, dtype=float)).max()) if system.n_transitions else 0.0

    @staticmethod
    def _core(n, t, h, ok, alive):
        """States of ``alive`` with a successor and a predecessor along ``ok`` transitions inside ``alive`` (cascading)."""
        if not ok.any():
            return np.zeros(n, dtype=bool)
        tt, hh = t[ok], h[ok]
        outc = np.bincount(tt, minlength=n)
        inc = np.bincount(hh, minlength=n)
        alive &= (outc > 0) & (inc > 0)
        dead = np.flatnonzero(~alive & ((outc > 0) | (inc > 0)))
        if not len(dead):
            return alive
        o = np.argsort(tt, kind="stable")
        optr = np.zeros(n + 1, dtype=np.intp)
        np.cumsum(np.bincount(tt, minlength=n), out=optr[1:])
        succ = hh[o]
        o = np.argsort(hh, kind="stable")
        iptr = np.zeros(n + 1, dtype=np.intp)
        np.cumsum(np.bincount(hh, minlength=n), out=iptr[1:])
        pred = tt[o]
        gone = np.zeros(n, dtype=bool)
        while len(dead):
            gone[dead] = True
            su = succ[_segments(optr, dead)[0]]
            pr = pred[_segments(iptr, dead)[0]]
            np.subtract.at(inc, su, 1)
            np.subtract.at(outc, pr, 1)
            cand = np.unique(np.concatenate((su, pr)))
            new = cand[alive[cand] & ((inc[cand] <= 0) | (outc[cand] <= 0))]
            alive[new] = False
            dead = new[~gone[new]]
        return alive

    def position(self, local_edges):
        return local_edges if self.gpos is None else self.gpos[local_edges]


def _lifted_distances(g, sources, q: int, backward: bool, cost=None):
    """Residue distances on ``G x Z_q`` with the reduced costs (or ``cost``, per transition, ``inf`` for a
    transition left out): shape ``(L, q, N)``.

    ``backward=False``: ``d[l, j, v]`` = least reduced cost of a walk from
    ``sources[l]`` to ``v`` whose length is ``= j (mod q)``; ``backward=True``:
    of a walk from ``v`` to ``sources[l]`` of length ``= -j (mod q)`` (i.e. from
    ``(v, j)`` to ``(source, 0)``). Label-correcting rounds over the
    transitions of the nodes improved before (vectorised, chunked), each
    round only those within :data:`WIDTH` median transition costs of the
    least active label (fewer relaxations than all at once: 3x fewer on the
    oscillator grids). ``inf`` where no such walk exists.
    """
    N, L = g.N, len(sources)
    size = L * q * N
    d = _full(size, INF, g.dtype)
    start = np.array([(l * q) * N + s for l, s in enumerate(sources)], dtype=np.int64)
    d[start] = 0
    scratch = np.empty(size, dtype=np.int64)
    active = start
    cost = g.red if cost is None else cost
    ptr, nbr, cost = (g.rptr, g.tails[g.redge], cost[g.redge]) if backward else (g.ptr, g.heads, cost)
    if not g.exact:
        cost = np.maximum(cost, 0.0)                 # float round-off: r >= -neg (see the margin)
    shift = -1 if backward else 1
    work = 0
    fin = _finite(cost)
    if not fin.all():                                 # leave out the transitions of infinite cost
        rows = np.repeat(np.arange(N), np.diff(ptr))
        ptr = np.zeros(N + 1, dtype=np.intp)
        np.cumsum(np.bincount(rows[fin], minlength=N), out=ptr[1:])
        nbr, cost = nbr[fin], cost[fin]
    # only the order of the rounds depends on the width (a float also in exact mode)
    width = WIDTH * float(np.median(np.asarray(cost, dtype=float))) if len(cost) else 0.0
    deferred = active[:0]
    while len(active):
        if width > 0:                                 # settle the nodes near the least label first
            thr = d[active].min() + width
            now = _le(d[active], thr)
            active, deferred = active[now], np.concatenate((deferred, active[~now]))
        lj, v = np.divmod(active, N)
        l, j = np.divmod(lj, q)
        e, lens = _segments(ptr, v)
        work += len(e)
        keys_all = []
        lo = 0
        for a, b in _chunks(lens, CHUNK):
            hi = lo + int(lens[a:b].sum())
            ee = e[lo:hi]
            rep = np.repeat(np.arange(a, b), lens[a:b])
            key = (l[rep] * q + (j[rep] + shift) % q) * N + nbr[ee]
            val = d[active[rep]] + cost[ee]
            r = _representatives(key, scratch)
            old = d[key[r]].copy()
            np.minimum.at(d, key, val)
            better = _le(d[key[r]], old) & ~_le(old, d[key[r]])
            keys_all.append(key[r][better])
            lo = hi
        nxt = np.concatenate(keys_all + [deferred]) if keys_all else deferred
        if len(nxt):
            nxt = nxt[_representatives(nxt, scratch)]
        active, deferred = nxt, nxt[:0]
    return d.reshape(L, q, N), work


def _landmark_tables(d: np.ndarray, exact: bool) -> np.ndarray:
    """``(L, q, N)`` distances as ``(L, N, q)`` (float mode: ``inf`` replaced by :data:`BIG`)."""
    t = np.ascontiguousarray(np.transpose(d, (0, 2, 1)))
    if not exact:
        t[~np.isfinite(t)] = BIG
    return t


def _landmark_lb(db, df, s: np.ndarray, v: np.ndarray, q: int, dtype, which=None) -> np.ndarray:
    """Per pair ``(s[i], v[i])`` and residue ``c``: a lower bound on the cost of a walk
    from ``v`` to ``s`` of length ``= c (mod q)``; shape ``(K, q)``, ``>= 0`` (float: ``>= BIG / 2``
    means no such walk; exact: ``inf``).

    Triangle inequalities through each landmark ``l`` and phase ``j`` (tables
    from :func:`_landmark_tables`, ``db[l, x, j]`` = distance from ``(x, j)`` to
    ``(l, 0)``, ``df[l, x, j]`` = from ``(l, 0)`` to ``(x, j)``):
    ``db[l, v, j] - db[l, s, j + c]`` and ``df[l, s, j + c] - df[l, v, j]``.
    ``which``: per pair, the one landmark (table) to use, instead of all of them
    (each cut's own costs and landmark, :func:`_cut_landmarks`).
    """
    K = len(v)
    rows = range(db.shape[0]) if which is None else [None]

    def get(t, li, x):
        return t[li, x] if li is not None else t[which, x]

    if dtype != object:
        out = np.zeros((K, q))
        if not K:
            return out
        shift = (np.arange(q)[:, None] + np.arange(q)[None, :]) % q     # shift[j, c] = j + c
        for li in rows:
            bv, bs, fv, fs = get(db, li, v), get(db, li, s), get(df, li, v), get(df, li, s)   # (K, q) each
            for j in range(q):
                np.maximum(out, bv[:, j:j + 1] - bs[:, shift[j]], out=out)
                np.maximum(out, fs[:, shift[j]] - fv[:, j:j + 1], out=out)
        return out
    out = _full((K, q), 0, object)
    for li in rows:
        bv, bs, fv, fs = get(db, li, v), get(db, li, s), get(df, li, v), get(df, li, s)
        for c in range(q):
            for j in range(q):
                jc = (j + c) % q
                t = _max(_diff(bv[:, j], bs[:, jc]), _diff(fs[:, jc], fv[:, j]))
                out[:, c] = _max(out[:, c], t)
    return out


def _cut_landmarks(g, cuts, q: int):
    """Per cut ``c``: residue distance tables to and from one landmark (the lowest state of ``G_c``'s optimal
    orbit) on ``G_c x Z_q`` with the cut's own reduced costs ``r_c = r - mu_c - delta_c(x) + delta_c(y) >= 0``
    (transitions leaving ``G_c`` or touching a state that is dead there are left out).

    Returns ``(db, df, work)`` with ``db, df`` of shape ``(cuts, N, q)`` (:func:`_landmark_tables`). With them,
    a walk of length ``m`` from ``v`` to ``s`` inside ``G_c`` has reduced cost ``>= m mu_c + delta_c(v) -
    delta_c(s) + _landmark_lb(...)`` (the residue part and the cut part added, not maximised).
    """
    C, N = len(cuts.starts), g.N
    fill = INF if g.exact else BIG
    db = _full((C, N, q), fill, g.dtype if g.exact else float)
    df = _full((C, N, q), fill, g.dtype if g.exact else float)
    work = 0
    t, h = g.tails, g.heads
    for i, c in enumerate(cuts.starts):
        if cuts.mu[i] == INF or cuts.dead[i].all():
            continue
        ok = (t >= c) & (h >= c) & ~cuts.dead[i][t] & ~cuts.dead[i][h]
        cost = _full(g.M, INF, g.dtype)
        # the cut's own rotated costs: l*_c = l* + mu_c and lambda_c = lambda - delta_c on its live states
        cost[ok] = rotated(g.costs[ok], t[ok], h[ok], g.lstar + cuts.mu[i], g.lam - cuts.delta[i])
        landmark = cuts.landmark[i]
        b, wb = _lifted_distances(g, [landmark], q, backward=True, cost=cost)
        f, wf = _lifted_distances(g, [landmark], q, backward=False, cost=cost)
        db[i], df[i] = _landmark_tables(b, g.exact)[0], _landmark_tables(f, g.exact)[0]
        work += wb + wf
    return db, df, work


class _Cuts:
    """Lower bounds from the subsystems ``G_c`` of the local states ``>= c``.

    Every closed walk whose lowest state is ``s >= c`` lies in ``G_c``. With
    ``l*_c`` and the potential ``lambda_c`` of ``G_c``'s optimal orbit
    (``optimal_orbit`` of the subsystem), ``mu_c = l*_c - l* >= 0`` and
    ``delta_c = lambda - lambda_c``, a walk of length ``m`` from ``v`` to ``s``
    inside ``G_c`` has reduced cost ``>= m mu_c + delta_c(v) - delta_c(s)``
    (float: minus ``m`` times the subsystem's largest certificate violation),
    and a closed walk of length ``p`` there ``>= p mu_c``. States that lie on
    no cycle of ``G_c`` are marked dead.
    """

    def __init__(self, g, first_cycle_min: int, max_cuts: int = MAX_CUTS):
        self.g = g
        N = g.N
        self.starts = [0]
        self.mu = [0 if g.exact else 0.0]
        self.neg = [g.neg]
        zero = _full(N, 0, g.dtype) if g.exact else np.zeros(N)
        self.delta = [zero]
        self.dead = [np.zeros(N, dtype=bool)]
        self.cycles = [None]
        self.work = 0
        c = first_cycle_min + 1
        prev = 0
        while c < N and len(self.starts) < max_cuts:
            c = max(c, math.ceil(prev * CUT_GROWTH) if prev else c)
            if c >= N:
                break
            res = self._cut(c)
            self.starts.append(c)
            if res is None:
                self.mu.append(INF)
                self.neg.append(0.0)
                self.delta.append(zero)
                self.dead.append(np.ones(N, dtype=bool))
                self.cycles.append(None)
                break
            mu, delta, dead, neg, cyc_min, cyc = res
            self.mu.append(mu)
            self.delta.append(delta)
            self.dead.append(dead)
            self.neg.append(neg)
            self.cycles.append(cyc)
            prev = c
            c = cyc_min + 1
        self.landmark = [first_cycle_min] + [min(cy) if cy else 0 for cy in self.cycles[1:]]
        self.starts_arr = np.array(self.starts, dtype=np.intp)
        self.delta2 = np.stack(self.delta) if g.N else np.zeros((len(self.starts), 0))
        self.dead2 = np.stack(self.dead)

    def _cut(self, c: int):
        g = self.g
        lo = int(g.ptr[c])
        t, h = g.tails[lo:], g.heads[lo:]
        keep = h >= c
        if not keep.any():
            return None
        tt = (t[keep] - c).astype(np.intp)
        hh = (h[keep] - c).astype(np.intp)
        cost = g.costs[lo:][keep]
        a = g.arith
        sub = FiniteSystem.from_arrays(tt, hh, cost, input=np.arange(len(tt)), n_states=g.N - c, exact=a.exact,
                                       atol=a.atol, rtol=a.rtol)
        self.work += len(tt)
        try:
            orb = optimal_orbit(sub)
        except ValueError:
            return None
        lc = getattr(orb, "l_star", None)
        if lc is None:
            lc = orb.mean_cost
        lc = a.number(lc, "l*")
        mu = lc - g.lstar
        if not g.exact:
            mu = max(float(mu), 0.0)
        cons = np.asarray(orb.considered, dtype=bool)
        lamc = _full(g.N - c, 0, g.dtype) if g.exact else np.zeros(g.N - c)
        idx = np.flatnonzero(cons)
        lamc[idx] = [a.number(orb.potential[i], "potential") for i in idx.tolist()]
        delta = _full(g.N, 0, g.dtype) if g.exact else np.zeros(g.N)
        delta[c:] = g.lam[c:] - lamc
        dead = np.ones(g.N, dtype=bool)
        dead[c + idx] = False
        neg = 0.0
        if not g.exact and len(tt):
            ok = cons[tt] & cons[hh]
            rc = rotated(cost[ok], tt[ok], hh[ok], lc, lamc)
            neg = float(max(0.0, -rc.min())) if len(rc) else 0.0
        cyc = [c + int(sub.tails[q]) for q in orb.positions]
        cyc_min = min(cyc)
        return mu, delta, dead, neg, cyc_min, cyc

    def index_of(self, s: np.ndarray) -> np.ndarray:
        return np.searchsorted(self.starts_arr, s, side="right") - 1




def _residues(period: int) -> int:
    """The residue modulus: the optimal orbit's period, or its largest divisor ``<= MAX_RESIDUES``."""
    period = max(1, int(period))
    return max(d for d in range(1, min(period, MAX_RESIDUES) + 1) if period % d == 0)


def _min(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.minimum(a, b) if a.dtype != object else np.where(_le(a, b), a, b)
