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
  reduced costs ``l(x, u) - l* + lambda(x) - lambda(f(x, u)) >= 0`` on every
  considered transition (exactly in exact mode; in float mode within
  ``atol + rtol (|value| + max |l|)``, the tie tolerance of
  :mod:`finite_empc.arithmetic` widened by the cost scale to absorb the
  round-off of long paths). A failed check raises.
* :func:`orbit_costs` -- ``l^p(Pi^p)``, the least mean cost of a closed walk of
  length exactly ``p``, for ``p = 1..P`` (the paper's Fig.
  'optimal_period_length').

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
from .system import FiniteSystem

__all__ = ["Orbit", "OrbitCosts", "optimal_orbit", "orbit_costs"]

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


def _prune(n: int, src: np.ndarray, dst: np.ndarray, alive: np.ndarray):
    """States of ``alive`` with an infinite walk along edges ``src -> dst`` inside ``alive``.

    Returns ``(alive, rounds)``: the surviving mask and, per pruned state, the
    round in which it was removed (its successors were all removed in earlier
    rounds or survive); ``-1`` for survivors and states never alive.
    Work ``O(E)`` in total plus a few numpy calls per round.
    """
    alive = alive.copy()
    rounds = np.full(n, -1, dtype=np.intp)
    keep = alive[src] & alive[dst]
    s, d = src[keep], dst[keep]
    cnt = np.bincount(s, minlength=n)
    dead = np.flatnonzero(alive & (cnt == 0))
    if len(dead) == 0:
        return alive, rounds
    order = np.argsort(d, kind="stable")
    s_by_d = s[order]
    ptr = _ptr(d, n)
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


@dataclass
class _Graph:
    """The considered part of a system, compressed: every state has a successor."""

    system: FiniteSystem
    arith: Arithmetic
    states: np.ndarray      # local -> global state index (ascending)
    positions: np.ndarray   # local transition -> global CSR position (ascending)
    indptr: np.ndarray
    tails: np.ndarray
    heads: np.ndarray
    costs: np.ndarray

    @property
    def n(self) -> int:
        return len(self.states)

    @property
    def uniform(self) -> bool:
        """Whether every state has the same number of transitions."""
        u = self.__dict__.get("_uniform")
        if u is None:
            deg = np.diff(self.indptr)
            u = self.__dict__["_uniform"] = bool(len(deg) and np.all(deg == deg[0]))
        return u

    def sub(self, costs) -> "_Graph":
        return _Graph(self.system, self.arith, self.states, self.positions, self.indptr, self.tails, self.heads,
                      costs)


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
    states = np.flatnonzero(alive)
    loc = np.full(system.n_states, -1, dtype=np.intp)
    loc[states] = np.arange(len(states))
    keep = alive[system.tails] & alive[system.heads]
    positions = np.flatnonzero(keep)
    tails = loc[system.tails[positions]]
    heads = loc[system.heads[positions]]
    c = (system.costs if costs is None else costs)[positions]
    return _Graph(system, system.arithmetic, states, positions, _ptr(tails, len(states)), tails, heads, c)


# =====================================================================
# Howard's policy iteration
# =====================================================================
def _jump(succ: np.ndarray, w: np.ndarray):
    """``(J, S, L, mark)``: ``J = succ^L`` lands on a cycle from every state, ``S`` the cost of those ``L`` steps.

    Doubles ``L`` until the image of ``J`` (``mark``) stops shrinking; it is then
    the set of cycle states. Once the image is a quarter of the states, the
    doubling continues on the image only and is composed back, so the work is
    ``O(n)`` for geometrically shrinking images (``O(n log n)`` at worst).
    """
    n = len(succ)
    J, S, L = succ, w, 1
    count = n + 1
    mark = np.zeros(n, dtype=bool)
    while True:
        mark[:] = False
        mark[J] = True
        c = int(np.count_nonzero(mark))
        if c == count:
            return J, S, L, mark
        count = c
        if n > 4096 and 4 * c <= n:
            img = np.flatnonzero(mark)
            loc = np.full(n, -1, dtype=np.intp)
            loc[img] = np.arange(c)
            JI, SI, LI, markI = _jump(loc[J[img]], S[img])
            jl = loc[J]
            mark[:] = False
            mark[img[markI]] = True
            return img[JI[jl]], S + SI[jl], L + L * LI, mark
        S = S + S[J]
        J = J[J]
        L *= 2


