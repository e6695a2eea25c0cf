"""Optimal periodic operation: minimum mean cycle, optimal orbit, orbit costs by period.

On a finite system a feasible ``p``-periodic orbit (Definition 'Optimal periodic
orbit') is a closed walk of length ``p`` in the transition graph, its average
cost ``l^p(Pi)`` is the walk's mean cost, and ``l*`` of eq. (ellstar) is the
*minimum cycle mean* of the graph. This module computes it exactly (exact mode)
or in float64, and certifies the answer.

* :func:`optimal_orbit` -- ``l*``, ``p*`` and an optimal orbit ``Pi*``.
  Default algorithm: Howard's policy iteration (Cochet-Terrasson, Cohen,
  Gaubert, McGettrick, Quadrat 1998; Dasdan 2004 found it the fastest in
  practice), vectorised over the CSR arrays; ``method="karp"`` runs Karp's
  (1978) algorithm, an independent implementation for cross-checks. Either way
  the answer is *certified* before it is returned: a potential ``lambda`` with
  reduced costs ``r = l(x, u) - l* + lambda(x) - lambda(f(x, u)) >= 0`` on
  every considered transition (exactly in exact mode; in float mode within
  the tolerance ``tau_C`` below). A failed check raises.
* :func:`orbit_costs` -- ``l^p(Pi^p)``, the least mean cost of a closed walk of
  length exactly ``p``, for ``p = 1..P`` (the paper's Fig.
  'optimal_period_length').

**Tolerances (float mode; exact mode compares exactly).** With ``max |l|``
the largest cost magnitude of the considered transitions and ``x`` the bias of
Howard's current policy:

* *Howard's stopping test* (its own, independent of the system's tie
  tolerance, so it does not collapse to 0 on a system with ``atol = rtol =
  0``): a state switches to a successor reaching a cheaper cycle only if the
  mean drops by more than ``HOWARD_ATOL + HOWARD_RTOL max |l|``, and to a
  cheaper bias only if ``l + x(f)`` drops by more than ``tau_H = HOWARD_ATOL +
  HOWARD_RTOL (max |l| + max |x|) + 2 max |residual|``, where the residual
  ``l - eta + x(f) - x`` of the policy's own transitions measures the
  evaluation's round-off. Defaults ``HOWARD_ATOL = 0`` (a scale-free test;
  all-zero costs evaluate exactly) and ``HOWARD_RTOL = 1e-14`` (about 45 ulp).
  Every switch is then a true improvement, so float mode cannot cycle; the
  iteration stops when no state switches.
* *Certificate*: ``r >= -(tie + tau_C)`` on every considered transition, with
  ``tie = atol + rtol (|l* + lambda(f(x, u))| + max |l|)`` (the system's tie
  tolerance, :mod:`finite_empc.arithmetic`) and ``tau_C = CERT_ATOL +
  CERT_RTOL (max |l| + max |lambda|) + 2 tau_H`` (defaults ``CERT_ATOL = 0``,
  ``CERT_RTOL = 1e-13``). For ``method="karp"``, ``tau_H`` is replaced by
  ``HOWARD_RTOL (max |l| + max |lambda|) + 4 n eps max |l|`` (its sums run
  over ``n`` steps).
* *Ties (critical transitions)*: ``r <= tie + tau_H``. So with a zero tie
  tolerance, transitions Howard cannot tell apart from optimal at
  ``HOWARD_RTOL`` count as critical, and the returned orbit's mean is within
  about ``tau_H`` of ``l*``.

**Memory.** Every pass over the transitions (policy improvement, the
look-ahead, the certificate, the critical mask) runs block by block over rows
of about :data:`finite_empc.dp.BLOCK` transitions, like
:func:`finite_empc.dp.bellman_step`; when nothing is pruned the graph shares
the system's arrays instead of copying them, index arrays stay int32, and
pruning sorts in blocks (:data:`SORT_BLOCK`). ``optimal_orbit`` on the
1.66e8-transition oscillator grid needs no memory beyond the system's own
(measured in ``benchmarks/bench_orbit.py --big``).

**Which part of the graph counts.** A state counts if an infinite walk starts
there (states whose every walk ends in a dead end are pruned: they lie on no
orbit and cannot continue forever), and, with ``reachable_from=x0``, if it is
reachable from ``x0``. Self-loops, parallel transitions (two inputs to the same
next state) and graphs that are not strongly connected are all fine.

**Which orbit is returned (ties).** Let the *critical subgraph* be the
considered transitions of zero reduced cost under the certificate; its closed
walks are exactly the optimal orbits. Its *core* is what remains after
repeatedly removing states without a critical successor or without a critical
predecessor. The returned lap starts at the lowest-index state of the core,
follows from each state the first-listed (lowest CSR position) core transition
until a state repeats, keeps the cycle so found, and is rotated to start at its
lowest-index state (the *phase convention*). It is a simple cycle, so the orbit
is always minimal. The optimal orbit is ``unique`` (up to phase shift and
repetition) iff the core is that one cycle. The certificate, hence the choice
among several optimal orbits, may differ between ``method="howard"`` and
``method="karp"``; ``l*`` does not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from .arithmetic import Arithmetic
from .dp import _row_blocks
from .system import FiniteSystem

__all__ = ["Orbit", "OrbitCosts", "optimal_orbit", "orbit_costs", "HOWARD_ATOL", "HOWARD_RTOL", "CERT_ATOL",
           "CERT_RTOL"]

INF = math.inf


# =====================================================================
# small vectorised kernels (shared with finite_empc.dissipativity)
# =====================================================================
def _segments(indptr: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """CSR positions of all transitions of ``rows`` (concatenated, in row order)."""
    rows = np.asarray(rows, dtype=np.intp)
    starts = indptr[rows]
    lens = indptr[rows + 1] - starts
    total = int(lens.sum())
    if total == 0:
        return np.empty(0, dtype=np.intp)
    offs = np.cumsum(lens) - lens
    return np.repeat(starts - offs, lens) + np.arange(total, dtype=np.intp)


def _first_per_row(mask: np.ndarray, indptr: np.ndarray) -> np.ndarray:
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


def _ptr(rows: np.ndarray, n: int) -> np.ndarray:
    out = np.zeros(n + 1, dtype=np.intp)
    np.cumsum(np.bincount(rows, minlength=n), out=out[1:])
    return out


def _reachable(system: FiniteSystem, start: int) -> np.ndarray:
    """Bool per state: reachable from state index ``start`` (frontier BFS, vectorised)."""
    seen = np.zeros(system.n_states, dtype=bool)
    seen[start] = True
    frontier = np.array([start], dtype=np.intp)
    while len(frontier):
        nxt = np.unique(system.heads[_segments(system.indptr, frontier)])
        frontier = nxt[~seen[nxt]]
        seen[frontier] = True
    return seen


#: Transitions per block of the counting sort in :func:`_pred_csr` (int64 temporaries of this size only).
SORT_BLOCK = 1 << 20


def _index_dtype(n: int):
    return np.int32 if n < 2**31 - 1 else np.intp


def _pred_csr(n: int, src: np.ndarray, dst: np.ndarray, keep=None):
    """Predecessor lists of the edges ``src -> dst`` (where ``keep``): ``(ptr, s_by_d)``.

    ``s_by_d[ptr[y]:ptr[y+1]]`` are the sources of the edges into ``y`` in edge
    order. A counting sort done in blocks of :data:`SORT_BLOCK` edges, so no
    edge-sized int64 array (an ``argsort`` of all edges) is ever allocated;
    ``s_by_d`` keeps the dtype of ``src`` (int32 for the systems' arrays).
    """
    E = len(src)
    cnt = np.zeros(n, dtype=np.intp)
    for lo in range(0, E, SORT_BLOCK):
        d = dst[lo:lo + SORT_BLOCK]
        if keep is not None:
            d = d[keep[lo:lo + SORT_BLOCK]]
        cnt += np.bincount(d, minlength=n)
    ptr = np.zeros(n + 1, dtype=np.intp)
    np.cumsum(cnt, out=ptr[1:])
    out = np.empty(int(ptr[-1]), dtype=src.dtype)
    fill = ptr[:-1].copy()
    for lo in range(0, E, SORT_BLOCK):
        d, s = dst[lo:lo + SORT_BLOCK], src[lo:lo + SORT_BLOCK]
        if keep is not None:
            k = keep[lo:lo + SORT_BLOCK]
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


def _prune(n: int, src: np.ndarray, dst: np.ndarray, alive: np.ndarray):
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
    keep = None if alive.all() else alive[src] & alive[dst]
    cnt = np.zeros(n, dtype=np.intp)
    for lo in range(0, len(src), SORT_BLOCK):
        s = src[lo:lo + SORT_BLOCK]
        cnt += np.bincount(s if keep is None else s[keep[lo:lo + SORT_BLOCK]], minlength=n)
    dead = np.flatnonzero(alive & (cnt == 0))
    if len(dead) == 0:
        return alive, rounds
    ptr, s_by_d = _pred_csr(n, src, dst, keep)
    r = 0
    while len(dead):
        alive[dead] = False
        rounds[dead] = r
        preds = s_by_d[_segments(ptr, dead)]
        np.subtract.at(cnt, preds, 1)
        u = np.unique(preds)
        dead = u[alive[u] & (cnt[u] == 0)]
        r += 1
    return alive, rounds


def _lt(arith: Arithmetic, a, b, scale=0.0) -> np.ndarray:
    """Elementwise ``a < b`` beyond the tie tolerance ``atol + rtol (|b| + scale)`` (exact: plain ``<``)."""
    if arith.exact:
        return np.asarray(a < b, dtype=bool)
    with np.errstate(invalid="ignore"):
        return a < b - (arith.atol + arith.rtol * (np.abs(b) + scale))


def _div(arith: Arithmetic, num, den):
    """``num / den`` for integer ``den``: exact ``Fraction`` in exact mode."""
    if arith.exact:
        if isinstance(num, np.ndarray):
            out = np.empty(num.shape, dtype=object)
            out[...] = [Fraction(v) / int(k) if not isinstance(v, float) else v
                        for v, k in zip(num.ravel(), np.broadcast_to(den, num.shape).ravel())]
            return out
        return num if isinstance(num, float) else Fraction(num) / int(den)
    return num / den


class _Graph:
    """The considered part of a system, compressed: every state has a successor.

    When nothing is pruned the graph *shares* the system's arrays (``states``
    and ``positions`` are then ``None``: the identity). The cost of local
    transition ``e`` is ``costs[e] + shift`` plus, at the few local positions
    ``patch[0]``, the values ``patch[1]`` (:func:`storage_function` uses this
    for ``l - l* - m [off orbit]`` without an edge-sized copy).
    All per-transition work goes over row blocks (:func:`_blocks`) of about
    :data:`finite_empc.dp.BLOCK` transitions, so the temporaries stay small.
    """

    def __init__(self, system, arith, states, positions, indptr, tails, heads, costs, shift=None, patch=None):
        self.system, self.arith = system, arith
        self._states, self._positions = states, positions
        self.indptr, self.tails, self.heads, self.costs = indptr, tails, heads, costs
        self.shift, self.patch = shift, patch
        self._blocks = None
        self._scale = None
        self.howard_tol = 0.0  # Howard's last bias tolerance (float), for the certificate

    @property
    def n(self) -> int:
        return len(self.indptr) - 1

    @property
    def states(self) -> np.ndarray:
        """Local -> global state index (ascending)."""
        return np.arange(self.n) if self._states is None else self._states

    @property
    def identity(self) -> bool:
        return self._positions is None

    def position(self, local):
        """Global CSR position(s) of local transition(s)."""
        return local if self._positions is None else self._positions[local]

    def local_position(self, global_pos: np.ndarray) -> np.ndarray:
        """Local index of global CSR positions that lie in the graph (``-1`` otherwise)."""
        global_pos = np.asarray(global_pos, dtype=np.intp)
        if self._positions is None:
            return global_pos
        j = np.minimum(np.searchsorted(self._positions, global_pos), max(len(self._positions) - 1, 0))
        ok = len(self._positions) > 0
        return np.where(ok & (self._positions[j] == global_pos), j, -1)

    def global_mask(self, local_mask: np.ndarray) -> np.ndarray:
        """A per-transition mask of the graph as a per-CSR-position mask of the system."""
        if self._positions is None:
            return local_mask
        out = np.zeros(self.system.n_transitions, dtype=bool)
        out[self._positions[local_mask]] = True
        return out

    def blocks(self):
        """Row blocks ``(r0, r1, lo, hi)`` of about ``dp.BLOCK`` transitions (rows never split)."""
        if self._blocks is None:
            cuts = _row_blocks(self.indptr)
            b = self.indptr[cuts]
            self._blocks = list(zip(cuts[:-1].tolist(), cuts[1:].tolist(), b[:-1].tolist(), b[1:].tolist()))
        return self._blocks

    def block_costs(self, lo: int, hi: int) -> np.ndarray:
        """Costs of local transitions ``lo:hi`` (a view of ``costs`` unless shifted or patched)."""
        c = self.costs[lo:hi]
        if self.shift is None and self.patch is None:
            return c
        c = c + (self.shift if self.shift is not None else 0)
        if self.patch is not None:
            pp, pv = self.patch
            i0, i1 = np.searchsorted(pp, [lo, hi])
            if i1 > i0:
                c[pp[i0:i1] - lo] += pv[i0:i1]
        return c

    def costs_at(self, local: np.ndarray) -> np.ndarray:
        """Costs of the given local transitions (few: a policy, a cycle)."""
        local = np.asarray(local, dtype=np.intp)
        c = self.costs[local]
        if self.shift is None and self.patch is None:
            return c
        c = c + (self.shift if self.shift is not None else 0)
        if self.patch is not None:
            pp, pv = self.patch
            j = np.minimum(np.searchsorted(pp, local), len(pp) - 1)
            hit = pp[j] == local
            c[hit] += pv[j[hit]]
        return c

    def all_costs(self) -> np.ndarray:
        """All costs as one array (Karp and small graphs only)."""
        return self.block_costs(0, len(self.costs)) if self.shift is not None or self.patch is not None \
            else self.costs

    def cost_scale(self) -> float:
        """``max |l|`` over the graph's transitions (float mode's round-off scale; 0 in exact mode)."""
        if self._scale is None:
            s = 0.0
            if not self.arith.exact:
                for _, _, lo, hi in self.blocks():
                    c = self.block_costs(lo, hi)
                    if len(c):
                        s = max(s, float(c.max()), -float(c.min()))
            self._scale = s
        return self._scale

    def with_costs(self, shift=None, patch=None) -> "_Graph":
        """The same graph with costs ``costs + shift`` and a sparse ``patch`` (see the class docstring)."""
        g = _Graph(self.system, self.arith, self._states, self._positions, self.indptr, self.tails, self.heads,
                   self.costs, shift, patch)
        g._blocks = self._blocks
        return g


def _considered(system: FiniteSystem, reachable_from=None):
    """Bool per state of the considered part, before pruning, and the pruned graph."""
    if not isinstance(system, FiniteSystem):
        raise TypeError(f"system: expected a FiniteSystem, got {type(system).__name__}")
    if reachable_from is None:
        base = np.ones(system.n_states, dtype=bool)
    else:
        base = _reachable(system, system.index(reachable_from))
    alive, rounds = _prune(system.n_states, system.tails, system.heads, base)
    return base, alive, rounds


def _compress(system: FiniteSystem, alive: np.ndarray, costs=None) -> _Graph:
    """The graph of the states ``alive``; shares the system's arrays when every state is alive."""
    costs = system.costs if costs is None else costs
    if alive.all():
        return _Graph(system, system.arithmetic, None, None, system.indptr, system.tails, system.heads, costs)
    states = np.flatnonzero(alive)
    it = _index_dtype(max(len(states), system.n_transitions))
    loc = np.full(system.n_states, -1, dtype=it)
    loc[states] = np.arange(len(states), dtype=it)
    parts = []
    for lo in range(0, system.n_transitions, SORT_BLOCK):
        hi = min(lo + SORT_BLOCK, system.n_transitions)
        k = alive[system.tails[lo:hi]] & alive[system.heads[lo:hi]]
        parts.append((np.flatnonzero(k) + lo).astype(it))
    positions = np.concatenate(parts) if parts else np.empty(0, dtype=it)
    tails = loc[system.tails[positions]]
    heads = loc[system.heads[positions]]
    return _Graph(system, system.arithmetic, states, positions, _ptr(tails, len(states)), tails, heads,
                  costs[positions])


