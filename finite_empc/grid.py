"""Gridded continuous systems: box-constrained ``x+ = f(x, u)`` as a :class:`FiniteSystem`.

The paper solves its examples (Example 'Harmonic oscillator', Example
'Economic growth') as continuous nonlinear programs. Here a continuous system
with a state box, an input box and a stage cost is restricted to a finite
grid of states and solved *exactly on the grid* by the rest of the package:
the answer is global on the grid (no local optima) but carries a
discretisation error, which :mod:`finite_empc.refine` measures (local
continuous solves started from the grid's answers).

Grids
-----
A :class:`Grid` is a tensor product of sorted 1-D axes; its points are
numbered in C order (last axis fastest). Axes come from

* :func:`uniform_axis`: a given spacing or point count, optionally aligned so
  that a given point lies exactly on the axis, plus extra points (e.g. the
  box's end points);
* :func:`graded_axis`: geometric spacing around a centre (fine near the
  centre, coarse far from it), plus the end points.

Transition rules (each with what it guarantees)
-----------------------------------------------
* :func:`input_grid_system` (rule *input grid*): every grid state times every
  point of an input grid, the next state ``f(x, u)`` *snapped* to the nearest
  grid point; pairs whose ``f(x, u)`` leaves the state box (by more than half a
  cell) are dropped. Works for any vectorised ``f``; an **approximation without
  a bound**: grid trajectories need not be trajectories of the continuous
  system.
* :func:`inner_linear_system` (rule *inner*): for ``x+ = A x + B u`` with
  invertible ``B`` (``x+ = u`` is ``A = 0, B = I``), a transition ``x -> y`` for
  every grid point ``y`` whose required input ``u = B^{-1}(y - A x)`` lies in the
  input box up to the absolute tolerance ``tol`` (default ``1e-9``) and passes
  an optional extra test ``admissible(x, u)``. **Guarantee:** every transition
  is a feasible move of the continuous system (up to ``tol`` on the input
  bounds), so every grid cycle is a feasible periodic orbit and the grid's
  optimal mean cost is an **upper bound**: ``l*_grid >= l*`` (up to the
  ``tol``-relaxation).

States that have no successor are removed, repeatedly, until every state has
one (the grid's viability kernel), since a dead end has no infinite feasible
trajectory. Construction is vectorised and chunked (``int32`` indices,
``float64`` costs; no Python loop over transitions) and goes through
:meth:`FiniteSystem.from_arrays`.

Labels and coordinates
----------------------
States are labelled ``0..n_states-1`` (integer indices, in grid order); their
coordinates are ``system.points[i]`` (shape ``(n_states, dim)``) and
:meth:`GriddedSystem.locate` returns the label of the state nearest to a point.
Under the inner rule the input label of a transition is the label of its next
state (``x+`` determines ``u``); :meth:`GriddedSystem.input_values` gives the
continuous inputs. Under the input-grid rule the input label is the index of
the input-grid point.

Costs
-----
The :class:`FiniteSystem` stores one cost per transition. Pass
``state_cost(x)`` when the cost depends only on the state (as the oscillator's
``l = x_1^3``): it is evaluated once per state (kept as
:attr:`GriddedSystem.state_costs`) and repeated per transition; otherwise
``cost(x, u)`` is evaluated per transition, vectorised.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .arithmetic import DEFAULT_ATOL, DEFAULT_RTOL, Arithmetic
from .system import FiniteSystem

__all__ = [
    "Grid",
    "uniform_axis",
    "graded_axis",
    "GriddedSystem",
    "inner_linear_system",
    "input_grid_system",
    "prune_dead_ends",
]

#: Default number of candidate transitions handled per chunk while building.
CHUNK = 1_000_000
#: Above this many transitions the (valid by construction) arrays skip from_arrays' copies.
DIRECT_ABOVE = 20_000_000


# ------------------------------------------------------------------ axes and grids
def _merge(points, extra, tol):
    pts = np.concatenate([np.asarray(points, dtype=float), np.asarray(extra, dtype=float).ravel()])
    pts = np.sort(pts)
    if len(pts) > 1:
        keep = np.concatenate([[True], np.diff(pts) > tol])
        pts = pts[keep]
    return pts


def uniform_axis(lo: float, hi: float, *, spacing: float | None = None, num: int | None = None,
                 align: float | None = None, extra=(), include_ends: bool = False) -> np.ndarray:
    """A uniform 1-D axis in ``[lo, hi]``.

    Parameters
    ----------
    lo, hi : float
        Interval, ``lo < hi``.
    spacing : float, optional
        Distance between neighbouring points.
    num : int, optional
        Number of points (``spacing = (hi - lo)/(num - 1)``); give exactly one of
        ``spacing`` and ``num``.
    align : float, optional
        A point that must lie exactly on the axis: points are
        ``align + k spacing`` in ``[lo, hi]``. Default: start at ``lo``.
    extra : sequence of float
        Extra points (inside ``[lo, hi]``) merged in; points closer than
        ``1e-9 spacing`` to another count once.
    include_ends : bool
        Also add ``lo`` and ``hi`` (same as ``extra=(lo, hi)``).

    Returns
    -------
    ndarray
        Sorted points.

    Raises
    ------
    ValueError
        Empty interval, both or none of ``spacing``/``num``, non-positive
        spacing, ``align`` or an extra point outside ``[lo, hi]``.

    Examples
    --------
    >>> uniform_axis(0.0, 1.0, num=3)
    array([0. , 0.5, 1. ])
    >>> uniform_axis(-1.0, 1.0, spacing=0.5, align=0.1, include_ends=True)
    array([-1. , -0.9, -0.4,  0.1,  0.6,  1. ])
    """
    lo, hi = float(lo), float(hi)
    if not lo < hi:
        raise ValueError(f"axis interval [{lo}, {hi}]: expected lo < hi")
    if (spacing is None) == (num is None):
        raise ValueError("uniform_axis: give exactly one of spacing= and num=")
    if num is not None:
        if int(num) != num or num < 2:
            raise ValueError(f"num={num!r}: expected an int >= 2")
        spacing = (hi - lo) / (int(num) - 1)
    spacing = float(spacing)
    if not spacing > 0 or not np.isfinite(spacing):
        raise ValueError(f"spacing={spacing!r}: expected a finite number > 0")
    a = lo if align is None else float(align)
    tol = 1e-9 * spacing
    if not lo - tol <= a <= hi + tol:
        raise ValueError(f"align={align!r} is outside the axis interval [{lo}, {hi}]")
    k_lo = int(np.ceil((lo - a) / spacing - 1e-9))
    k_hi = int(np.floor((hi - a) / spacing + 1e-9))
    pts = a + spacing * np.arange(k_lo, k_hi + 1)
    pts = np.clip(pts, lo, hi)
    extra = list(np.asarray(extra, dtype=float).ravel())
    if include_ends:
        extra += [lo, hi]
    for e in extra:
        if not lo - tol <= e <= hi + tol:
            raise ValueError(f"extra point {e!r} is outside the axis interval [{lo}, {hi}]")
    return _merge(pts, extra, tol)


def graded_axis(lo: float, hi: float, center: float, *, first_step: float, ratio: float,
                extra=()) -> np.ndarray:
    """A 1-D axis with geometric spacing around ``center``, plus ``lo`` and ``hi``.

    The points are ``center +- first_step (ratio**k - 1)/(ratio - 1)``,
    ``k = 0, 1, ...``, inside ``[lo, hi]``: the steps grow by ``ratio`` away from
    the centre, so the relative resolution ``(ratio - 1)`` is the same at every
    distance from the centre.

    Raises
    ------
    ValueError
        ``center`` outside ``[lo, hi]``, ``first_step <= 0`` or ``ratio < 1``.

    Examples
    --------
    >>> graded_axis(0.0, 10.0, 2.0, first_step=1.0, ratio=2.0)
    array([ 0.,  1.,  2.,  3.,  5.,  9., 10.])
    """
    lo, hi, center = float(lo), float(hi), float(center)
    if not lo <= center <= hi:
        raise ValueError(f"center={center!r} is outside the axis interval [{lo}, {hi}]")
    if not first_step > 0:
        raise ValueError(f"first_step={first_step!r}: expected > 0")
    if not ratio >= 1:
        raise ValueError(f"ratio={ratio!r}: expected >= 1")
    span = max(hi - center, center - lo)
    if ratio == 1:
        k = np.arange(0, int(np.ceil(span / first_step)) + 1)
        offsets = first_step * k
    else:
        kmax = int(np.ceil(np.log1p(span * (ratio - 1) / first_step) / np.log(ratio))) + 1
        offsets = first_step * np.expm1(np.arange(kmax + 1) * np.log(ratio)) / (ratio - 1)
    pts = np.concatenate([center - offsets[::-1], center + offsets[1:]])
    pts = pts[(pts >= lo) & (pts <= hi)]
    return _merge(pts, [lo, hi, *np.asarray(extra, dtype=float).ravel()], 1e-15 * max(1.0, abs(center)))


@dataclass(frozen=True, eq=False)
class Grid:
    """A tensor-product grid: the points ``(a_0[i_0], ..., a_{d-1}[i_{d-1}])``.

    Points are numbered in C order (last axis fastest): flat index
    ``ravel_multi_index(i, shape)``.

    Attributes
    ----------
    axes : tuple of ndarray
        Sorted, strictly increasing 1-D axes.

    Examples
    --------
    >>> g = Grid.from_axes([0.0, 1.0], [0.0, 0.5, 1.0])
    >>> g.shape, g.size
    ((2, 3), 6)
    >>> g.points()[4]
    array([1. , 0.5])
    >>> int(g.nearest([0.9, 0.3]))
    4
    """

    axes: tuple

    @classmethod
    def from_axes(cls, *axes) -> "Grid":
        """Build a grid from 1-D axes (each sorted and strictly increasing).

        Raises
        ------
        ValueError
            An empty, non-1-D, non-finite or not strictly increasing axis.
        """
        out = []
        for j, a in enumerate(axes):
            a = np.asarray(a, dtype=float)
            if a.ndim != 1 or len(a) == 0:
                raise ValueError(f"axis {j}: expected a non-empty 1-D array, got shape {a.shape}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"axis {j}: contains a non-finite value")
            if np.any(np.diff(a) <= 0):
                raise ValueError(f"axis {j}: expected strictly increasing points")
            a = a.copy()
            a.setflags(write=False)
            out.append(a)
        if not out:
            raise ValueError("a grid needs at least one axis")
        return cls(tuple(out))

    @property
    def dim(self) -> int:
        return len(self.axes)

    @property
    def shape(self) -> tuple:
        return tuple(len(a) for a in self.axes)

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    def points(self, flat=None) -> np.ndarray:
        """Coordinates of grid points (all, or those with the given flat indices), shape ``(n, dim)``."""
        flat = np.arange(self.size) if flat is None else np.asarray(flat)
        idx = np.unravel_index(flat, self.shape)
        return np.stack([a[i] for a, i in zip(self.axes, idx)], axis=-1)

    def nearest(self, points) -> np.ndarray:
        """Flat index of the grid point nearest to each point (per axis; ties go to the lower point).

        Nearest per axis is nearest in every ``p``-norm on a tensor grid.
        """
        p = np.asarray(points, dtype=float)
        single = p.ndim == 1
        p = np.atleast_2d(p)
        if p.shape[-1] != self.dim:
            raise ValueError(f"point of dimension {p.shape[-1]}: expected dimension {self.dim}")
        idx = [_nearest_on_axis(a, p[:, j]) for j, a in enumerate(self.axes)]
        flat = np.ravel_multi_index(idx, self.shape)
        return flat[0] if single else flat


def _nearest_on_axis(axis: np.ndarray, v: np.ndarray) -> np.ndarray:
    j = np.clip(np.searchsorted(axis, v), 1, max(len(axis) - 1, 1))
    if len(axis) == 1:
        return np.zeros(len(v), dtype=np.intp)
    left = axis[j - 1]
    right = axis[j]
    return np.where(v - left <= right - v, j - 1, j)


# ------------------------------------------------------------------ the system
class GriddedSystem(FiniteSystem):
    """A :class:`FiniteSystem` whose states are grid points.

    Built by :func:`inner_linear_system` or :func:`input_grid_system`.

    Attributes
    ----------
    grid : Grid
        The full grid (before pruning).
    grid_index : ndarray of int, shape (n_states,)
        Flat grid index of each state.
    coordinates : ndarray, shape (n_states, dim)
        Coordinates of each state.
    rule : str
        ``"inner"`` or ``"input grid"``.
    state_costs : ndarray or None
        Per-state costs where the cost depends only on the state.
    model : dict
        The continuous problem: ``f``, ``cost`` (callable ``(x, u)``),
        ``state_lo/hi``, ``input_lo/hi``, ``admissible``, and for the inner rule
        ``A``, ``B``; used by :mod:`finite_empc.refine`.
    """

    def _attach(self, grid, grid_index, rule, state_costs, model, input_points=None):
        self.grid = grid
        self.grid_index = grid_index
        self.rule = rule
        self.state_costs = state_costs
        self.model = model
        self.input_points = input_points
        self._flat_to_state = None
        return self

    def __repr__(self):
        return (f"<GriddedSystem ({self.rule}): {self.n_states} states of a {'x'.join(map(str, self.grid.shape))} grid, "
                f"{self.n_transitions} transitions>")

    def with_tolerance(self, atol: float = DEFAULT_ATOL, rtol: float = DEFAULT_RTOL) -> "GriddedSystem":
        """The same system (sharing its arrays) with another float-mode tie tolerance."""
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new.arithmetic = Arithmetic(self.exact, atol, rtol)
        return new

    def locate(self, point) -> int:
        """Label of the state nearest to ``point`` (Euclidean; the nearest grid point if it is a state).

        Parameters
        ----------
        point : array_like, shape (dim,)

        Returns
        -------
        int
            A state label (index into :attr:`coordinates`).

        Raises
        ------
        ValueError
            If ``point`` has the wrong dimension or is not finite.

        Examples
        --------
        >>> s = inner_linear_system(Grid.from_axes([0.0, 1.0, 2.0]), [[0.0]], [[1.0]], input_lo=[0.0],
        ...                         input_hi=[2.0], state_cost=lambda x: x[:, 0])
        >>> s.locate([1.2]), s.points[s.locate([1.2])]
        (1, array([1.]))
        """
        p = np.asarray(point, dtype=float).ravel()
        if p.shape != (self.grid.dim,):
            raise ValueError(f"point {point!r}: expected {self.grid.dim} coordinates")
        if not np.all(np.isfinite(p)):
            raise ValueError(f"point {point!r}: expected finite coordinates")
        if self._flat_to_state is None:
            m = np.full(self.grid.size, -1, dtype=np.int64)
            m[self.grid_index] = np.arange(self.n_states)
            self._flat_to_state = m
        s = int(self._flat_to_state[self.grid.nearest(p)])
        if s >= 0:
            return s
        return int(np.argmin(np.sum((self.points - p) ** 2, axis=1)))

    def input_values(self, positions=None) -> np.ndarray:
        """Continuous inputs of transitions (all, or at the given CSR positions), shape ``(n, dim_u)``.

        Inner rule: ``u = B^{-1}(y - A x)``; input-grid rule: the input-grid point.
        """
        pos = np.arange(self.n_transitions) if positions is None else np.asarray(positions, dtype=np.intp)
        if self.rule == "input grid":
            return self.input_points[np.asarray(self.inputs)[pos].astype(np.intp)]
        x = self.points[self.tails[pos]]
        y = self.points[self.heads[pos]]
        return _required_input(self.model["A"], self.model["Binv"], x, y)

    def path_inputs(self, states, inputs=None) -> np.ndarray:
        """Continuous inputs along a path of state labels ``x_0..x_n``, shape ``(n, dim_u)``.

        Inner rule: ``u_k = B^{-1}(x_{k+1} - A x_k)`` from consecutive states
        (``inputs`` ignored); input-grid rule: the input-grid points of the
        ``n`` input labels ``inputs`` (required).

        Raises
        ------
        ValueError
            An input-grid system without ``inputs``, or an unknown state.
        """
        idx = np.array([self.index(x) for x in states], dtype=np.intp)
        if self.rule == "input grid":
            if inputs is None:
                raise ValueError("path_inputs: an input-grid system needs the path's input labels")
            return self.input_points[np.asarray(list(inputs), dtype=np.intp)]
        x = self.points[idx]
        return _required_input(self.model["A"], self.model["Binv"], x[:-1], x[1:])

    def input_between(self, x, y) -> np.ndarray:
        """Inner rule: the continuous input moving state ``x`` to state ``y`` (labels)."""
        if self.rule != "inner":
            raise ValueError("input_between needs an inner-rule system (x+ determines u)")
        return self.path_inputs([x, y])[0]


def _required_input(A, Binv, x, y):
    d = Binv.shape[0]
    ax = np.zeros_like(y)
    for i in range(d):
        for j in range(d):
            if A[i, j] != 0:
                ax[:, i] += A[i, j] * x[:, j]
    r = y - ax
    u = np.zeros_like(y)
    for i in range(d):
        for j in range(d):
            if Binv[i, j] != 0:
                u[:, i] += Binv[i, j] * r[:, j]
    return u


def _as_box(lo, hi, d, what):
    lo = np.broadcast_to(np.asarray(lo, dtype=float), (d,)).copy()
    hi = np.broadcast_to(np.asarray(hi, dtype=float), (d,)).copy()
    if np.any(lo > hi):
        raise ValueError(f"{what} box: expected lo <= hi, got lo={lo}, hi={hi}")
    return lo, hi


def prune_dead_ends(n: int, source: np.ndarray, target: np.ndarray):
    """Remove states without successor, repeatedly (the viability kernel of the graph).

    Returns ``(alive, keep)``: a bool mask over the ``n`` states that remain,
    and a bool mask over the transitions between remaining states.

    Examples
    --------
    >>> alive, keep = prune_dead_ends(3, np.array([0, 1, 1]), np.array([1, 1, 2]))
    >>> alive.tolist(), keep.tolist()
    ([True, True, False], [True, True, False])
    """
    alive = np.zeros(n, dtype=bool)
    alive[source] = True
    while True:
        keep = alive[target]
        has = np.zeros(n, dtype=bool)
        has[source[keep]] = True
        has &= alive
        if np.array_equal(has, alive):
            keep &= alive[source]
            return alive, keep
        alive = has


def _finish(cls, grid, source, target, cost_fn, state_cost, input_labels, rule, model, atol, rtol,
            input_points=None, dim_u=None):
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
                u = _required_input(model["A"], model["Binv"], coords[s], coords[t])
            else:
                u = input_points[input_labels[lo:lo + CHUNK]]
            costs[lo:lo + CHUNK] = np.asarray(cost_fn(coords[s], u), dtype=float).reshape(len(s))
    if not np.all(np.isfinite(costs)):
        k = int(np.flatnonzero(~np.isfinite(costs))[0])
        raise ValueError(f"the cost of transition {source[k]} -> {target[k]} (state {coords[source[k]]} to "
                         f"{coords[target[k]]}) is {costs[k]}; expected a finite real number")
    if len(source) <= DIRECT_ABOVE:
        system = cls.from_arrays(source, target, costs, input=input_labels, n_states=len(grid_index),
                                 exact=False, atol=atol, rtol=rtol, points=coords)
    else:
        # Huge grids: from_arrays would copy the three arrays (its defensive copies double the peak
        # memory). They are valid by construction -- indices in range, sources sorted, (state, input)
        # pairs strictly increasing within a row, costs finite (checked above) -- and owned by nobody
        # else, so they go to the constructor directly; tests check both paths give the same system.
        inputs = target if input_labels is None else input_labels
        system = cls(range(len(grid_index)), source, target, costs, inputs, Arithmetic(False, atol, rtol),
                     points=coords)
    return system._attach(grid, grid_index, rule, sc, model, input_points)


def _check_costs(cost, state_cost):
    if (cost is None) == (state_cost is None):
        raise ValueError("give exactly one of cost=(x, u) -> l and state_cost=(x) -> l")
    for name, fn in (("cost", cost), ("state_cost", state_cost)):
        if fn is not None and not callable(fn):
            raise TypeError(f"{name}: expected a vectorised callable, got {type(fn).__name__}")


def inner_linear_system(grid: Grid, A, B, *, input_lo, input_hi, cost=None, state_cost=None,
                        admissible=None, tol: float = 1e-9, atol: float = DEFAULT_ATOL,
                        rtol: float = DEFAULT_RTOL, chunk: int = CHUNK) -> GriddedSystem:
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

    Returns
    -------
    GriddedSystem
        Labels ``0..n-1``; input label of a transition = label of its next state.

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

    model = dict(f=f, A=A, B=B, Binv=Binv, input_lo=ulo, input_hi=uhi, admissible=admissible,
                 state_lo=np.array([a[0] for a in grid.axes]), state_hi=np.array([a[-1] for a in grid.axes]),
                 cost=cost if cost is not None else (lambda x, u: state_cost(x)), tol=tol)
    # the index arrays are handed over without a reference left here, so _finish can free them as it goes
    return _finish(GriddedSystem, grid, _pop_concat(src_parts), _pop_concat(tgt_parts), cost, state_cost, None,
                   "inner", model, atol, rtol)


def _pop_concat(parts: list) -> np.ndarray:
    """Concatenate int32 chunks and empty the list (so the chunks are freed at once)."""
    out = np.concatenate(parts) if parts else np.empty(0, np.int32)
    parts.clear()
    return out


def input_grid_system(grid: Grid, f, input_points, *, cost=None, state_cost=None, admissible=None,
                      state_lo=None, state_hi=None, atol: float = DEFAULT_ATOL, rtol: float = DEFAULT_RTOL,
                      chunk: int = CHUNK) -> GriddedSystem:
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
    cost, state_cost, admissible, atol, rtol, chunk
        As in :func:`inner_linear_system`.

    Returns
    -------
    GriddedSystem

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
    model = dict(f=f, input_lo=U.min(axis=0), input_hi=U.max(axis=0), admissible=admissible,
                 state_lo=slo, state_hi=shi, cost=cost if cost is not None else (lambda x, u: state_cost(x)))
    return _finish(GriddedSystem, grid, _pop_concat(src_parts), _pop_concat(tgt_parts), cost, state_cost,
                   _pop_concat(inp_parts), "input grid", model, atol, rtol, input_points=U)