def _evaluate(succ: np.ndarray, w: np.ndarray, arith: Arithmetic):
    """Evaluate a policy (functional graph ``v -> succ[v]`` with costs ``w``).

    Returns ``(eta, x, anchor)``: per state the mean of the policy cycle it
    reaches, the bias ``x(v) = w(v) - eta(v) + x(succ v)`` (zero at the anchor,
    the lowest-index state, of each cycle), and per state its cycle's anchor.
    Pointer doubling: ``O(n log n)`` work, a few numpy calls per round.
    """
    n = len(succ)
    J, S, L, mark = _jump(succ, w)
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
    W[anchors_loc] = arith.zeros(len(anchors_loc)) if arith.exact else 0.0
    is_anchor = np.zeros(m, dtype=bool)
    is_anchor[anchors_loc] = True
    while not is_anchor[P].all():
        W = W + W[P]
        P = P[P]
    # every state: x(v) = S(v) - L eta + x(J(v))
    jl = loc[J]
    eta = eta_c[jl]
    x = S - eta * L + W[jl]
    x[cyc] = W
    anchor = cyc[anchors_loc][cycle_of[jl]]
    return eta, x, anchor


def _howard(g: _Graph, max_iter: int = 10_000):
    """Howard's policy iteration for the minimum cycle mean on a compressed graph.

    Returns ``(eta, x, policy, iterations)`` at convergence: ``eta[v]`` is the
    least cycle mean reachable from ``v``, ``x`` the bias of the final policy.

    Float stopping rule: a state switches its policy transition only when the
    new value beats the current one by more than ``atol + rtol (|current| +
    max |l|)`` (``eta`` first, then the bias among successors of tied ``eta``);
    the iteration stops when no state switches. The ``max |l|`` term covers the
    round-off of the evaluation (about ``eps`` times path length times
    ``max |l|``), so float mode cannot cycle on round-off.
    """
    arith = g.arith
    deg = np.diff(g.indptr)
    starts = g.indptr[:-1]
    scale = _scale(g)
    # initial policy: the first-listed cheapest transition
    best = np.minimum.reduceat(g.costs, starts)
    policy = _argbest(g, np.arange(g.n), g.costs, best)
    it = 0
    while True:
        it += 1
        if it > max_iter:
            raise RuntimeError(f"Howard's policy iteration did not converge in {max_iter} iterations")
        eta, x, _ = _evaluate(g.heads[policy], g.costs[policy], arith)
        cand = g.costs + x[g.heads]
        if not _all_equal(eta):
            # 1. mean improvement: a successor reaching a cheaper cycle
            eta_h = eta[g.heads]
            best_eta = np.minimum.reduceat(eta_h, starts)
            rows = np.flatnonzero(_lt(arith, best_eta, eta, scale))
            if len(rows):
                policy = policy.copy()
                policy[rows] = _argbest(g, rows, eta_h, best_eta)
                continue
            eta_rep = np.repeat(eta, deg)
            same = _le(arith, eta_h, eta_rep, scale) & _le(arith, eta_rep, eta_h, scale)
            cand[~same] = INF
        # 2. bias improvement among successors with the same mean:
        #    min_u l(x, u) + x(f(x, u)) - eta(x) < x(x)
        best = np.minimum.reduceat(cand, starts)
        rows = np.flatnonzero(_lt(arith, best - eta, x, scale))
        if not len(rows):
            return eta, x, policy, it
        policy = policy.copy()
        policy[rows] = _argbest(g, rows, cand, best)