# =====================================================================
# Howard's policy iteration
# =====================================================================
def _cycle_states(succ: np.ndarray):
    """``(mark, J)``: bool per state, on a cycle of ``v -> succ[v]``; ``J[v]`` a cycle state reached from ``v``.

    Pointer doubling ``J <- J[J]`` until the image of ``J`` (the states reached
    after ``L`` steps) stops shrinking; it is then the set of cycle states.
    Once the image is a quarter of the states, the doubling continues on the
    image only and is composed back, so the work is ``O(n)`` for
    geometrically shrinking images (``O(n log n)`` at worst).
    """
    n = len(succ)
    J = succ
    count = n + 1
    mark = np.zeros(n, dtype=bool)
    while True:
        mark[:] = False
        mark[J] = True
        c = int(np.count_nonzero(mark))
        if c == count:
            return mark, J
        count = c
        if n > 4096 and 4 * c <= n:
            img = np.flatnonzero(mark)
            loc = np.full(n, -1, dtype=np.intp)
            loc[img] = np.arange(c)
            markI, JI = _cycle_states(loc[succ[img]])
            mark[:] = False
            mark[img[markI]] = True
            return mark, img[JI[loc[J]]]
        J = J[J]


def _evaluate(succ: np.ndarray, w: np.ndarray, arith: Arithmetic):
    """Evaluate a policy (functional graph ``v -> succ[v]`` with costs ``w``).

    Returns ``(eta, x, anchor)``: per state the mean of the policy cycle it
    reaches, the bias ``x(v) = w(v) - eta(v) + x(succ v)`` (zero at the anchor,
    the lowest-index state, of each cycle), and per state its cycle's anchor.
    Pointer doubling: ``O(n log n)`` work, a few numpy calls per round. Every
    partial sum is a sum of ``w - eta`` along a path that ends at a cycle state
    or an anchor, a difference of two biases, so the float round-off is
    relative to ``max |x| + max |l|`` (not to the path length times ``|l*|``).
    """
    n = len(succ)
    mark, land = _cycle_states(succ)
    cyc = np.flatnonzero(mark)
    m = len(cyc)
    loc = np.full(n, -1, dtype=np.intp)
    loc[cyc] = np.arange(m)
    sc = loc[succ[cyc]]
    lab = np.arange(m)
    P = sc
    while True:  # window minima of doubling length: the lowest state of each cycle
        new = np.minimum(lab, lab[P])
        if np.array_equal(new, lab):
            break
        lab = new
        P = P[P]
    anchors_loc = np.flatnonzero(lab == np.arange(m))
    order = np.argsort(lab, kind="stable")
    starts = np.searchsorted(lab[order], anchors_loc)
    wc = w[cyc]
    sums = np.add.reduceat(wc[order], starts)
    lens = np.diff(np.append(starts, m))
    eta_cycle = _div(arith, sums, lens)
    cycle_of = np.searchsorted(anchors_loc, lab)            # per cycle state
    eta_c = eta_cycle[cycle_of]
    # bias on the cycles: doubling towards the anchors (made absorbing)
    P = sc.copy()
    P[anchors_loc] = anchors_loc
    W = wc - eta_c
    W[anchors_loc] = 0  # Python int 0 in an object array, 0.0 in a float one
    is_anchor = np.zeros(m, dtype=bool)
    is_anchor[anchors_loc] = True
    while not is_anchor[P].all():
        W = W + W[P]
        P = P[P]
    # the trees: doubling towards the cycle states (made absorbing)
    eta = arith.zeros(n)
    x = arith.zeros(n)
    anchor = np.empty(n, dtype=np.intp)
    eta[cyc] = eta_c
    x[cyc] = W
    anchor[cyc] = cyc[anchors_loc][cycle_of]
    tree = np.flatnonzero(~mark)
    if len(tree):
        # eta of a tree state: that of the cycle it lands on (any state of it)
        et = eta[land[tree]]
        eta[tree] = et
        k = len(tree)
        tl = np.full(n, k, dtype=np.intp)  # k: a sentinel "cycle reached" with value 0
        tl[tree] = np.arange(k)
        nxt = succ[tree]
        on_cycle = mark[nxt]
        # x(v) = sum of (w - eta) along the path to the cycle, plus x of the entry state;
        # the partial sums are differences of biases (round-off relative to max |x|)
        A = np.empty(k + 1, dtype=x.dtype)
        A[:k] = w[tree] - et
        A[:k][on_cycle] = A[:k][on_cycle] + x[nxt[on_cycle]]
        A[k] = 0
        Q = np.append(tl[nxt], k)
        while not (Q[:k] == k).all():  # synchronous pointer jumping
            A = A + A[Q]
            Q = Q[Q]
        x[tree] = A[:k]
        anchor[tree] = anchor[land[tree]]
    return eta, x, anchor


