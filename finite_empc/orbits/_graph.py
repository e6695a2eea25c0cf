"""The considered part of a system as a compressed graph, the certificate check and the tie rule (private).

Shared by Howard's and Karp's algorithms (:mod:`finite_empc.orbits`) and by
the max-margin storage (:mod:`finite_empc.dissipativity`). Tolerances: see
:mod:`finite_empc.orbits`.
"""

from __future__ import annotations

import math

import numpy as np

from .._csr import (
    rotated,
    _SIZES,
    first_per_row,
    index_dtype,
    prune,
    reachable,
    row_blocks,
    row_pointer,
)
from ..errors import CertificateError
from ..system import FiniteSystem

INF = math.inf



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


class _Graph:
    """The considered part of a system, compressed: every state has a successor.

    When nothing is pruned the graph *shares* the system's arrays (``states``
    and ``positions`` are then ``None``: the identity). The cost of local
    transition ``e`` is ``costs[e] + shift`` plus, at the few local positions
    ``patch[0]``, the values ``patch[1]`` (:func:`storage_function` uses this
    for ``l - l* - m [off orbit]`` without an edge-sized copy).
    All per-transition work goes over row blocks (:func:`_blocks`) of about
    ``block_sizes()['rows']`` transitions (:func:`finite_empc.block_sizes`), so the temporaries stay small.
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
        """Row blocks ``(r0, r1, lo, hi)`` of about ``block_sizes()['rows']`` transitions (rows never split)."""
        if self._blocks is None:
            cuts = row_blocks(self.indptr)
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
        base = reachable(system, system.index(reachable_from))
    alive, rounds = prune(system.n_states, system.tails, system.heads, base)
    return base, alive, rounds


def _compress(system: FiniteSystem, alive: np.ndarray, costs=None) -> _Graph:
    """The graph of the states ``alive``; shares the system's arrays when every state is alive."""
    costs = system.costs if costs is None else costs
    if alive.all():
        return _Graph(system, system.arithmetic, None, None, system.indptr, system.tails, system.heads, costs)
    states = np.flatnonzero(alive)
    it = index_dtype(max(len(states), system.n_transitions))
    loc = np.full(system.n_states, -1, dtype=it)
    loc[states] = np.arange(len(states), dtype=it)
    parts = []
    for lo in range(0, system.n_transitions, _SIZES["sort"]):
        hi = min(lo + _SIZES["sort"], system.n_transitions)
        k = alive[system.tails[lo:hi]] & alive[system.heads[lo:hi]]
        parts.append((np.flatnonzero(k) + lo).astype(it))
    positions = np.concatenate(parts) if parts else np.empty(0, dtype=it)
    tails = loc[system.tails[positions]]
    heads = loc[system.heads[positions]]
    return _Graph(system, system.arithmetic, states, positions, row_pointer(tails, len(states)), tails, heads,
                  costs[positions])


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
    cert_tol = arith.allowance(CERT_ATOL + 2 * g.howard_tol, CERT_RTOL,
                               scale + (float(np.abs(lam).max()) if len(lam) else 0.0))
    crit_tol = arith.allowance(g.howard_tol, 0.0, 0.0)
    crit = np.zeros(len(g.heads), dtype=bool)
    for r0, r1, lo, hi in g.blocks():
        lh = lam.take(g.heads[lo:hi])
        red = rotated(g.block_costs(lo, hi), g.tails[lo:hi], g.heads[lo:hi], lstar, lam)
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
            raise CertificateError(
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
    alive, _ = prune(n, t, h, np.ones(n, dtype=bool))
    alive, _ = prune(n, h, t, alive)
    inside = mask.copy()
    inside[mask] = alive[t] & alive[h]
    if not alive.any():
        return None, False
    first = first_per_row(inside, g.indptr)
    cyc = _cycle_from(g.heads, first, int(np.flatnonzero(alive)[0]))
    # rotate to the lowest-index state
    k = int(np.argmin([g.tails[e] for e in cyc]))
    cyc = cyc[k:] + cyc[:k]
    indeg = np.bincount(g.heads[inside], minlength=n)
    outdeg = np.bincount(g.tails[inside], minlength=n)
    unique = bool(int(alive.sum()) == len(cyc) and np.all(indeg[alive] == 1) and np.all(outdeg[alive] == 1))
    return cyc, unique