def _argbest(g: _Graph, rows: np.ndarray, values: np.ndarray, best: np.ndarray) -> np.ndarray:
    """Per row of ``rows``: the first-listed local transition whose value ties with ``best[row]``."""
    bound = g.arith.tie_bound(best[rows])
    if g.uniform:  # every state has the same number d of transitions: 2-D fast path
        d = g.indptr[1] - g.indptr[0]
        tied = np.asarray(values.reshape(-1, d)[rows] <= bound[:, None], dtype=bool)
        return g.indptr[rows] + tied.argmax(axis=1)
    deg = np.diff(g.indptr)[rows]
    pos = _segments(g.indptr, rows)
    rowid = np.repeat(np.arange(len(rows)), deg)
    tied = np.flatnonzero(np.asarray(values[pos] <= bound[rowid], dtype=bool))
    r = rowid[tied]
    first = np.flatnonzero(np.concatenate(([True], r[1:] != r[:-1])))
    return pos[tied[first]]


def _all_equal(a: np.ndarray) -> bool:
    return bool(np.all(a == a[0])) if len(a) else True


def _classes(arith: Arithmetic, eta: np.ndarray, scale: float = 0.0) -> np.ndarray:
    """Rank per state of its ``eta`` among the distinct values (float: merged within Howard's tolerance)."""
    if arith.exact:
        rank = {v: i for i, v in enumerate(sorted(set(eta.tolist())))}
        return np.array([rank[v] for v in eta.tolist()], dtype=np.intp)
    vals = np.unique(eta)
    cls = np.concatenate(([0], np.cumsum(_lt(arith, vals[:-1], vals[1:], scale))))
    return cls[np.searchsorted(vals, eta)]


def _howard_potential(g: _Graph, eta, x, lstar):
    """A potential valid for ``l*`` on every transition, from Howard's result.

    Within a class of equal ``eta`` the potential is ``-x``; classes of higher
    ``eta`` (only reachable forwards) are shifted down by ``K`` per rank, with
    ``K`` the least shift that makes every cross-class reduced cost ``>= 0``.
    """
    arith = g.arith
    lam = -x
    rank = _classes(arith, eta, _scale(g))
    if rank.max() > 0:
        cross = rank[g.tails] != rank[g.heads]
        need = -(g.costs[cross] - lstar + lam[g.tails[cross]] - lam[g.heads[cross]])
        K = max(need.max(), 0) if len(need) else 0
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
    mean_cost : Fraction or float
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
    mean_cost: object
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
    Howard: each iteration evaluates the policy by pointer doubling
    (``O(n log n)``) and improves it with a few vectorised passes over the ``E``
    transitions; the number of iterations is small in practice (see
    ``benchmarks/bench_orbit.py``). Karp: ``3 n`` vectorised steps of ``O(E)``.
    See the module docstring for the tie rule and the phase convention.

    Examples
    --------
    >>> from finite_empc.models import motivating_example
    >>> orb = optimal_orbit(motivating_example())
    >>> orb.mean_cost, orb.period, orb.pairs, orb.unique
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
    return _certified_orbit(g, lstar, lam, method, iterations)


def _scale(g: _Graph) -> float:
    """``max |l|`` over the graph's transitions (float mode's round-off scale)."""
    return 0.0 if g.arith.exact or not len(g.costs) else float(np.abs(g.costs).max())


def _le(arith: Arithmetic, a, b, scale: float) -> np.ndarray:
    """Elementwise ``a <= b`` up to ``atol + rtol (|a| + scale)`` (exact: plain ``<=``)."""
    return ~_lt(arith, b, a, scale) if not arith.exact else np.asarray(a <= b, dtype=bool)