#: Howard's stopping tolerance in float mode, absolute part (see the module docstring).
HOWARD_ATOL = 0.0
#: Howard's stopping tolerance in float mode, relative part: relative to
#: ``max |l|`` for cycle means and to ``max |l| + max |x|`` for biases.
HOWARD_RTOL = 1e-14
#: Certificate tolerance in float mode: reduced costs must be ``>= -tau_C`` and
#: are critical when ``<= tau_C``, ``tau_C = tie tolerance + CERT_ATOL +
#: CERT_RTOL (max |l| + max |lambda|)`` (ten times Howard's relative tolerance).
CERT_ATOL = 0.0
CERT_RTOL = 1e-13


def _improve(g: _Graph, eta, x, policy, tol_eta, tol_x, multi: bool, cur=None):
    """One blocked policy-improvement pass; returns the new policy (``None`` if no state switches).

    Per state ``v`` (first-listed rule among exact minima): if a successor
    reaches a cycle of mean ``< eta(v) - tol_eta``, switch to the first
    successor of least ``eta``; otherwise, among the successors ``y`` with
    ``eta(y) <= eta(v) + tol_eta``, switch to the first minimiser of
    ``l + x(y)`` if that beats the current transition by more than ``tol_x``.
    ``policy=None`` gives the initial policy: the first-listed cheapest
    transition (``x = 0``).
    """
    heads, indptr = g.heads, g.indptr
    if policy is not None and cur is None:
        cur = g.costs_at(policy) + x[heads[policy]]
    new = None
    for r0, r1, lo, hi in g.blocks():
        if hi == lo:
            continue
        h = heads[lo:hi]
        starts = indptr[r0:r1] - lo
        ptr = indptr[r0:r1 + 1] - lo
        c = g.block_costs(lo, hi)
        cand = c + x.take(h) if x is not None else c
        jump = None
        if multi:
            eh = eta.take(h)
            be = np.minimum.reduceat(eh, starts)
            er = eta[r0:r1]
            jump = np.asarray(be < er - tol_eta, dtype=bool)
            deg = np.diff(ptr)
            other = np.asarray(eh > np.repeat(er + tol_eta, deg), dtype=bool)
            if other.any():
                cand = cand.copy() if cand is c else cand
                cand[other] = INF
        best = np.minimum.reduceat(cand, starts)
        if cur is None:
            better = np.ones(r1 - r0, dtype=bool)
        else:
            better = np.asarray(best < cur[r0:r1] - tol_x, dtype=bool)
        if jump is not None:
            better &= ~jump
            any_jump = bool(jump.any())
        else:
            any_jump = False
        any_better = bool(better.any())
        if not (any_better or any_jump):
            continue
        if new is None:
            new = np.empty(g.n, dtype=np.intp) if policy is None else policy.copy()
        deg = np.diff(ptr)
        if any_better:
            first = _first_per_row(np.asarray(cand <= np.repeat(best, deg), dtype=bool), ptr)
            rows = np.flatnonzero(better)
            new[r0 + rows] = lo + first[rows]
        if any_jump:
            first = _first_per_row(np.asarray(eh <= np.repeat(be, deg), dtype=bool), ptr)
            rows = np.flatnonzero(jump)
            new[r0 + rows] = lo + first[rows]
    return new


