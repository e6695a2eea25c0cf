"""Least closed walks of every length ``p = 1..P``: the kernel of :func:`~finite_empc.orbits.orbit_costs` (private).

:func:`least_closed_walks` returns, for ``p = 1..P``, the least mean cost
``l^p(Pi^p)`` of a closed walk of exactly ``p`` transitions (the paper's Fig.
'optimal_period_length': the best feasible ``p``-periodic orbit, Definition
'Optimal periodic orbit') and one such walk as CSR positions.

**Decomposition.** Every closed walk is counted at its lowest-index state
``s``: it is a walk from ``s`` back to ``s`` inside ``G_s``, the states
``>= s`` of the considered part (states with a successor and a predecessor).
Per start ``s`` a (min,+) DP over walk lengths ``k = 1..P`` gives ``F_k(s,
v)``, the least total cost of a walk of ``k`` transitions from ``s`` to ``v``
in ``G_s`` (raw costs summed left to right from ``s``, as the reference DP
does); ``F_p(s, s)`` is the least closed walk of length ``p`` with lowest state
``s``.

**Branch and bound.** With the certified ``l*`` and potential ``lambda`` of
:func:`~finite_empc.orbits.optimal_orbit`, every transition has reduced cost
``r = l - l* + lambda(x) - lambda(f(x, u)) >= 0`` (eq. (rot_cost)) and a
closed walk of length ``p`` costs ``p l* + R`` with ``R`` its reduced cost.
``U_p`` is the reduced cost of the best closed walk of length ``p`` found so
far: first the closed walks through the optimal orbit's lowest state (one dense
single-column DP of ``P`` steps; ``U_p = 0`` for the multiples of ``p*``), then
every DP that closes a walk lowers it. A DP entry ``(s, v)`` after ``k`` steps,
with reduced prefix ``R_k = F_k - k l* + lambda(s) - lambda(v)``, is kept only
if some length ``p > k`` can still be reached within ``U_p``: ``R_k +
LB(v -> s, p - k) <= U_p + slack``, with ``LB`` the residue-landmark and cut
bounds of :mod:`finite_empc.orbits._walk_bounds` (a walk of length ``p``
through ``s`` costs at least the shortest reduced round trip through ``s``
whose length has the residue of ``p`` modulo the orbit's period; inside the
cut ``G_c`` that holds ``s``, ``p (l*_c - l*)`` plus the round trip with the
cut's own reduced costs). The same
bound at ``v = s`` decides which lengths a start can still improve; a start
with none is skipped, and its DP stops at the largest.

**Vectorised passes, shared work.** One DP serves all lengths ``1..P``.
Blocks of up to ``MAX_BLOCK`` consecutive start states run in one pass: the
entries ``(start, state)`` are a sparse frontier, expanded along the CSR rows
in chunks of ``CHUNK`` transitions and reduced by ``np.minimum.at`` into a
``(block x n)`` scratch array; the pair bounds are computed once per pair and
cached for the block. Before the blocks, per length the start with the least
start bound runs alone (it finds a near-optimal walk early, which tightens
``U``). No Python loop runs per transition or per entry.

**Which walk is returned.** Per length the least total; among starts with
equal totals the lowest; the walk is traced from that start backwards, taking
at each step the first-listed transition whose candidate value ties with the
least one (float mode: within the system's tie tolerance ``atol + rtol |x|``).

**Exactness.** ``U_p`` is always the reduced cost of an actual walk, so it is
``>=`` the least one, and the bounds never exceed the true remaining cost: an
entry is dropped only if every completion costs more than ``U_p + slack``. So
the least walk is kept, with its exact total (exact mode: int/Fraction object
arrays, ``slack = 0``, the same code). Float mode: ``slack = (P + 3)`` tie
tolerances plus a round-off margin (``64 eps`` times the magnitudes of ``P l``,
``lambda`` and the landmark distances, plus ``(P + n)`` times the largest
certificate violation), so every walk within the tie tolerance of the least is
kept and the least float total is the reference DP's up to round-off.

**Cost.** Bounds: at most ``MAX_CUTS`` calls of ``optimal_orbit`` on
subsystems, two label-correcting searches per cut on the lifted graph (``O(q
M)`` per pass, the nodes near the least label first), ``P`` dense steps for
the seed walks. Search: the out-transitions of the
surviving frontiers over all steps, plus ``O(q^2)`` per cached (start, state)
pair; at worst (nothing pruned) ``O(P n M)`` like the reference DP. Memory: the
considered part's CSR arrays (shared with the system when nothing is pruned),
the reduced costs, a reverse CSR, ``2 q n`` landmark distances per cut, per
block ``MAX_BLOCK n (2 q + 3)`` cells, candidate chunks of ``CHUNK`` transitions: a few
copies of the CSR arrays. Measured: ``benchmarks/bench_orbit.py --costs``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from ..system import FiniteSystem
from ._walk_bounds import _cut_landmarks, _Cuts, _Local, _residues
from ._walk_search import _EPS, INF, _hub_bounds, _Search, _search_all
from .orbit import optimal_orbit

__all__ = ["ClosedWalks", "least_closed_walks"]


@dataclass(frozen=True)
class ClosedWalks:
    """What :func:`least_closed_walks` returns (indexed by ``p - 1``).

    Attributes
    ----------
    mean_costs : ndarray
        Least mean cost of a closed walk of length exactly ``p`` (object array
        of ``Fraction``/``inf`` in exact mode, float64 otherwise).
    positions : list
        Per ``p``: tuple of the CSR positions of one such walk (starting at its
        lowest-index state), or ``None``.
    tolerance : float
        Float mode: ``atol + rtol |m| + 8 eps max |l|`` with ``m`` the least
        finite mean cost; 0 in exact mode.
    stats : dict
        Work counters and timings (for benchmarks; not part of the result).
    """

    mean_costs: np.ndarray
    positions: list
    tolerance: float = 0.0
    stats: dict = field(default_factory=dict, compare=False, repr=False)


def least_closed_walks(system: FiniteSystem, max_period: int, *, orbit=None, progress=None) -> ClosedWalks:
    """Least mean cost and one least walk of every closed-walk length ``p = 1..P`` (see the module docstring).

    Parameters
    ----------
    system : FiniteSystem
    max_period : int
        ``P >= 1`` (checked by the caller, :func:`~finite_empc.orbits.orbit_costs`).
    orbit : Orbit, optional
        ``optimal_orbit(system)`` if already computed (its ``l*``, potential and
        considered states are used).
    progress : callable, optional
        Called as ``progress(message)`` after the bounds and every few blocks
        of start states (for long runs).

    Returns
    -------
    ClosedWalks
    """
    P = int(max_period)
    arith = system.arithmetic
    t0 = time.perf_counter()
    stats = {}
    none = ClosedWalks(mean_costs=arith.output_array(arith.full_inf(P)), positions=[None] * P, stats=stats)
    if orbit is None:
        try:
            orbit = optimal_orbit(system)
        except ValueError:  # no cycle at all: no closed walk of any length
            return none
    stats["t_orbit"] = time.perf_counter() - t0
    g = _Local(system, orbit)
    stats["states"], stats["transitions"] = g.N, g.M
    if g.N == 0:
        return none
    t = time.perf_counter()
    cyc = np.searchsorted(g.states, system.tails[np.asarray(orbit.positions, dtype=np.intp)])
    q = _residues(len(orbit.positions))
    cuts = _Cuts(g, int(cyc.min()))
    db, df, lw = _cut_landmarks(g, cuts, q)
    landmarks = [cuts.landmark[0]]
    stats["t_bounds"] = time.perf_counter() - t
    stats.update(cuts=len(cuts.starts), landmarks=len(cuts.starts), residues=q, landmark_work=lw)
    t = time.perf_counter()
    search = _Search(g, P, cuts, db, df, q)
    stats["hub_work"] = _hub_bounds(search, landmarks[:1])
    if progress is not None:
        progress(f"bounds ready ({time.perf_counter() - t0:.1f} s): {g.N} states, {g.M} transitions, "
                 f"{len(cuts.starts)} cuts, {len(landmarks)} landmarks, residues mod {q}")
    search.best[:] = INF       # the hub walks only seed U; the totals come from the lowest-start search
    search.best_start[:] = -1
    _search_all(search, np.arange(g.N), progress)
    stats["t_search"] = time.perf_counter() - t
    t = time.perf_counter()
    means = arith.full_inf(P)
    positions = [None] * P
    groups = {}
    for p in range(1, P + 1):
        if search.best[p] != INF:
            groups.setdefault(int(search.best_start[p]), []).append(p)
            means[p - 1] = (Fraction(search.best[p]) / p) if arith.exact else search.best[p] / p
    for st, ps in groups.items():
        for p, w in search.trace(st, ps, search.best).items():
            positions[p - 1] = tuple(int(x) for x in g.position(np.asarray(w, dtype=np.intp)))
    stats["t_trace"] = time.perf_counter() - t
    stats.update(search.work)
    tol = 0.0
    if not arith.exact:
        fin = means[np.isfinite(means)]
        m = float(fin.min()) if len(fin) else 0.0
        tol = arith.atol + arith.rtol * abs(m) + 8 * _EPS * g.scale
    stats["t_total"] = time.perf_counter() - t0
    return ClosedWalks(mean_costs=arith.output_array(means), positions=positions, tolerance=tol, stats=stats)
