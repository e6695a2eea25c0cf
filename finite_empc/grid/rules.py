"""The transition rules that turn a grid into a :class:`~finite_empc.grid.GriddedSystem`.

* :func:`inner_linear_system` (rule *inner*): ``x -> y`` for every grid point
  ``y`` reachable by ``x+ = A x + B u`` with an admissible input; every grid
  cycle is a feasible orbit, ``l*_grid >= l*``.
* :func:`input_grid_system` (rule *input grid*): every grid state times every
  input point, the next state snapped to the grid; an approximation without a
  bound.
* :func:`prune_dead_ends`: the viability kernel (states with an infinite
  feasible trajectory), which both rules keep.

See :mod:`finite_empc.grid` for what each rule guarantees.
"""

from __future__ import annotations

import numpy as np

from .._csr import prune
from ..arithmetic import DEFAULT_ATOL, DEFAULT_RTOL, Arithmetic
from ..system import FiniteSystem
from .axes import Grid
from .gridded import GriddedSystem, GridModel

__all__ = ["inner_linear_system", "input_grid_system", "prune_dead_ends"]

#: Default number of candidate transitions handled per chunk while building.
CHUNK = 1_000_000
#: Above this many transitions the (valid by construction) arrays skip from_arrays' copies.
DIRECT_ABOVE = 20_000_000


def _as_box(lo, hi, d, what):
    lo = np.broadcast_to(np.asarray(lo, dtype=float), (d,)).copy()
    hi = np.broadcast_to(np.asarray(hi, dtype=float), (d,)).copy()
    if np.any(lo > hi):
        raise ValueError(f"{what} box: expected lo <= hi, got lo={lo}, hi={hi}")
    return lo, hi


def prune_dead_ends(n: int, source: np.ndarray, target: np.ndarray):
    """Remove states without successor, repeatedly (the viability kernel of the graph).

    Returns ``(alive, keep)``: a bool mask over the ``n`` states that remain,
    and a bool mask over the transitions between remaining states. ``O(E)``
    work in total (a state is removed once its successor count drops to zero;
    the kernel :func:`finite_empc._csr.prune`), not one pass over all
    transitions per round.

    Examples
    --------
    >>> alive, keep = prune_dead_ends(3, np.array([0, 1, 1]), np.array([1, 1, 2]))
    >>> alive.tolist(), keep.tolist()
    ([True, True, False], [True, True, False])
    """
    alive, _ = prune(n, source, target, np.ones(n, dtype=bool))
    return alive, alive[source] & alive[target]


def _finish(grid, source, target, cost_fn, state_cost, input_labels, rule, model: GridModel, atol, rtol,
            input_points=None, spacing=None):
    n_grid = grid.size
    if len(source) == 0:
        raise ValueError("the grid has no admissible transition: refine the grid or relax the boxes")
    alive, keep = prune_dead_ends(n_grid, source, target)
    if not keep.any():
        raise ValueError("every grid state is a dead end after pruning: no infinite feasible trajectory on this grid")
    grid_index = np.flatnonzero(alive)
    if not keep.all():
        source = source[keep]
        target = target[keep]
        if input_labels is not None:
            input_labels = input_labels[keep]
    del keep
    if len(grid_index) < n_grid:
        new = np.full(n_grid, -1, dtype=np.int32)
        new[grid_index] = np.arange(len(grid_index), dtype=np.int32)
        source = new[source]
        target = new[target]
        del new
    coords = grid.points(grid_index)
    if state_cost is not None:
        sc = np.asarray(state_cost(coords), dtype=float).reshape(len(coords))
        costs = sc[source]
    else:
        sc = None
        costs = np.empty(len(source), dtype=float)
        for lo in range(0, len(source), CHUNK):
            s, t = source[lo:lo + CHUNK], target[lo:lo + CHUNK]
            if rule == "inner":
                u = model.required_input(coords[s], coords[t])
            else:
                u = input_points[input_labels[lo:lo + CHUNK]]
            costs[lo:lo + CHUNK] = np.asarray(cost_fn(coords[s], u), dtype=float).reshape(len(s))
    if not np.all(np.isfinite(costs)):
        k = int(np.flatnonzero(~np.isfinite(costs))[0])
        raise ValueError(f"the cost of transition {source[k]} -> {target[k]} (state {coords[source[k]]} to "
                         f"{coords[target[k]]}) is {costs[k]}; expected a finite real number")
    if len(source) <= DIRECT_ABOVE:
        # validated (and copied) by from_arrays, then handed to the constructor as they are
        base = FiniteSystem.from_arrays(source, target, costs, input=input_labels, n_states=len(grid_index),
                                        exact=False, atol=atol, rtol=rtol)
        states, source, target, costs, inputs, arith = (base.states, base.tails, base.heads, base.costs, base.inputs,
                                                        base.arithmetic)
        del base
    else:
        # Huge grids: from_arrays would copy the three arrays (its defensive copies double the peak
        # memory). They are valid by construction -- indices in range, sources sorted, (state, input)
        # pairs strictly increasing within a row, costs finite (checked above) -- and owned by nobody
        # else, so they go to the constructor directly; tests check both paths give the same system.
        states, inputs = range(len(grid_index)), (target if input_labels is None else input_labels)
        arith = Arithmetic(False, atol, rtol)
    return GriddedSystem(states, source, target, costs, inputs, arith, points=coords, grid=grid,
                         grid_index=grid_index, rule=rule, model=model, state_costs=sc, input_points=input_points,
                         spacing=spacing)