#: Value-iteration steps behind Howard's initial policy (see :func:`_lookahead`).
LOOKAHEAD = 5


def _lookahead(g: _Graph, steps: int):
    """``V_steps`` of ``V_{j+1}(v) = min_e l(e) + V_j(f(e))``, ``V_0 = 0``, renormalised (min 0); ``None`` for 0 steps.

    Howard's initial policy is the first-listed minimiser of ``l + V_steps(f)``
    (for ``steps = 0`` the first-listed cheapest transition). On the gridded
    systems, whose cost often depends on the state only (every transition of
    a state ties in ``l``), a few steps halve the number of iterations
    (``benchmarks/bench_orbit.py``). Blocked over rows like
    :func:`finite_empc.dp.bellman_step`.
    """
    if steps <= 0:
        return None
    V = g.arith.zeros(g.n)
    for _ in range(steps):
        new = np.empty(g.n, dtype=g.arith.dtype)
        for r0, r1, lo, hi in g.blocks():
            if hi > lo:
                new[r0:r1] = np.minimum.reduceat(g.block_costs(lo, hi) + V.take(g.heads[lo:hi]),
                                                 g.indptr[r0:r1] - lo)
        V = new - new.min()
    return V


def _howard(g: _Graph, max_iter: int = 100_000):
    """Howard's policy iteration for the minimum cycle mean on a compressed graph.

    Returns ``(eta, x, policy, iterations)`` at convergence: ``eta[v]`` is the
    least cycle mean reachable from ``v``, ``x`` the bias of the final policy.

    Stopping rule (float mode): a state switches its policy transition only
    when the new value beats the current one by more than Howard's own
    tolerance, ``HOWARD_ATOL + HOWARD_RTOL max |l|`` for the cycle mean and
    ``HOWARD_ATOL + HOWARD_RTOL (max |l| + max |x|)`` for the bias (``x`` of the
    current policy); the iteration stops when no state switches. The
    tolerance exceeds the round-off of the evaluation (see :func:`_evaluate`),
    so every switch is a true improvement and float mode cannot cycle, also
    for a system whose tie tolerance is 0. Exact mode: exact comparisons.
    Each iteration is one pointer-doubling evaluation (``O(n log n)``) and one
    blocked pass over the transitions (:func:`_improve`).
    """
    arith = g.arith
    scale = g.cost_scale()
    zero = 0 if arith.exact else 0.0
    tol_eta = zero if arith.exact else HOWARD_ATOL + HOWARD_RTOL * scale
    policy = _improve(g, None, _lookahead(g, LOOKAHEAD), None, zero, zero, False)
    it = 0
    while True:
        it += 1
        if it > max_iter:
            raise RuntimeError(f"Howard's policy iteration did not converge in {max_iter} iterations")
        succ, w = g.heads[policy], g.costs_at(policy)
        eta, x, _ = _evaluate(succ, w, arith)
        cur = w + x[succ]  # the current transition's value l + x(f), as _improve computes candidates
        if arith.exact:
            tol_x = zero
        else:  # Howard's tolerance plus twice the evaluation's measured inconsistency
            res = cur - eta - x
            tol_x = HOWARD_ATOL + HOWARD_RTOL * (scale + float(np.abs(x).max())) + 2 * float(np.abs(res).max())
        g.howard_tol = tol_x
        new = _improve(g, eta, x, policy, tol_eta, tol_x, not _all_equal(eta), cur)
        if new is None:
            return eta, x, policy, it
        policy = new


