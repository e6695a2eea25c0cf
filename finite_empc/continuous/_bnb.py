"""The branch and bound behind ``solve_ocp(..., solver="global")`` (private).

Spatial branch and bound over the intervals of ``x_j(1..N-1)`` for a model
with a :class:`~finite_empc.continuous.structure.LinearCubic` structure. Each
node's relaxation is an LP (:mod:`finite_empc.continuous._relaxation`: the
dynamics, the boxes and the node's intervals; the cuts of the convex envelope
of ``x^3`` on each interval, :mod:`finite_empc.continuous._cuts`, refined by
tangents at the LP point for a few rounds), solved by HiGHS.

Plans come from each LP's inputs (simulated) and from IPOPT started there and
at the caller's seeds. The nodes with their duals become a
:class:`~finite_empc.continuous.certificate.Certificate`; the bound that is
reported is the one :func:`~finite_empc.continuous.certificate.check_certificate`
proves, never the LP solver's value.
"""

from __future__ import annotations

import heapq
import math
import time
from fractions import Fraction
from typing import NamedTuple

import numpy as np

from ._cuts import CutSet, convex_start
from ._relaxation import Relaxation
from .certificate import Certificate, Leaf, Split, leaf_bounds, reach_hull

__all__ = ["Search", "search"]

#: LP solves per node: the first, then rounds with tangents at the LP point (measured: 2 instead of 4 keeps the node
#: counts within 5% and takes 35-40% fewer LPs, undiscounted N = 15, 21, LDE N = 15, laps p = 9, 11; 1 needs 2-5x
#: the nodes).
CUT_ROUNDS = 2
#: A tangent is added where ``w_k scale (x^3 - z)`` exceeds this at the LP point.
CUT_GAP = 1e-12
#: The stored duals are multiples of 2^-DUAL_BITS (the bound moves by about 1e-16; the exact check gets faster).
DUAL_BITS = 60
#: With a cutoff below the best plan, the best plan is isolated so that its node bounds within this fraction of
#: their distance (``_split_point``'s tolerance).
SPLIT_ROOM = 0.5


class Search(NamedTuple):
    """What :func:`search` found: the best plan's inputs and float value, the certificate and its proven bound."""

    inputs: np.ndarray
    value: float
    bound: Fraction
    certificate: Certificate
    nodes: int
    lp_solves: int
    found_by: str
    elapsed: float
    complete: bool
    leaf_bounds: dict | None = None  # the check's bound per leaf (a later warm search takes over those it keeps)


def _leaf(P, cuts, lam, nu, bound):
    """A Leaf with the cuts whose dual is nonzero (the others add nothing to the bound); all cuts kept aside.

    ``Leaf.cuts`` is what the certificate stores and checks; the full
    :class:`~finite_empc.continuous._cuts.CutSet`, inherited by the children,
    rides along as ``leaf._all`` (not part of the proof).
    """
    # duals rounded to multiples of 2^-60: any duals give a valid bound, short ones are cheap to check exactly
    lam, nu = (np.ldexp(np.round(np.ldexp(v, DUAL_BITS)), -DUAL_BITS) for v in (lam, nu))
    nu, sigma = nu[:len(cuts)], nu[len(cuts):]  # the cut rows' duals, the phase rows' (a lap only)
    keep = np.flatnonzero(nu < 0)
    leaf = Leaf(cuts=cuts.used(keep, P.ks), lam=lam, nu=nu[keep], bound=bound,
                sigma=np.minimum(sigma, 0.0) if len(sigma) else None)
    object.__setattr__(leaf, "_all", cuts)
    return leaf


def _forget(leaf):
    """Drop what only a leaf's children or a warm search would use (``_all``, ``_basis``): the leaf is closed."""
    leaf.__dict__.pop("_all", None)
    leaf.__dict__.pop("_basis", None)


def _box_leaf(P, lo_k, hi_k, solves):
    """A node whose LPs all failed: a leaf with zero duals, whose bound is that of the box alone (``sum_k w_k scale
    lo_k^3``; valid and weak), branched on its widest interval next. Its bound is proven as any other."""
    lo, hi = P.node_bounds(lo_k, hi_k)
    none = (np.zeros(1, dtype=np.intp), np.zeros(0, dtype=np.intp), np.zeros(0))
    lam, nu, bound = P._dual_bound(np.zeros(P.N * P.n), np.zeros(0), none, np.zeros(0), lo, hi)
    return bound, Leaf(cuts={}, lam=lam, nu=nu, bound=bound), 0.5 * (lo_k + hi_k), hi_k - lo_k, None, solves