def _check_costs(cost, state_cost):
    if (cost is None) == (state_cost is None):
        raise ValueError("give exactly one of cost=(x, u) -> l and state_cost=(x) -> l")
    for name, fn in (("cost", cost), ("state_cost", state_cost)):
        if fn is not None and not callable(fn):
            raise TypeError(f"{name}: expected a vectorised callable, got {type(fn).__name__}")


def inner_linear_system(grid: Grid, A, B, *, input_lo, input_hi, cost=None, state_cost=None,
                        admissible=None, tol: float = 1e-9, atol: float = DEFAULT_ATOL,
                        rtol: float = DEFAULT_RTOL, chunk: int = CHUNK, spacing=None) -> GriddedSystem:
    """Rule *inner*: grid transitions ``x -> y`` of ``x+ = A x + B u`` with admissible ``u``.

    For every grid state ``x`` and every grid point ``y`` the required input is
    ``u = B^{-1}(y - A x)``; the transition exists iff
    ``input_lo - tol <= u <= input_hi + tol`` componentwise and
    ``admissible(x, u)`` (if given) holds. Candidates ``y`` are enumerated,
    vectorised, only over the bounding box of ``A x + B [input_lo, input_hi]``.
    Within a state's row the transitions are listed in grid order of ``y``
    (the first-listed rule thus prefers the lower grid index).

    **Guarantee.** Every transition is a move of the continuous system with an
    input in the (``tol``-relaxed) input box, between states of the state box
    (the grid lies in it), so every grid cycle is a feasible periodic orbit and
    ``l*_grid >= l*``.

    Parameters
    ----------
    grid : Grid
        The states (its points should lie in the state box).
    A, B : array_like, shape (d, d)
        Dynamics; ``B`` must be invertible.
    input_lo, input_hi : array_like, shape (d,) or scalar
        Input box.
    cost : callable ``(x, u) -> l``, optional
        Vectorised over rows (``x``, ``u`` of shape ``(m, d)``); per transition.
    state_cost : callable ``x -> l``, optional
        Vectorised; for costs that depend only on the state (evaluated once per
        state). Give exactly one of ``cost`` and ``state_cost``.
    admissible : callable ``(x, u) -> bool array``, optional
        Extra constraint on pairs (e.g. ``5 x**0.34 - u > 0``).
    tol : float
        Absolute tolerance on the input bounds (default ``1e-9``), so that
        inputs exactly on the box (e.g. a steady state at a corner) survive
        rounding.
    atol, rtol : float
        Tie tolerance of the resulting float-mode system.
    chunk : int
        Candidate transitions handled at once (memory bound of the build).
    spacing : sequence of float, optional
        The per-axis spacings the grid's axes were made with, recorded as
        :attr:`GriddedSystem.spacing` (not used by the build).

    Returns
    -------
    GriddedSystem
        Labels ``0..n-1``; input label of a transition = label of its next state;
        ``system.model`` is the continuous problem (a :class:`GridModel` with ``A``, ``B``).

    Raises
    ------
    ValueError
        Wrong shapes, singular ``B``, no admissible transition, or a cost that
        is not finite.

    Examples
    --------
    ``x+ = u`` on ``{0, 1, 2}`` with ``u in [0, 2]``, ``u <= x + 1``, cost ``x``:

    >>> g = Grid.from_axes([0.0, 1.0, 2.0])
    >>> s = inner_linear_system(g, [[0.0]], [[1.0]], input_lo=0, input_hi=2, state_cost=lambda x: x[:, 0],
    ...                         admissible=lambda x, u: u[:, 0] <= x[:, 0] + 1)
    >>> [(x, y) for x, _, y, _ in s.transitions]
    [(0, 0), (0, 1), (1, 0), (1, 1), (1, 2), (2, 0), (2, 1), (2, 2)]
    """
    _check_costs(cost, state_cost)
    d = grid.dim
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    if A.shape != (d, d) or B.shape != (d, d):
        raise ValueError(f"A and B must have shape ({d}, {d}) for a {d}-dimensional grid, got {A.shape} and {B.shape}")
    if abs(np.linalg.det(B)) < 1e-14 * max(1.0, np.abs(B).max() ** d):
        raise ValueError("B is singular: the inner rule needs the input to be recoverable from the next state")
    Binv = np.linalg.inv(B)
    ulo, uhi = _as_box(input_lo, input_hi, d, "input")
    if not tol >= 0:
        raise ValueError(f"tol={tol!r}: expected >= 0")
    centre = B @ ((ulo + uhi) / 2)
    half = np.abs(B) @ ((uhi - ulo) / 2) + np.abs(B) @ np.full(d, tol)
    shape = np.array(grid.shape)
    strides = np.ones(d, dtype=np.int64)
    for j in range(d - 2, -1, -1):
        strides[j] = strides[j + 1] * shape[j + 1]
    n_grid = grid.size
    pts = grid.points()
    src_parts, tgt_parts = [], []
    start = 0
    block = max(1, min(n_grid, 65536))
    while start < n_grid:
        stop = min(n_grid, start + block)
        xs = pts[start:stop]
        ax = xs @ A.T + centre
        shift = xs @ (Binv @ A).T  # u = B^{-1} y - B^{-1} A x
        lo_idx = np.empty((stop - start, d), dtype=np.int64)
        cnt = np.empty((stop - start, d), dtype=np.int64)
        for j, a in enumerate(grid.axes):
            l_ = np.searchsorted(a, ax[:, j] - half[j] - 1e-12, side="left")
            h_ = np.searchsorted(a, ax[:, j] + half[j] + 1e-12, side="right")
            lo_idx[:, j] = l_
            cnt[:, j] = np.maximum(h_ - l_, 0)
        total = np.prod(cnt, axis=1)
        # split this block into sub-chunks of about `chunk` candidates
        csum = np.concatenate([[0], np.cumsum(total)])
        a0 = 0
        while a0 < len(total):
            a1 = int(np.searchsorted(csum, csum[a0] + chunk, side="right")) - 1
            a1 = min(max(a1, a0 + 1), len(total))
            tot = total[a0:a1]
            m = int(tot.sum())
            if m == 0:
                a0 = a1
                continue
            owner = np.repeat(np.arange(start + a0, start + a1, dtype=np.int32), tot)
            rem = np.arange(m, dtype=np.int64) - np.repeat(np.cumsum(tot) - tot, tot)
            flat = np.zeros(m, dtype=np.int64)
            ys = [None] * d
            for j in range(d - 1, -1, -1):
                if j > 0:
                    c = np.repeat(cnt[a0:a1, j], tot)
                    ij = np.repeat(lo_idx[a0:a1, j], tot) + rem % c
                    rem //= c
                else:
                    ij = np.repeat(lo_idx[a0:a1, j], tot) + rem
                flat += ij * strides[j]
                ys[j] = grid.axes[j][ij]
            ok = np.ones(m, dtype=bool)
            us = []
            for i in range(d):
                ui = np.repeat(-shift[a0:a1, i], tot)
                for j in range(d):
                    if Binv[i, j] != 0:
                        ui += Binv[i, j] * ys[j]
                ok &= (ui >= ulo[i] - tol) & (ui <= uhi[i] + tol)
                us.append(ui)
            if admissible is not None:
                xo = xs[owner - start]
                ok &= np.asarray(admissible(xo, np.stack(us, axis=1)), dtype=bool).reshape(m)
            src_parts.append(owner[ok])
            tgt_parts.append(flat[ok].astype(np.int32))
            del owner, flat, ys, us, ok, rem
            a0 = a1
        start = stop

    def f(x, u):
        return x @ A.T + u @ B.T

    model = GridModel(f=f, cost=cost if cost is not None else (lambda x, u: state_cost(x)),
                      state_lo=[a[0] for a in grid.axes], state_hi=[a[-1] for a in grid.axes], input_lo=ulo,
                      input_hi=uhi, admissible=admissible, A=A, B=B, tol=tol)
    # the index arrays are handed over without a reference left here, so _finish can free them as it goes
    return _finish(grid, _pop_concat(src_parts), _pop_concat(tgt_parts), cost, state_cost, None, "inner", model,
                   atol, rtol, spacing=spacing)