def _all_equal(a: np.ndarray) -> bool:
    return bool(np.all(a == a[0])) if len(a) else True


def _classes(arith: Arithmetic, eta: np.ndarray, tol=0.0) -> np.ndarray:
    """Rank per state of its ``eta`` among the distinct values (float: merged within ``tol``)."""
    if arith.exact:
        rank = {v: i for i, v in enumerate(sorted(set(eta.tolist())))}
        return np.array([rank[v] for v in eta.tolist()], dtype=np.intp)
    vals = np.unique(eta)
    cls = np.concatenate(([0], np.cumsum(vals[1:] - vals[:-1] > tol)))
    return cls[np.searchsorted(vals, eta)]


def _howard_potential(g: _Graph, eta, x, lstar):
    """A potential valid for ``l*`` on every transition, from Howard's result.

    Within a class of equal ``eta`` (float: within Howard's tolerance) the
    potential is ``-x``; classes of higher ``eta`` (only reachable forwards)
    are shifted down by ``K`` per rank, with ``K`` the least shift that makes
    every cross-class reduced cost ``>= 0`` (one blocked pass).
    """
    arith = g.arith
    lam = -x
    tol = 0.0 if arith.exact else HOWARD_ATOL + HOWARD_RTOL * g.cost_scale()
    rank = _classes(arith, eta, tol)
    if rank.max() > 0:
        K = 0
        for r0, r1, lo, hi in g.blocks():
            t, h = g.tails[lo:hi], g.heads[lo:hi]
            cross = rank.take(t) != rank.take(h)
            if not cross.any():
                continue
            tc, hc = t[cross], h[cross]
            need = -(g.block_costs(lo, hi)[cross] - lstar + lam[tc] - lam[hc])
            K = max(K, need.max())
        lam = lam - K * (rank.astype(object) if arith.exact else rank)
    return lam


# =====================================================================
# Karp's algorithm
# =====================================================================
def _karp(g: _Graph):
    """Karp's minimum cycle mean on walks *starting* at each state, and a potential.

    ``F_k(v)`` = least cost of a walk of exactly ``k`` transitions from ``v``;
    ``l* = min_v max_{0<=j<n} (F_n(v) - F_j(v)) / (n - j)`` (Karp 1978 on the
    reversed graph); the potential ``lambda(v) = -min_{0<=j<n} (F_j(v) - j l*)``.
    Three sweeps of ``n`` vectorised steps: ``O(n E)`` time, ``O(n)`` memory.
    """
    arith, n = g.arith, g.n
    starts = g.indptr[:-1]

    def step(F):
        return np.minimum.reduceat(g.costs + F[g.heads], starts)

    F = arith.zeros(n)
    for _ in range(n):
        F = step(F)
    Fn = F
    F = arith.zeros(n)
    worst = None
    for j in range(n):
        r = _div(arith, Fn - F, n - j)
        worst = r if worst is None else np.maximum(worst, r)
        F = step(F)
    lstar = worst.min()
    F = arith.zeros(n)
    pot = None
    for j in range(n):
        v = F - lstar * j
        pot = v if pot is None else np.minimum(pot, v)
        F = step(F)
    return lstar, -pot


# =====================================================================
# the result
# =====================================================================
@dataclass(frozen=True)
class Orbit:
    """An optimal periodic orbit ``Pi*`` with its certificate (Definition 'Optimal periodic orbit').

    Attributes
    ----------
    states : tuple
        One lap ``Pi*_X(0), ..., Pi*_X(p-1)``, starting at its lowest-index state.
    inputs : tuple
        ``Pi*_U(0), ..., Pi*_U(p-1)``.
    positions : tuple of int
        CSR positions of the lap's transitions.
    l_star : Fraction or float
        ``l^{p*}(Pi*) = l*`` of eq. (ellstar) (``Fraction`` in exact mode).
    period : int
        ``p*``.
    minimal : bool
        No state repeats within the lap (always true for a returned orbit).
    unique : bool
        Whether every optimal orbit is a phase shift (or repetition) of this one.
    potential : dict
        Certificate ``lambda``: state -> value, for the considered states, with
        ``l(x, u) - l* + lambda(x) - lambda(f(x, u)) >= 0`` on every considered
        transition.
    critical : ndarray of bool, shape (n_transitions,)
        Per CSR position: considered and of zero reduced cost. Every optimal
        orbit uses critical transitions only.
    considered : ndarray of bool, shape (n_states,)
        States of the considered part (reachable, with an infinite walk).
    method : str
        ``"howard"`` or ``"karp"``.
    iterations : int
        Policy iterations (Howard) or sweeps of ``n`` steps (Karp, 3).
    """

    states: tuple
    inputs: tuple
    positions: tuple
    l_star: object
    period: int
    minimal: bool
    unique: bool
    potential: dict = field(compare=False, repr=False)
    critical: np.ndarray = field(compare=False, repr=False)
    considered: np.ndarray = field(compare=False, repr=False)
    method: str = field(default="howard", compare=False)
    iterations: int = field(default=0, compare=False)

    @property
    def pairs(self) -> tuple:
        """The lap as pairs ``Pi*(k) = (x, u)``."""
        return tuple(zip(self.states, self.inputs))


def optimal_orbit(system: FiniteSystem, *, method: str = "howard", reachable_from=None) -> Orbit:
    """An optimal periodic orbit ``Pi*``, ``l*`` and ``p*``, certified.

    Parameters
    ----------
    system : FiniteSystem
    method : {"howard", "karp"}
        Howard's policy iteration (default; fast) or Karp's algorithm
        (``O(n E)``, for cross-checks).
    reachable_from : state label, optional
        Only the part of the graph reachable from this state counts.

    Returns
    -------
    Orbit

    Raises
    ------
    ValueError
        If the considered part has no cycle (every walk ends in a dead end), an
        unknown ``reachable_from`` state or an unknown ``method``.
    TypeError
        If ``system`` is not a :class:`~finite_empc.system.FiniteSystem`.
    RuntimeError
        If the optimality certificate fails (never expected; in float mode a
        tolerance too tight for the data can cause it).

    Notes
    -----
    Howard: the initial policy is the first-listed minimiser of ``l +
    V_5(f)`` (five value-iteration steps, :data:`LOOKAHEAD`); each iteration
    evaluates the policy by pointer doubling (``O(n log n)``) and improves it
    in one blocked pass over the ``E`` transitions; the number of iterations
    is small in practice (see ``benchmarks/bench_orbit.py``). Memory: a few
    state-sized arrays and block-sized temporaries besides the system's own
    arrays (plus the returned ``critical`` mask). Karp: ``3 n`` vectorised
    steps of ``O(E)``.
    See the module docstring for the tie rule and the phase convention.

    Examples
    --------
    >>> from finite_empc.models import motivating_example
    >>> orb = optimal_orbit(motivating_example())
    >>> orb.l_star, orb.period, orb.pairs, orb.unique
    (Fraction(3, 4), 2, ((0, 1), (1, 0)), True)
    >>> optimal_orbit(motivating_example(), method="karp").pairs
    ((0, 1), (1, 0))
    """
    if method not in ("howard", "karp"):
        raise ValueError(f"method={method!r}: expected 'howard' or 'karp'")
    base, alive, _ = _considered(system, reachable_from)
    if not alive.any():
        where = "" if reachable_from is None else f" reachable from {reachable_from!r}"
        raise ValueError(f"no cycle{where}: every walk ends in a dead end, so there is no periodic orbit")
    g = _compress(system, alive)
    arith = g.arith
    if method == "howard":
        eta, x, _, iterations = _howard(g)
        lstar = eta.min()
        lam = _howard_potential(g, eta, x, lstar)
    else:
        lstar, lam = _karp(g)
        iterations = 3
        if not arith.exact:  # Karp's sums run over n steps: their round-off grows like n eps max |l|
            scale = g.cost_scale()
            g.howard_tol = (HOWARD_ATOL + HOWARD_RTOL * (scale + float(np.abs(lam).max()))
                            + 4 * g.n * np.finfo(float).eps * scale)
    return _certified_orbit(g, lstar, lam, method, iterations)