def _check_certificate(g: _Graph, lstar, lam, what: str):
    """Raise unless ``l - l* + lambda(x) - lambda(f(x, u)) >= 0`` on every transition of ``g``.

    Float mode: ``>= -(atol + rtol (|l* + lambda(f(x, u))| + max |l|))``.
    """
    arith = g.arith
    ok = _le(arith, lstar + lam[g.heads], g.costs + lam[g.tails], _scale(g))
    if not ok.all():
        k = int(np.flatnonzero(~ok)[0])
        s = g.system
        p = g.positions[k]
        raise RuntimeError(
            f"{what}: certificate failed at transition ({s.states[s.tails[p]]!r}, {s.inputs[p]!r}): reduced cost "
            f"{g.costs[k] - lstar + lam[g.tails[k]] - lam[g.heads[k]]!r} < 0")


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
    v = int(np.flatnonzero(alive)[0])
    seen = {}
    walk = []
    while v not in seen:
        seen[v] = len(walk)
        e = int(first[v])
        walk.append(e)
        v = int(g.heads[e])
    cyc = walk[seen[v]:]
    # rotate to the lowest-index state
    k = int(np.argmin([g.tails[e] for e in cyc]))
    cyc = cyc[k:] + cyc[:k]
    indeg = np.bincount(g.heads[inside], minlength=n)
    outdeg = np.bincount(g.tails[inside], minlength=n)
    unique = bool(int(alive.sum()) == len(cyc) and np.all(indeg[alive] == 1) and np.all(outdeg[alive] == 1))
    return cyc, unique


