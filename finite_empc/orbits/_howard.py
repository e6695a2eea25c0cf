"""Howard's policy iteration for the minimum cycle mean, vectorised over CSR arrays (private).

See :mod:`finite_empc.orbits` for the algorithm, its tolerances and its sources.
"""

from __future__ import annotations

import math

import numpy as np

from .._csr import rotated, first_per_row
from ..arithmetic import Arithmetic

from ._graph import HOWARD_ATOL, HOWARD_RTOL, _Graph

INF = math.inf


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
    eta_cycle = arith.divide(sums, lens)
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
            first = first_per_row(np.asarray(cand <= np.repeat(best, deg), dtype=bool), ptr)
            rows = np.flatnonzero(better)
            new[r0 + rows] = lo + first[rows]
        if any_jump:
            first = first_per_row(np.asarray(eh <= np.repeat(be, deg), dtype=bool), ptr)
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
    zero = arith.zero
    tol_eta = arith.allowance(HOWARD_ATOL, HOWARD_RTOL, scale)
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
    tol = arith.allowance(HOWARD_ATOL, HOWARD_RTOL, g.cost_scale())
    rank = _classes(arith, eta, tol)
    if rank.max() > 0:
        K = 0
        for r0, r1, lo, hi in g.blocks():
            t, h = g.tails[lo:hi], g.heads[lo:hi]
            cross = rank.take(t) != rank.take(h)
            if not cross.any():
                continue
            tc, hc = t[cross], h[cross]
            need = -rotated(g.block_costs(lo, hi)[cross], tc, hc, lstar, lam)
            K = max(K, need.max())
        lam = lam - K * arith.from_ints(rank)
    return lam