def _check_certificate(g: _Graph, lstar, lam, what: str) -> np.ndarray:
    """Raise unless ``l - l* + lambda(x) - lambda(f(x, u)) >= 0`` on every transition of ``g``.

    Returns the critical mask (per local transition: reduced cost ``<= 0``,
    float: ``<= tau``). Float mode: the reduced cost must be ``>= -tau`` with
    ``tau = atol + rtol (|l* + lambda(f(x, u))| + max |l|)`` (the system's tie
    tolerance) ``+ CERT_ATOL + CERT_RTOL (max |l| + max |lambda|)``. One
    blocked pass over the transitions.
    """
    arith = g.arith
    scale = g.cost_scale()
    exact = arith.exact
    cert_tol = 0.0 if exact else (CERT_ATOL + CERT_RTOL * (scale + (float(np.abs(lam).max()) if len(lam) else 0.0))
                                  + 2 * g.howard_tol)
    crit_tol = 0.0 if exact else g.howard_tol
    crit = np.zeros(len(g.heads), dtype=bool)
    for r0, r1, lo, hi in g.blocks():
        lh = lam.take(g.heads[lo:hi])
        red = g.block_costs(lo, hi) + lam.take(g.tails[lo:hi]) - lstar - lh
        if exact:
            bad = np.asarray(red < 0, dtype=bool)
            crit[lo:hi] = np.asarray(red <= 0, dtype=bool)
        else:
            tie = arith.atol + arith.rtol * (np.abs(lh + lstar) + scale)
            bad = red < -(tie + cert_tol)
            crit[lo:hi] = red <= tie + crit_tol
        if bad.any():
            k = lo + int(np.flatnonzero(bad)[0])
            s = g.system
            p = int(g.position(k))
            raise RuntimeError(
                f"{what}: certificate failed at transition ({s.states[s.tails[p]]!r}, {s.inputs[p]!r}): reduced cost "
                f"{red[k - lo]!r} < 0")
    return crit


def _cycle_from(heads: np.ndarray, edge_of: np.ndarray, v: int) -> list:
    """Edges of the cycle reached from state ``v`` when every state ``u`` leaves by edge ``edge_of[u]``."""
    seen = {}
    walk = []
    while v not in seen:
        seen[v] = len(walk)
        e = int(edge_of[v])
        walk.append(e)
        v = int(heads[e])
    return walk[seen[v]:]


def _core_cycle(g: _Graph, mask: np.ndarray):
    """The tie rule: core of the subgraph ``mask``, the canonical cycle in it, uniqueness."""
    n = g.n
    t, h = g.tails[mask], g.heads[mask]
    alive, _ = _prune(n, t, h, np.ones(n, dtype=bool))
    alive, _ = _prune(n, h, t, alive)
    inside = mask.copy()
    inside[mask] = alive[t] & alive[h]
    if not alive.any():
        return None, False
    first = _first_per_row(inside, g.indptr)
    cyc = _cycle_from(g.heads, first, int(np.flatnonzero(alive)[0]))
    # rotate to the lowest-index state
    k = int(np.argmin([g.tails[e] for e in cyc]))
    cyc = cyc[k:] + cyc[:k]
    indeg = np.bincount(g.heads[inside], minlength=n)
    outdeg = np.bincount(g.tails[inside], minlength=n)
    unique = bool(int(alive.sum()) == len(cyc) and np.all(indeg[alive] == 1) and np.all(outdeg[alive] == 1))
    return cyc, unique


def _certified_orbit(g: _Graph, lstar, lam, method: str, iterations: int) -> Orbit:
    arith, s = g.arith, g.system
    crit_local = _check_certificate(g, lstar, lam, f"optimal_orbit(method={method!r})")
    cyc, unique = _core_cycle(g, crit_local)
    if cyc is None:
        raise RuntimeError(f"optimal_orbit(method={method!r}): the critical subgraph has no cycle")
    pos = [int(g.position(e)) for e in cyc]
    total = sum((s.costs[p] for p in pos), arith.zeros(1)[0])
    mean = _div(arith, total, len(pos))
    if arith.exact and mean != lstar:
        raise RuntimeError(f"optimal_orbit(method={method!r}): returned cycle has mean {mean} != l* = {lstar}")
    states = tuple(s.states[s.tails[p]] for p in pos)
    critical = g.global_mask(crit_local)
    critical.setflags(write=False)
    considered = np.zeros(s.n_states, dtype=bool)
    considered[g.states] = True
    considered.setflags(write=False)
    potential = {s.states[i]: arith.output(v) for i, v in zip(g.states.tolist(), lam)}
    return Orbit(states=states, inputs=tuple(s.inputs[p] for p in pos), positions=tuple(pos),
                 l_star=arith.output(mean), period=len(pos), minimal=len(set(states)) == len(states),
                 unique=unique, potential=potential, critical=critical, considered=considered, method=method,
                 iterations=iterations)