def _node(P, lo_k, hi_k, inherited, start=None):
    """Solve a node: cuts, cutting-plane rounds; ``(value, leaf, x_j, gaps, inputs)`` (value inf if infeasible).

    ``inherited``: the parent's CutSet; ``start``: the parent's final basis (the first LP starts from it; each
    further round appends its tangents to the persistent model, which goes on from its own basis; the leaf keeps
    its final basis as ``leaf._basis`` for its children). Only the last LP's duals are turned into a bound."""
    if np.any(lo_k > hi_k):  # a lap's box that phase_box emptied: no lap of the fixed phase, a leaf of its own
        return (math.inf, Leaf(cuts={}, lam=np.zeros((P.N, P.n)), nu=np.zeros(0), bound=math.inf), 0.5 * (lo_k + hi_k),
                np.zeros(P.T), None, 0)
    cuts = CutSet.for_node(lo_k, hi_k, inherited)
    solves, added, persistent = 0, None, P.lp is not None
    for rnd in range(CUT_ROUNDS):
        res, lam, nu = P.solve(lo_k, hi_k, cuts, start=start, added=added)
        solves += 1
        if res.status != 0 or rnd == CUT_ROUNDS - 1:
            break
        x, u, z = P.split(res.x)
        xj = x[:P.T, P.j]
        before = len(cuts)
        inv = cuts.add_tangents(xj, P.tw * P.s.scale * (xj ** 3 - z) > CUT_GAP)
        if inv is None:
            break
        added = (inv, before) if persistent else None
    basis = P.final_basis(cuts) if persistent and res.status == 0 else None
    if res.status not in (0, 2):  # the persistent HiGHS model failed: once more on a fresh model
        res, lam, nu = P.solve(lo_k, hi_k, cuts, fresh=True)
        solves += 1
    if res.status == 2:  # infeasible: the elastic LP's duals still give a valid (large) bound
        res, lam, nu = P.solve(lo_k, hi_k, cuts, elastic=True)
        solves += 1
        if res.status != 0:  # measured once (undiscounted N = 27, a margin search): HiGHS "Not Set"
            res, lam, nu = P.solve(lo_k, hi_k, cuts, elastic=True, loose=True)
            solves += 1
        if res.status == 0:
            # branch on the widest interval next (midpoints, widths in place of the LP point and its gaps)
            lam, nu, bound = P.bound(cuts, lam, nu, lo_k, hi_k)
            return (bound, _leaf(P, cuts, lam, nu, bound), 0.5 * (lo_k + hi_k), hi_k - lo_k, None,
                    solves)
    if res.status != 0:
        return _box_leaf(P, lo_k, hi_k, solves)
    lam, nu, bound = P.bound(cuts, lam, nu, lo_k, hi_k)
    x, u, z = P.split(res.x)
    xj = x[:P.T, P.j]
    gaps = P.tw * P.s.scale * (xj ** 3 - z)
    u = P.candidate(x, u)
    leaf = _leaf(P, cuts, lam, nu, bound)
    object.__setattr__(leaf, "_basis", basis)
    return bound, leaf, xj, gaps, u, solves


def _root(P):
    if P.periodic:  # no initial state: the intervals of X
        return (np.full(P.T, P.model.state_lo[P.j], dtype=float), np.full(P.T, P.model.state_hi[P.j], dtype=float))
    hull = reach_hull(P.s.A, P.s.B, P.x0, P.model.input_lo, P.model.input_hi, P.j, P.N)
    xlo, xhi = P.model.state_lo[P.j], P.model.state_hi[P.j]
    lo = np.array([max(xlo, math.nextafter(float(a), -math.inf)) for a, _ in hull])
    hi = np.array([min(xhi, math.nextafter(float(b), math.inf)) for _, b in hull])
    return lo, hi


def _warm_leaves(warm, P, weights, root_lo, root_hi):
    """The leaves of ``warm``'s tree as ``(index, leaf, lo, hi)`` (their intervals), or None if ``warm`` is not a tree
    of this problem (another root, a lap). A leaf proves its bound for any sub-box of the first input as well: the
    duals stay valid and the input terms ``min(r lo_u, r hi_u)`` only grow on a smaller box."""
    if warm.periodic or P.periodic or warm.first_lo is not None or warm.root_lo != root_lo \
            or warm.root_hi != root_hi or tuple(warm.weights) != weights or not np.array_equal(warm.x0, P.x0) \
            or not np.array_equal(warm.A, P.s.A) or not np.array_equal(warm.B, P.s.B):
        return None
    out, stack = [], [(0, np.array(root_lo), np.array(root_hi))]
    ks = {int(k): t for t, k in enumerate(P.ks)}
    while stack:
        i, lo, hi = stack.pop()
        node = warm.nodes[i]
        if isinstance(node, Split):
            t = ks[node.k]
            left_hi, right_lo = hi.copy(), lo.copy()
            left_hi[t] = right_lo[t] = node.point
            stack.append((node.left, lo, left_hi))
            stack.append((node.right, right_lo, hi))
        else:
            out.append((i, node, lo, hi))
    return out


