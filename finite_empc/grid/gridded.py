"""Gridded systems: :class:`GriddedSystem` and the continuous model behind it, :class:`GridModel`.

A :class:`GriddedSystem` is a :class:`~finite_empc.system.FiniteSystem` whose
states are points of a :class:`~finite_empc.grid.axes.Grid`; it keeps the
continuous problem it restricts (:class:`GridModel`) and the continuous input
of every transition (:meth:`GriddedSystem.input_values`). Built by the rules of
:mod:`finite_empc.grid.rules`; see :mod:`finite_empc.grid`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..arithmetic import DEFAULT_ATOL, DEFAULT_RTOL, Arithmetic
from ..system import FiniteSystem
from .axes import Grid

__all__ = ["GridModel", "GriddedSystem", "RULES"]

#: The transition rules: ``"inner"`` (:func:`~finite_empc.grid.inner_linear_system`) and
#: ``"input grid"`` (:func:`~finite_empc.grid.input_grid_system`).
RULES = ("inner", "input grid")


def _frozen_vector(values, what: str) -> np.ndarray:
    a = np.array(values, dtype=float).reshape(-1)
    if a.size == 0 or not np.all(np.isfinite(a)):
        raise ValueError(f"{what}={a.tolist()}: expected at least one finite number")
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class GridModel:
    """The continuous problem a gridded system restricts to its grid.

    ``x+ = f(x, u)`` with ``x`` in the state box ``[state_lo, state_hi]``, ``u`` in
    the input box ``[input_lo, input_hi]``, the stage cost ``l = cost(x, u)`` and
    an optional extra constraint ``admissible(x, u)``; for the inner rule also
    the linear dynamics ``x+ = A x + B u``. The callables are vectorised over
    rows (``x`` of shape ``(m, d)``, ``u`` of shape ``(m, d_u)``). Compared by
    identity.

    Attributes
    ----------
    f : callable ``(x, u) -> x+``
    cost : callable ``(x, u) -> l``
    state_lo, state_hi, input_lo, input_hi : ndarray
        The boxes (read-only 1-D float arrays).
    admissible : callable ``(x, u) -> bool array`` or None
    A, B : ndarray or None
        Linear dynamics (inner rule only; ``B`` invertible).
    Binv : ndarray or None
        ``B^{-1}`` (derived).
    tol : float
        Absolute tolerance on the input bounds used by the inner rule (0 for
        the input-grid rule, whose inputs are the input-grid points).

    Examples
    --------
    >>> m = GridModel(f=lambda x, u: u, cost=lambda x, u: x[:, 0], state_lo=[0.0], state_hi=[2.0],
    ...               input_lo=[0.0], input_hi=[2.0], A=[[0.0]], B=[[2.0]])
    >>> m.linear, m.required_input(np.array([[1.0]]), np.array([[2.0]])).tolist()
    (True, [[1.0]])
    """

    f: Callable
    cost: Callable
    state_lo: np.ndarray
    state_hi: np.ndarray
    input_lo: np.ndarray
    input_hi: np.ndarray
    admissible: Callable | None = None
    A: np.ndarray | None = None
    B: np.ndarray | None = None
    tol: float = 0.0
    Binv: np.ndarray | None = field(init=False, default=None, repr=False)

    def __post_init__(self):
        for name in ("state_lo", "state_hi", "input_lo", "input_hi"):
            object.__setattr__(self, name, _frozen_vector(getattr(self, name), name))
        if self.state_lo.shape != self.state_hi.shape or self.input_lo.shape != self.input_hi.shape:
            raise ValueError("state_lo/state_hi and input_lo/input_hi: expected boxes of matching dimensions")
        for name in ("f", "cost"):
            if not callable(getattr(self, name)):
                raise TypeError(f"{name}: expected a vectorised callable, got {type(getattr(self, name)).__name__}")
        if (self.A is None) != (self.B is None):
            raise ValueError("A and B: give both (linear dynamics) or neither")
        if self.A is not None:
            A = np.array(self.A, dtype=float)
            B = np.array(self.B, dtype=float)
            d, du = self.state_dim, self.input_dim
            if A.shape != (d, d) or B.shape != (d, du):
                raise ValueError(f"A and B: expected shapes ({d}, {d}) and ({d}, {du}), got {A.shape} and {B.shape}")
            Binv = np.linalg.inv(B)
            for a in (A, B, Binv):
                a.setflags(write=False)
            object.__setattr__(self, "A", A)
            object.__setattr__(self, "B", B)
            object.__setattr__(self, "Binv", Binv)

    @property
    def state_dim(self) -> int:
        return len(self.state_lo)

    @property
    def input_dim(self) -> int:
        return len(self.input_lo)

    @property
    def linear(self) -> bool:
        """Whether the dynamics are ``x+ = A x + B u`` (the inner rule)."""
        return self.A is not None

    def required_input(self, x, y) -> np.ndarray:
        """Rows ``u = B^{-1}(y - A x)``: the inputs moving the states ``x`` to ``y`` (linear models only).

        Written out per matrix entry (zero entries skipped), so the many-row
        case allocates only arrays of the rows' shape.
        """
        if not self.linear:
            raise ValueError("required_input needs linear dynamics (A, B): the inner rule")
        A, Binv = self.A, self.Binv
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


class GriddedSystem(FiniteSystem):
    """A :class:`FiniteSystem` whose states are grid points.

    Built by :func:`~finite_empc.grid.inner_linear_system` or
    :func:`~finite_empc.grid.input_grid_system`; the constructor is internal.

    Attributes
    ----------
    grid : Grid
        The full grid (before pruning).
    grid_index : ndarray of int, shape (n_states,)
        Flat grid index of each state.
    points : ndarray, shape (n_states, dim)
        Coordinates of each state.
    rule : str
        ``"inner"`` or ``"input grid"`` (:data:`RULES`).
    model : GridModel
        The continuous problem (``f``, ``cost``, the boxes, ``admissible``, and
        for the inner rule ``A``, ``B``); used by :mod:`finite_empc.continuous.refine`.
    state_costs : ndarray or None
        Per-state costs where the cost depends only on the state.
    input_points : ndarray of shape (n_u, d_u), or None
        The input grid (input-grid rule; the input label is a row index here).
    spacing : tuple of float or None
        The per-axis spacings the grid was built with, where its builder
        recorded them (:func:`~finite_empc.models.harmonic_oscillator`).
    """

    def __init__(self, states, source, target, costs, inputs, arithmetic, *, points, grid: Grid, grid_index, rule: str,
                 model: GridModel, state_costs=None, input_points=None, spacing=None, _index=None):
        super().__init__(states, source, target, costs, inputs, arithmetic, points=points, _index=_index)
        if rule not in RULES:
            raise ValueError(f"rule={rule!r}: expected 'inner' or 'input grid'")
        if not isinstance(model, GridModel):
            raise TypeError(f"model: expected a GridModel, got {type(model).__name__}")
        if (rule == "input grid") != (input_points is not None):
            raise ValueError("input_points: expected the input grid for rule 'input grid' and None for rule 'inner'")
        if rule == "inner" and not model.linear:
            raise ValueError("rule 'inner' needs a linear model (A, B)")
        self.grid = grid
        self.grid_index = _read_only(np.asarray(grid_index))
        self.rule = rule
        self.model = model
        self.state_costs = None if state_costs is None else _read_only(np.asarray(state_costs, dtype=float))
        self.input_points = None if input_points is None else _read_only(np.array(input_points, dtype=float))
        self.spacing = None if spacing is None else tuple(float(h) for h in spacing)
        self._flat_to_state = None
        self._input_values = None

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
            A state label (index into :attr:`points`).

        Raises
        ------
        ValueError
            If ``point`` has the wrong dimension or is not finite.

        Examples
        --------
        >>> from finite_empc.grid import Grid, inner_linear_system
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
        """Continuous inputs of transitions (all, or at the given CSR positions), float, shape ``(n, d_u)``.

        Inner rule: ``u = B^{-1}(y - A x)``; input-grid rule: the input-grid
        point of the input label. The array of all transitions is computed once,
        on first use (``n_transitions * d_u`` floats), and returned read-only.

        Examples
        --------
        >>> from finite_empc.grid import Grid, inner_linear_system
        >>> s = inner_linear_system(Grid.from_axes([0.0, 1.0]), [[0.5]], [[1.0]], input_lo=-1, input_hi=1,
        ...                         state_cost=lambda x: x[:, 0])
        >>> [(x, y) for x, _, y, _ in s.transitions], s.input_values()[:, 0].tolist()
        ([(0, 0), (0, 1), (1, 0), (1, 1)], [0.0, 1.0, -0.5, 0.5])
        """
        if self._input_values is None:
            if self.rule == "input grid":
                u = self.input_points[np.asarray(self.inputs, dtype=np.intp)]
            else:
                u = self.model.required_input(self.points[self.tails], self.points[self.heads])
            self._input_values = _read_only(u)
        if positions is None:
            return self._input_values
        return self._input_values[np.asarray(positions, dtype=np.intp)]

    def path_inputs(self, states, inputs=None) -> np.ndarray:
        """Continuous inputs along a path of state labels ``x_0..x_n``, shape ``(n, d_u)``.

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
        return self.model.required_input(x[:-1], x[1:])

    def input_between(self, x, y) -> np.ndarray:
        """Inner rule: the continuous input moving state ``x`` to state ``y`` (labels)."""
        if self.rule != "inner":
            raise ValueError("input_between needs an inner-rule system (x+ determines u)")
        return self.path_inputs([x, y])[0]


def _read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a