# =====================================================================
# orbit costs by period
# =====================================================================
@dataclass(frozen=True)
class OrbitCosts:
    """``l^p(Pi^p)`` for ``p = 1..P``: see :func:`orbit_costs`.

    Attributes
    ----------
    periods : ndarray of int
        ``1..P``.
    mean_costs : ndarray
        Least mean cost of a closed walk of length exactly ``p`` (``inf`` where
        none exists): object array of ``Fraction`` (exact) or float64.
    walks : list
        Per ``p``: ``(states, inputs)`` of one such walk (one lap of ``p``
        pairs, starting at its lowest-index state), or ``None``.
    positions : list
        Per ``p``: tuple of CSR positions of that walk, or ``None``.
    tolerance : float
        Float mode: two mean costs within ``tolerance`` count as equal in
        :attr:`best_period` (the system's tie tolerance ``atol + rtol |m|``
        plus ``8 eps max |l|``, the round-off of a mean of ``p`` costs); 0 in
        exact mode.
    """

    periods: np.ndarray = field(compare=False)
    mean_costs: np.ndarray = field(compare=False)
    walks: list = field(compare=False)
    positions: list = field(compare=False)
    tolerance: float = field(default=0.0, compare=False)

    def at_period(self, p: int):
        """``l^p(Pi^p)`` for one period ``p``."""
        if not 1 <= p <= len(self.periods):
            raise ValueError(f"period p={p} is outside 1..{len(self.periods)}")
        return self.mean_costs[p - 1]

    @property
    def best_period(self) -> int:
        """The least ``p`` attaining ``min_p l^p``."""
        finite = [i for i, v in enumerate(self.mean_costs) if v != INF]
        if not finite:
            raise ValueError("no closed walk of length <= P exists")
        m = min(self.mean_costs[i] for i in finite)
        bound = m + self.tolerance if self.tolerance else m  # exact mode: no float enters
        return int(next(i for i in finite if self.mean_costs[i] <= bound)) + 1