def _pop_concat(parts: list) -> np.ndarray:
    """Concatenate int32 chunks and empty the list (so the chunks are freed at once)."""
    out = np.concatenate(parts) if parts else np.empty(0, np.int32)
    parts.clear()
    return out


def input_grid_system(grid: Grid, f, input_points, *, cost=None, state_cost=None, admissible=None,
                      state_lo=None, state_hi=None, atol: float = DEFAULT_ATOL, rtol: float = DEFAULT_RTOL,
                      chunk: int = CHUNK, spacing=None) -> GriddedSystem:
    """Rule *input grid*: every grid state times every input point, next state snapped to the grid.

    For each grid state ``x`` and input point ``u`` (in the given order, which
    is the row order), ``f(x, u)`` is computed (vectorised) and snapped to the
    nearest grid point; the pair is dropped if ``f(x, u)`` lies outside the
    state box ``[state_lo, state_hi]`` (default: the grid's bounding box) or
    ``admissible(x, u)`` is false. **An approximation without an error bound**:
    the snapped grid move is not a move of the continuous system, so
    ``l*_grid`` may lie on either side of ``l*``.

    Parameters
    ----------
    grid : Grid
    f : callable ``(x, u) -> x+``
        Vectorised over rows (arrays of shape ``(m, d)`` and ``(m, d_u)``).
    input_points : array_like, shape (n_u, d_u) or (n_u,)
        The input grid; the input label of a transition is its row index here.
    state_lo, state_hi : array_like, optional
        The state box (default: the grid's bounding box).
    cost, state_cost, admissible, atol, rtol, chunk, spacing
        As in :func:`inner_linear_system`.

    Returns
    -------
    GriddedSystem
        ``system.model`` is the continuous problem (a :class:`GridModel`
        without ``A``, ``B``; its input box is the input grid's bounding box).

    Examples
    --------
    >>> g = Grid.from_axes(np.linspace(0, 1, 5))
    >>> s = input_grid_system(g, lambda x, u: x + u, [-0.3, 0.0, 0.3], cost=lambda x, u: u[:, 0] ** 2)
    >>> [(int(u), y, c) for u, y, c in s.transitions_from(0)]
    [(1, 0, 0.0), (2, 1, 0.09)]
    """
    _check_costs(cost, state_cost)
    if not callable(f):
        raise TypeError(f"f: expected a vectorised callable, got {type(f).__name__}")
    U = np.asarray(input_points, dtype=float)
    if U.ndim == 1:
        U = U[:, None]
    if U.ndim != 2 or len(U) == 0:
        raise ValueError(f"input_points: expected shape (n_u, d_u), got {np.shape(input_points)}")
    d = grid.dim
    slo = np.array([a[0] for a in grid.axes]) if state_lo is None else np.broadcast_to(np.asarray(state_lo, float), (d,))
    shi = np.array([a[-1] for a in grid.axes]) if state_hi is None else np.broadcast_to(np.asarray(state_hi, float), (d,))
    pts = grid.points()
    n_grid, n_u = grid.size, len(U)
    src_parts, tgt_parts, inp_parts = [], [], []
    per = max(1, chunk // n_u)
    for start in range(0, n_grid, per):
        stop = min(n_grid, start + per)
        xs = np.repeat(pts[start:stop], n_u, axis=0)
        us = np.tile(U, (stop - start, 1))
        y = np.asarray(f(xs, us), dtype=float).reshape(len(xs), d)
        ok = np.all(np.isfinite(y) & (y >= slo - 1e-12) & (y <= shi + 1e-12), axis=1)
        if admissible is not None:
            ok &= np.asarray(admissible(xs, us), dtype=bool).reshape(len(xs))
        owner = np.repeat(np.arange(start, stop, dtype=np.int32), n_u)
        src_parts.append(owner[ok])
        tgt_parts.append(grid.nearest(y[ok]).astype(np.int32))
        inp_parts.append(np.tile(np.arange(n_u, dtype=np.int32), stop - start)[ok])
    model = GridModel(f=f, cost=cost if cost is not None else (lambda x, u: state_cost(x)), state_lo=slo,
                      state_hi=shi, input_lo=U.min(axis=0), input_hi=U.max(axis=0), admissible=admissible)
    return _finish(grid, _pop_concat(src_parts), _pop_concat(tgt_parts), cost, state_cost, _pop_concat(inp_parts),
                   "input grid", model, atol, rtol, input_points=U, spacing=spacing)