def _certified_orbit(g: _Graph, lstar, lam, method: str, iterations: int) -> Orbit:
    arith, s = g.arith, g.system
    _check_certificate(g, lstar, lam, f"optimal_orbit(method={method!r})")
    crit_local = _le(arith, g.costs + lam[g.tails], lstar + lam[g.heads], _scale(g))
    cyc, unique = _core_cycle(g, crit_local)
    if cyc is None:
        raise RuntimeError(f"optimal_orbit(method={method!r}): the critical subgraph has no cycle")
    pos = [int(g.positions[e]) for e in cyc]
    total = sum((s.costs[p] for p in pos), arith.zeros(1)[0])
    mean = _div(arith, total, len(pos))
    if arith.exact and mean != lstar:
        raise RuntimeError(f"optimal_orbit(method={method!r}): returned cycle has mean {mean} != l* = {lstar}")
    states = tuple(s.states[s.tails[p]] for p in pos)
    critical = np.zeros(s.n_transitions, dtype=bool)
    critical[g.positions[crit_local]] = True
    critical.setflags(write=False)
    considered = np.zeros(s.n_states, dtype=bool)
    considered[g.states] = True
    considered.setflags(write=False)
    potential = {s.states[i]: arith.output(v) for i, v in zip(g.states.tolist(), lam)}
    return Orbit(states=states, inputs=tuple(s.inputs[p] for p in pos), positions=tuple(pos),
                 mean_cost=arith.output(mean), period=len(pos), minimal=len(set(states)) == len(states),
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
    """

    periods: np.ndarray = field(compare=False)
    mean_costs: np.ndarray = field(compare=False)
    walks: list = field(compare=False)
    positions: list = field(compare=False)

    def mean_cost(self, p: int):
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
        return int(next(i for i in finite if self.mean_costs[i] == m)) + 1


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
    so the walks from ``s`` only visit states ``>= s``. Pruning: with the
    reduced costs ``r = l - l* + lambda(x) - lambda(f(x, u)) >= 0`` of the
    optimal orbit's certificate, a closed walk of reduced cost ``<= T`` uses
    only transitions with ``r <= T``; the DP runs first on those (``T`` = the
    2 %, 10 %, 30 % quantiles of ``r``, then all transitions), restricted to
    states with a successor and a predecessor among them, and keeps the
    answer for each ``p`` whose best walk has reduced cost ``<= T`` (then it is
    exact). Cost per round ``O(P S_T E_T / 2)`` elementary operations for the
    ``S_T`` states and ``E_T`` transitions kept (``S``, ``E`` in the worst
    case: ``P`` steps of a ``(chunk x E_T)`` gather and segment minimum),
    memory ``O(chunk E_T)`` with ``chunk E_T <= 2^21`` (16 MB of float64).
    Each reported walk is rebuilt by a single-start DP (``O(p E)`` time,
    ``O(p S)`` memory). Exact on exact systems (object arrays: slower by a
    large constant). Measured timings: ``docs/orbits.md``.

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
    lstar = arith.number(orb.mean_cost, "l*")
    lam = arith.zeros(system.n_states)
    cons = np.flatnonzero(orb.considered)
    lam[cons] = [arith.number(orb.potential[system.states[i]], "potential") for i in cons.tolist()]
    ok = orb.considered[system.tails] & orb.considered[system.heads]
    red = np.empty(system.n_transitions, dtype=arith.dtype)
    red[...] = INF
    red[ok] = (system.costs - lstar + lam[system.tails] - lam[system.heads])[ok]
    finite_red = red[ok]
    levels = sorted(set(np.quantile(np.asarray(finite_red, dtype=float), [0.02, 0.1, 0.3]).tolist()))
    thresholds = [t for t in levels if t < float(finite_red.max())] + [INF]
    todo = np.ones(P, dtype=bool)
    for T in thresholds:
        keep = ok & (np.asarray(red <= T, dtype=bool) if T != INF else ok)
        pos = np.flatnonzero(keep)
        Pmax = int(np.flatnonzero(todo).max()) + 1
        tot, start = _closed_walk_dp(system, pos, Pmax)
        for k in np.flatnonzero(todo[:Pmax]).tolist():
            if tot[k] == INF:
                if T == INF:
                    todo[k] = False
                continue
            if T != INF and not np.asarray(arith.is_tied(tot[k] - lstar * (k + 1), T), dtype=bool):
                continue  # a cheaper walk might use a transition above the threshold
            means[k] = _div(arith, tot[k], k + 1)
            todo[k] = False
            walk = _walk_from(system, pos, int(start[k]), k + 1)
            positions[k] = tuple(walk)
            walks[k] = (tuple(system.states[system.tails[q]] for q in walk), tuple(system.inputs[q] for q in walk))
        if not todo.any():
            break
    return OrbitCosts(periods=np.arange(1, P + 1), mean_costs=arith.output_array(means), walks=walks,
                      positions=positions)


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
    s0 = 0
    while s0 < N:
        keep = (p_src >= s0) & (p_dst >= s0)
        src, dst, c = p_src[keep] - s0, p_dst[keep] - s0, p_cost[keep]
        m = N - s0
        E = len(src)
        if E == 0:
            break
        b = max(1, min(m, (1 << 21) // E, max(32, N // 8)))
        heads_with = np.flatnonzero(np.bincount(dst, minlength=m))
        seg = np.searchsorted(dst, heads_with)
        rows = np.arange(b)
        D = np.empty((b, m), dtype=arith.dtype)
        D[...] = INF
        D[rows, rows] = 0
        below = np.arange(m)[None, :] < rows[:, None]
        for k in range(P):
            cand = D[:, src] + c[None, :]
            Dn = np.empty((b, m), dtype=arith.dtype)
            Dn[...] = INF
            Dn[:, heads_with] = np.minimum.reduceat(cand, seg, axis=1)
            Dn[below] = INF
            D = Dn
            diag = D[rows, rows]
            i = int(np.argmin(diag)) if not arith.exact else min(range(b), key=lambda r: (diag[r], r))
            if diag[i] != INF and (best[k] == INF or _lt(arith, np.asarray([diag[i]], dtype=arith.dtype),
                                                         np.asarray([best[k]], dtype=arith.dtype))[0]):
                best[k] = diag[i]
                best_start[k] = nodes[s0 + i]
        s0 += b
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