def orbit_costs(system: FiniteSystem, max_period: int) -> OrbitCosts:
    """Least mean cost ``l^p(Pi^p)`` of a closed walk of length exactly ``p``, ``p = 1..P``.

    This is the curve of the paper's Fig. 'optimal_period_length': the best
    feasible ``p``-periodic orbit (Definition 'Optimal periodic orbit') for each
    period. Its minimum over ``p <= n_states`` is ``l*``.

    Parameters
    ----------
    system : FiniteSystem
    max_period : int
        ``P >= 1``.

    Returns
    -------
    OrbitCosts

    Raises
    ------
    ValueError
        If ``max_period`` is not a positive integer.

    Notes
    -----
    A (min,+) dynamic program over walk lengths, run for all start states at
    once in chunks: a closed walk is counted at its lowest-index state ``s``,
    so the walks from ``s`` only visit states ``>= s``; more, only states on a
    cycle of the graph of the states not yet processed (processed starts are
    removed and the removal cascades to states left without a live successor
    or predecessor), and starts that are no longer on such a cycle are
    skipped (on oscillator grids this leaves about 30 % of the work).
    Pruning: with the
    reduced costs ``r = l - l* + lambda(x) - lambda(f(x, u)) >= 0`` of the
    optimal orbit's certificate, a closed walk of reduced cost ``<= T`` uses
    only transitions with ``r <= T``. The DP runs first on those with ``T`` =
    the 2 % quantile of ``r``, restricted to states with a successor and a
    predecessor among them, and keeps the answer for each ``p`` whose best walk
    has reduced cost ``<= T`` (then it is exact). A walk found of reduced cost
    ``R_p > T`` bounds the best one, so the next round only needs ``r <= R_p``:
    while every open ``p`` has such a bound, the next ``T`` is the least bound
    (at least doubled, at most the largest), for the lengths up to the largest
    ``p`` it can settle; otherwise the 10 %, 30 % quantiles, then all
    transitions. Cost per round ``O(P S_T E_T / 2)`` elementary operations for
    the ``S_T`` states and ``E_T`` transitions kept (``S``, ``E`` in the worst
    case), as ``P`` steps of a gather and a segment minimum over a
    state-major ``(E_T x chunk)`` array, ``chunk E_T <= 2^15`` (it stays in
    cache). Each reported walk is rebuilt by a single-start DP (``O(p E)``
    time, ``O(p S)`` memory). Exact on exact systems (object arrays: slower by
    a large constant). On oscillator grids the reduced-cost pruning rarely
    helps for ``p`` that are not multiples of ``p*``: there ``R_p`` exceeds
    the largest ``r`` (``harmonic_oscillator(spacing=0.048)``: ``R_p`` up to
    2.7, ``max r = 0.72``), so the last round is the full DP. Measured
    timings: ``benchmarks/bench_orbit.py``.

    Examples
    --------
    >>> from finite_empc.models import motivating_example
    >>> oc = orbit_costs(motivating_example(), 4)
    >>> [str(v) for v in oc.mean_costs]
    ['1', '3/4', '1', '3/4']
    >>> oc.walks[1]
    ((0, 1), (1, 0))
    """
    if not isinstance(system, FiniteSystem):
        raise TypeError(f"system: expected a FiniteSystem, got {type(system).__name__}")
    if isinstance(max_period, bool) or not isinstance(max_period, (int, np.integer)) or max_period < 1:
        raise ValueError(f"max_period={max_period!r}: expected an integer >= 1")
    P = int(max_period)
    arith = system.arithmetic
    means = arith.full_inf(P)
    walks, positions = [None] * P, [None] * P
    try:
        orb = optimal_orbit(system)
    except ValueError:  # no cycle at all: no closed walk of any length
        return OrbitCosts(periods=np.arange(1, P + 1), mean_costs=arith.output_array(means), walks=walks,
                          positions=positions)
    lstar = arith.number(orb.l_star, "l*")
    lam = arith.zeros(system.n_states)
    cons = np.flatnonzero(orb.considered)
    lam[cons] = [arith.number(orb.potential[system.states[i]], "potential") for i in cons.tolist()]
    ok = orb.considered[system.tails] & orb.considered[system.heads]
    red = np.empty(system.n_transitions, dtype=arith.dtype)
    red[...] = INF
    red[ok] = (system.costs - lstar + lam[system.tails] - lam[system.heads])[ok]
    finite_red = red[ok]
    rmax = float(finite_red.max()) if len(finite_red) else 0.0
    levels = [t for t in sorted(set(np.quantile(np.asarray(finite_red, dtype=float), [0.02, 0.1, 0.3]).tolist()))
              if t < rmax] + [INF]
    todo = np.ones(P, dtype=bool)
    bound = np.full(P, INF)          # reduced cost of the best walk found so far, per length
    found = [None] * P               # (total, start, positions) of that walk
    T, level = levels[0], 1
    while todo.any():
        keep = ok & (np.asarray(red <= T, dtype=bool) if T != INF else ok)
        pos = np.flatnonzero(keep)
        want = todo & (bound <= T) if T != INF and np.isfinite(bound[todo]).all() else todo
        if not want.any():
            want = todo
        Pmax = int(np.flatnonzero(want).max()) + 1
        tot, start = _closed_walk_dp(system, pos, Pmax)
        for k in np.flatnonzero(todo[:Pmax]).tolist():
            if tot[k] == INF:
                if T == INF:
                    todo[k] = False
                continue
            rk = float(tot[k] - lstar * (k + 1))
            if rk < bound[k] or found[k] is None:
                bound[k] = rk
                found[k] = (tot[k], int(start[k]), pos)
            if T != INF and not np.asarray(arith.is_tied(tot[k] - lstar * (k + 1), T), dtype=bool):
                continue  # a cheaper walk might use a transition above the threshold
            means[k] = _div(arith, tot[k], k + 1)
            todo[k] = False
            walk = _walk_from(system, pos, int(start[k]), k + 1)
            positions[k] = tuple(walk)
            walks[k] = (tuple(system.states[system.tails[q]] for q in walk), tuple(system.inputs[q] for q in walk))
        if not todo.any():
            break
        # next threshold: a found walk of reduced cost R bounds the best one, so the
        # transitions with r <= R suffice (smallest bounds first, at least doubling)
        b = bound[todo]
        nxt = levels[level] if level < len(levels) else INF
        if np.isfinite(b).all():
            cand = max(float(b.min()) * 2, float(np.sort(b)[len(b) // 2]))
            T_new = min(max(cand, T * 2 if T > 0 else cand), float(b.max()))
            T_new = max(T_new, float(b.min()))
            if T_new >= nxt:
                T_new, level = nxt, level + 1
        else:
            T_new, level = nxt, level + 1
        if T_new != INF:
            T_new = T_new + abs(T_new) * 1e-12 + 1e-300  # float T: keep the bounding walk inside
            if T_new >= rmax:
                T_new = INF
        T = T_new
    tol = 0.0
    if not arith.exact:
        fin = means[np.isfinite(means)]
        m = float(fin.min()) if len(fin) else 0.0
        scale = float(np.abs(system.costs).max()) if system.n_transitions else 0.0
        tol = arith.atol + arith.rtol * abs(m) + 8 * np.finfo(float).eps * scale
    return OrbitCosts(periods=np.arange(1, P + 1), mean_costs=arith.output_array(means), walks=walks,
                      positions=positions, tolerance=tol)


def _closed_walk_dp(system: FiniteSystem, positions: np.ndarray, P: int):
    """Least cost of a closed walk of each length ``1..P`` over the transitions ``positions``.

    Returns ``(totals, starts)``: per length the least total cost (``inf`` if
    none) and the lowest-index state of such a walk (the lowest start among
    ties). Walks are counted at their lowest-index state; the (min,+) DP runs
    for a chunk of starts at once over the states ``>=`` the chunk's first.
    """
    arith = system.arithmetic
    n = system.n_states
    best = arith.full_inf(P)
    best_start = np.full(P, -1, dtype=np.intp)
    # only states with a successor and a predecessor inside the selection
    t, h = system.tails[positions], system.heads[positions]
    alive, _ = _prune(n, t, h, np.ones(n, dtype=bool))
    alive, _ = _prune(n, h, t, alive)
    sel = alive[t] & alive[h]
    if not sel.any():
        return best, best_start
    nodes = np.flatnonzero(alive)
    loc = np.full(n, -1, dtype=np.intp)
    loc[nodes] = np.arange(len(nodes))
    order = np.lexsort((positions[sel], loc[h[sel]]))  # pull form: by next state, then CSR position
    p_src, p_dst = loc[t[sel]][order], loc[h[sel]][order]
    p_cost = system.costs[positions[sel]][order]
    N = len(nodes)
    # States still able to lie on a closed walk whose lowest state is not yet
    # processed: on a cycle of the graph of the remaining states. Processed
    # starts are removed and the removal cascades (counts of live successors
    # and predecessors, as in _prune), so later starts skip dead states.
    live = np.ones(N, dtype=bool)
    outc = np.bincount(p_src, minlength=N)
    inc = np.bincount(p_dst, minlength=N)
    in_ptr = _ptr(p_dst, N)                      # p_* are sorted by p_dst
    out_order = np.argsort(p_src, kind="stable")
    out_ptr = _ptr(p_src, N)
    succ_of = p_dst[out_order]

    def remove(states):
        while len(states):
            live[states] = False
            su = succ_of[_segments(out_ptr, states)]
            pr = p_src[_segments(in_ptr, states)]
            np.subtract.at(inc, su, 1)
            np.subtract.at(outc, pr, 1)
            cand = np.unique(np.concatenate((su, pr)))
            states = cand[live[cand] & ((inc[cand] <= 0) | (outc[cand] <= 0))]

    while live.any():
        A = np.flatnonzero(live)
        keep = live[p_src] & live[p_dst]
        lloc = np.full(N, -1, dtype=np.intp)
        lloc[A] = np.arange(len(A))
        src, dst, c = lloc[p_src[keep]], lloc[p_dst[keep]], p_cost[keep]
        m = len(A)
        E = len(src)
        if E == 0:
            break
        s0 = A  # local -> chunk-graph state (for best_start below)
        b = max(1, min(m, (1 << 15) // E, max(32, N // 8)))
        heads_with = np.flatnonzero(np.bincount(dst, minlength=m))
        seg = np.searchsorted(dst, heads_with)
        rows = np.arange(b)
        # state-major layout (m, b): the gather D[src] copies contiguous rows and the
        # segment minimum runs over contiguous rows (much faster than along axis 1)
        D = np.empty((m, b), dtype=arith.dtype)
        D[...] = INF
        D[rows, rows] = 0
        below = np.arange(m)[:, None] < rows[None, :]
        has_below = bool(below.any())
        cand = np.empty((E, b), dtype=arith.dtype)
        cc = c[:, None]
        for k in range(P):
            np.take(D, src, axis=0, out=cand)
            np.add(cand, cc, out=cand)
            Dn = np.empty((m, b), dtype=arith.dtype)
            Dn[...] = INF
            Dn[heads_with] = np.minimum.reduceat(cand, seg, axis=0)
            if has_below:
                Dn[below] = INF
            D = Dn
            diag = D[rows, rows]
            i = int(np.argmin(diag)) if not arith.exact else min(range(b), key=lambda r: (diag[r], r))
            if diag[i] != INF and (best[k] == INF or _lt(arith, np.asarray([diag[i]], dtype=arith.dtype),
                                                         np.asarray([best[k]], dtype=arith.dtype))[0]):
                best[k] = diag[i]
                best_start[k] = nodes[s0[i]]
        remove(A[:b])
    return best, best_start


def _walk_from(system: FiniteSystem, positions: np.ndarray, s: int, p: int) -> list:
    """A least-cost closed walk of length ``p`` from ``s`` over states ``>= s`` within ``positions``."""
    arith = system.arithmetic
    n = system.n_states
    t, h = system.tails[positions], system.heads[positions]
    sel = (t >= s) & (h >= s)
    order = np.lexsort((positions[sel], h[sel]))
    pos_all = positions[sel][order]
    src, dst, c = system.tails[pos_all] - s, system.heads[pos_all] - s, system.costs[pos_all]
    m = n - s
    ptr = _ptr(dst, m)
    nonempty = np.flatnonzero(np.diff(ptr) > 0)
    D = arith.full_inf(m)
    D[0] = 0
    preds = []
    for _ in range(p):
        cand = D[src] + c
        Dn = arith.full_inf(m)
        Dn[nonempty] = np.minimum.reduceat(cand, ptr[nonempty])
        tied = arith.is_tied(cand, np.repeat(Dn, np.diff(ptr)))
        preds.append(_first_per_row(tied, ptr))
        D = Dn
    v, walk = 0, []
    for k in range(p - 1, -1, -1):
        e = preds[k][v]
        walk.append(int(pos_all[e]))
        v = int(src[e])
    walk.reverse()
    return walk