def _split_point(P, t, l, h, at, best_x, tol):
    """Where to cut ``[l, h]`` of ``x_j(t + 1)``: around the best plan's value if it lies inside, else at the LP point.

    Cutting at ``x* - delta`` or ``x* + delta`` (the larger outer part first)
    isolates the best plan in an interval of width ``2 delta`` on which the
    secant of the cube is within ``tol / N`` of it, so the outer parts can be
    pruned instead of being bisected down to that width.
    """
    w = max(P.tw[t] * P.s.scale, 1e-300)
    if best_x is not None and tol > 0:
        xs = float(best_x[t])
        delta = 0.5 * math.sqrt(tol / (P.N * w * 1.5 * max(abs(xs), 1e-3)))
        if l + delta < xs < h - delta and h - l > 4 * delta:
            return xs - delta if xs - delta - l >= h - xs - delta else xs + delta
    point = float(np.clip(at, l + 0.05 * (h - l), h - 0.05 * (h - l)))
    if not (l < point < h):
        point = float(0.5 * (l + h))
    two_parts = not np.isnan(convex_start(np.float64(l), np.float64(h)))  # a secant, then the cube
    if two_parts and l < 0 < h and abs(point - (-l / 2)) < 1e-3 * (h - l):
        point = float(0.5 * (l + h))
    return point


def search(model, x0, w, weights_exact, *, incumbents, polish, tol_abs, tol_rel, time_limit, max_nodes,
           first=None, cutoff=math.inf, stop_below=-math.inf, periodic=False, warm=None) -> Search:
    """Branch and bound; ``incumbents`` is a list of ``(inputs, found_by)``; ``polish(inputs)`` a local solve.

    ``first``: ``(lo, hi)``, a sub-box of ``U`` for the first input (plans outside it do not count).
    ``cutoff``: nodes whose bound reaches it are closed as if a plan of that value were known (to prove a
    bound ``>= cutoff`` only, e.g. a tie margin). ``stop_below``: stop as soon as a plan this good is found.
    ``periodic``: the problem of one lap of a ``len(w)``-periodic orbit (``x0`` unused; plans are laps
    ``(states, inputs)``, weights ``1/p``).
    ``warm``: a :class:`Search` (or a ``Plan`` with its certificate) of the same problem without ``first``
    (:func:`_warm_leaves`; anything else is ignored): its tree is reused,
    only the leaves that this search cannot close by their bound are solved again (and branched), and the check
    takes over the proven bounds of the leaves kept (:func:`~finite_empc.continuous.certificate.leaf_bounds`).
    """
    t_start = time.perf_counter()
    s = model.structure
    P = Relaxation(s, model, x0, w, first, periodic)
    best_value, best_u, found_by, best_x = math.inf, None, "none", None
    for u, name in incumbents:
        v, u = P.plan(u)
        if v < best_value:
            best_value, best_u, found_by = v, u, name
            best_x = P.trace(best_u)

    def offer(u, name):
        nonlocal best_value, best_u, found_by, best_x
        v, u = P.plan(u)
        if v < best_value and (not math.isfinite(best_value) or v < best_value - 1e-12 * max(1.0, abs(best_value))):
            best_value, best_u, found_by = v, u, name
            if polish is not None:
                pu = polish(u)
                if pu is not None:
                    pv, pu = P.plan(pu)
                    if pv < best_value:
                        best_value, best_u, found_by = pv, pu, name + " + IPOPT"
            best_x = P.trace(best_u)

    def tol():
        return max(tol_abs, tol_rel * abs(best_value)) if math.isfinite(best_value) else 0.0

    def closed(v):
        return v >= min(best_value - 0.5 * tol(), cutoff)

    def room():
        """How far below the best plan a node containing it may bound and still close: the tolerance, or down to
        the cutoff when that lies lower (a margin search need not isolate its best plan to the gap tolerance)."""
        t = tol()
        if math.isfinite(best_value) and math.isfinite(cutoff) and cutoff < best_value - 0.5 * t:
            return max(t, SPLIT_ROOM * (best_value - cutoff))
        return t

    nodes, lp = [], 0
    if P.T == 0:  # no cubic term: the cost is the constant w_0 l(x0); any feasible plan is optimal
        lo = hi = np.zeros(0)
    else:
        lo, hi = _root(P)
    root_lo, root_hi = tuple(float(v) for v in lo), tuple(float(v) for v in hi)
    weights_exact = tuple(Fraction(v) for v in weights_exact)
    warm_leaves = _warm_leaves(warm.certificate, P, weights_exact, root_lo, root_hi) if warm is not None else None
    if warm_leaves is not None:  # the tree of the unrestricted search; its leaves are solved again when popped
        nodes = list(warm.certificate.nodes)
        heap = [(leaf.bound, -1 - i, i, a, b, None, None) for i, leaf, a, b in warm_leaves]
        heapq.heapify(heap)
        count = 0
    else:
        value, leaf, xj, gaps, u, k = _node(P, lo, hi, None)
        lp += k
        nodes.append(leaf)
        if u is not None:
            offer(u, "LP relaxation")
        heap = [] if u is None and not math.isfinite(min(best_value, cutoff)) else [(value, 0, 0, lo, hi, xj, gaps)]
        count = 1
    complete = True
    # a lap's tree is never a warm start (_warm_leaves), so its closed leaves need not keep what children would use
    forget = _forget if P.periodic else (lambda leaf: None)
    while heap:
        value, _, i, lo_i, hi_i, xj, gaps = heapq.heappop(heap)
        if closed(value):
            forget(nodes[i])
            continue  # closed: stays a leaf
        if count >= max_nodes or time.perf_counter() - t_start > time_limit or best_value <= stop_below:
            complete = False
            break
        if xj is None:  # a leaf of the warm tree: its own LP with this search's first input box, then as any node
            old = nodes[i]
            v, leaf, cx, cg, cu, k = _node(P, lo_i, hi_i, getattr(old, "_all", None), getattr(old, "_basis", None))
            lp += k
            nodes[i] = leaf
            count += 1
            if cu is not None:
                offer(cu, "LP relaxation")
            if cu is not None or math.isfinite(min(best_value, cutoff)):
                heapq.heappush(heap, (v, count, i, lo_i, hi_i, cx, cg))
            continue
        width = hi_i - lo_i
        score = np.where(width > 1e-13, gaps, -np.inf)
        t = int(np.argmax(score))
        if not np.isfinite(score[t]) or score[t] <= 0:
            t = int(np.argmax(width))
        if width[t] <= 1e-13 * max(1.0, abs(lo_i[t])):
            forget(nodes[i])
            continue  # nothing left to split: the node stays a leaf (its bound is reported as proven)
        point = _split_point(P, t, lo_i[t], hi_i[t], xj[t], best_x, room())
        kids, parent_cuts = [], getattr(nodes[i], "_all", None)
        for side in (0, 1):
            clo, chi = lo_i.copy(), hi_i.copy()
            (chi if side == 0 else clo)[t] = point
            clo, chi = P.box(clo, chi)
            v, leaf, cx, cg, cu, k = _node(P, clo, chi, parent_cuts, getattr(nodes[i], "_basis", None))
            lp += k
            nodes.append(leaf)
            kids.append(len(nodes) - 1)
            count += 1
            if cu is not None:
                offer(cu, "LP relaxation")
            if cu is not None or math.isfinite(min(best_value, cutoff)):  # infeasible nodes: split only below a plan
                heapq.heappush(heap, (v, count, len(nodes) - 1, clo, chi, cx, cg))
            else:
                forget(leaf)
        nodes[i] = Split(k=int(P.ks[t]), point=point, left=kids[0], right=kids[1])
    draft = Certificate(A=s.A, B=s.B, coordinate=s.coordinate, scale=s.scale, state_lo=model.state_lo,
                        state_hi=model.state_hi, input_lo=model.input_lo, input_hi=model.input_hi, x0=P.x0,
                        weights=weights_exact, root_lo=root_lo, root_hi=root_hi, nodes=tuple(nodes), periodic=periodic,
                        phase_fixed=periodic and P.phase_rows > 0, bound=-math.inf,
                        first_lo=None if first is None else P.first[0], first_hi=None if first is None else P.first[1])
    if warm_leaves is not None:
        proven, bounds = leaf_bounds(draft, warm.certificate, getattr(warm, "leaf_bounds", None))
    else:
        proven, bounds = leaf_bounds(draft)
    low = float(proven)
    cert = Certificate(**{**draft.__dict__, "bound": math.nextafter(low, -math.inf) if Fraction(low) > proven else low})
    return Search(inputs=best_u, value=best_value, bound=proven, certificate=cert, nodes=count, lp_solves=lp,
                  found_by=found_by, elapsed=time.perf_counter() - t_start, complete=complete, leaf_bounds=bounds)
