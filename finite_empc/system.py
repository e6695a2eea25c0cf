"""Finite systems: states, transitions ``(x, u, f(x, u), l(x, u))`` and their CSR arrays.

A :class:`FiniteSystem` is the paper's system (eq. (sys)) ``x(k+1) = f(x(k), u(k))``
with constraints, restricted to finitely many states: each feasible pair
``(x, u)`` (an element of ``U^1(x)``) is one *transition* from ``x`` to
``f(x, u)`` with stage cost ``l(x, u)``.

**Order rule (used everywhere).** ``system.states`` lists the labels in
first-seen order (a transition's state, then its next state) unless the
constructor says otherwise, and the transitions keep the order in which they
were given. Wherever an algorithm must pick one of several optimal
transitions, it picks the one listed first.

The system is compiled once into CSR arrays (see :attr:`FiniteSystem.indptr`,
:attr:`~FiniteSystem.heads`, :attr:`~FiniteSystem.costs`,
:attr:`~FiniteSystem.inputs`): the transitions of state ``i`` occupy positions
``indptr[i]:indptr[i+1]`` in their given order. Every algorithm works on these
arrays.
"""

from __future__ import annotations

import numbers
from collections.abc import Iterable, Sequence
from fractions import Fraction

import numpy as np

from .arithmetic import DEFAULT_ATOL, DEFAULT_RTOL, Arithmetic, check_number, is_exact_number

__all__ = ["FiniteSystem"]


def _check_label(label, what):
    try:
        hash(label)
    except TypeError:
        raise TypeError(f"{what} {label!r} is unhashable ({type(label).__name__}); state and input labels must be hashable") from None
    return label


class FiniteSystem:
    """A finite-state system given by its transitions.

    Build one with :meth:`from_transitions`, :meth:`from_function`,
    :meth:`from_networkx` or :meth:`from_arrays`; the constructor itself is
    internal.

    Attributes
    ----------
    states : tuple
        State labels; index ``i`` of a state is its position here.
    arithmetic : Arithmetic
        Number mode (exact or float) and tie tolerance.
    indptr : ndarray of intp, shape (n_states + 1,)
        CSR row pointer: transitions of state ``i`` are ``indptr[i]:indptr[i+1]``.
    heads : ndarray of int, shape (n_transitions,)
        Index of ``f(x, u)`` per CSR position.
    tails : ndarray of int, shape (n_transitions,)
        Index of ``x`` per CSR position.
    costs : ndarray, shape (n_transitions,)
        ``l(x, u)`` per CSR position (float64, or object holding int/Fraction).
    inputs : ndarray, shape (n_transitions,)
        Input label ``u`` per CSR position.
    points : ndarray of float, shape (n_states, dim), or None
        The point (coordinates) of each state where the system comes from a grid.
    """

    def __init__(self, states, source, target, costs, inputs, arithmetic, *, points=None, _index=None):
        n = len(states)
        source = np.asarray(source)
        # already sorted sources (the usual case, and huge gridded systems) need no permutation
        order = None if len(source) < 2 or bool(np.all(source[1:] >= source[:-1])) else np.argsort(source, kind="stable")
        take = (lambda a: a) if order is None else (lambda a: a[order])
        itype = np.int32 if n < 2**31 - 1 else np.intp
        self.states = tuple(states)
        self.arithmetic = arithmetic
        self.tails = take(source).astype(itype, copy=False)
        self.heads = take(np.asarray(target)).astype(itype, copy=False)
        self.costs = take(costs)
        self.inputs = take(inputs)
        counts = np.bincount(source, minlength=n) if len(source) else np.zeros(n, dtype=np.intp)
        self.indptr = np.zeros(n + 1, dtype=np.intp)
        np.cumsum(counts, out=self.indptr[1:])
        self._order = order  # CSR position -> given transition index (None: identity)
        self._index = _index
        self.points = None if points is None else np.asarray(points, dtype=float)
        for arr in (self.tails, self.heads, self.costs, self.inputs, self.indptr):
            arr.setflags(write=False)

    # ------------------------------------------------------------------ basics
    @property
    def exact(self) -> bool:
        """Whether the system is in exact mode."""
        return self.arithmetic.exact

    @property
    def n_states(self) -> int:
        return len(self.states)

    @property
    def n_transitions(self) -> int:
        return len(self.heads)

    @property
    def out_degree(self) -> np.ndarray:
        """Number of transitions leaving each state."""
        return np.diff(self.indptr)

    def __repr__(self):
        mode = "exact" if self.exact else "float"
        return f"<FiniteSystem: {self.n_states} states, {self.n_transitions} transitions, {mode}>"

    def index(self, state) -> int:
        """Index of a state label in :attr:`states`.

        Raises
        ------
        ValueError
            If ``state`` is not a state of the system.
        """
        if self._index is None:
            self._index = {s: i for i, s in enumerate(self.states)}
        try:
            return self._index[state]
        except (KeyError, TypeError):
            shown = ", ".join(repr(s) for s in self.states[:8]) + (", ..." if self.n_states > 8 else "")
            raise ValueError(f"unknown state {state!r}: expected one of the system's states ({shown})") from None

    def __contains__(self, state) -> bool:
        try:
            self.index(state)
        except ValueError:
            return False
        return True

    def position_of(self, state, input) -> int:
        """CSR position of the transition ``(state, input)``.

        Raises
        ------
        ValueError
            If ``state`` is unknown or ``input`` is not feasible at ``state``.
        """
        i = self.index(state)
        lo, hi = self.indptr[i], self.indptr[i + 1]
        for pos in range(lo, hi):
            if self.inputs[pos] == input:
                return pos
        feasible = [self.inputs[p] for p in range(lo, hi)]
        raise ValueError(f"input {input!r} is not feasible at state {state!r}: feasible inputs are {feasible!r}")

    def transitions_from(self, state) -> list:
        """The transitions ``(input, next_state, cost)`` of ``state``, in order."""
        i = self.index(state)
        out = self.arithmetic.output
        return [
            (self.inputs[p], self.states[self.heads[p]], out(self.costs[p]))
            for p in range(self.indptr[i], self.indptr[i + 1])
        ]

    @property
    def transitions(self) -> list:
        """All transitions ``(state, input, next_state, cost)`` in their given order."""
        positions = range(self.n_transitions) if self._order is None else np.argsort(self._order)
        out = self.arithmetic.output
        return [
            (self.states[self.tails[p]], self.inputs[p], self.states[self.heads[p]], out(self.costs[p]))
            for p in positions
        ]

    def with_tolerance(self, atol: float = DEFAULT_ATOL, rtol: float = DEFAULT_RTOL) -> "FiniteSystem":
        """The same system (sharing its arrays) with another float-mode tie tolerance."""
        new = object.__new__(FiniteSystem)
        new.__dict__.update(self.__dict__)
        new.arithmetic = Arithmetic(self.exact, atol, rtol)
        return new

    # ------------------------------------------------------------ constructors
    @classmethod
    def from_transitions(cls, transitions: Iterable, *, states: Sequence | None = None, exact: bool | None = None,
                         atol: float = DEFAULT_ATOL, rtol: float = DEFAULT_RTOL) -> "FiniteSystem":
        """Build a system from ``(state, input, next_state, cost)`` tuples.

        Parameters
        ----------
        transitions : iterable of 4-tuples
            Each is one feasible pair ``(x, u)`` with ``f(x, u) = next_state``
            and ``l(x, u) = cost``. Their order is kept (the first-listed rule).
        states : sequence, optional
            All state labels in the order wanted; lets a system have states
            without any transition. Default: first-seen order.
        exact : bool, optional
            Default: exact mode iff every cost is an int or ``Fraction``.
            ``True`` converts float costs to the ``Fraction`` of their binary
            value; ``False`` converts every cost to float64.
        atol, rtol : float
            Float-mode tie tolerance (see :mod:`finite_empc.arithmetic`).

        Raises
        ------
        ValueError
            Empty system, repeated ``(state, input)`` pair, NaN or infinite
            cost, a transition that is not a 4-tuple, a label not in ``states``.
        TypeError
            Unhashable label; a cost that is bool, complex or not a number.

        Examples
        --------
        >>> s = FiniteSystem.from_transitions([("a", 0, "a", 1), ("a", 1, "b", 0), ("b", 0, "a", 2)])
        >>> s.states
        ('a', 'b')
        >>> s.exact
        True
        """
        index: dict = {}
        labels: list = []
        fixed = states is not None
        if fixed:
            for s in states:
                _check_label(s, "state")
                if s in index:
                    raise ValueError(f"state {s!r} appears twice in states")
                index[s] = len(labels)
                labels.append(s)
        src, tgt, costs, inputs = [], [], [], []
        seen = set()
        for k, t in enumerate(transitions):
            if isinstance(t, (str, bytes)) or not isinstance(t, Sequence) or len(t) != 4:
                raise ValueError(f"transition #{k} {t!r}: expected a 4-tuple (state, input, next_state, cost)")
            x, u, y, c = t
            for lab, what in ((x, "state"), (u, "input"), (y, "next state")):
                _check_label(lab, f"transition #{k} {tuple(t)!r}: {what}")
            check_number(c, f"cost of transition #{k} {tuple(t)!r}")
            if (x, u) in seen:
                raise ValueError(f"transition #{k} {tuple(t)!r} repeats the (state, input) pair {(x, u)!r}")
            seen.add((x, u))
            ids = []
            for lab in (x, y):
                if lab not in index:
                    if fixed:
                        raise ValueError(f"transition #{k} {tuple(t)!r}: state {lab!r} is not in the given states")
                    index[lab] = len(labels)
                    labels.append(lab)
                ids.append(index[lab])
            src.append(ids[0])
            tgt.append(ids[1])
            costs.append(c)
            inputs.append(u)
        if not src:
            raise ValueError("empty system: expected at least one transition")
        arith = _decide_mode(costs, exact, atol, rtol)
        inp = np.empty(len(inputs), dtype=object)
        inp[:] = inputs
        return cls(labels, np.asarray(src, dtype=np.intp), np.asarray(tgt, dtype=np.intp),
                   _convert_costs(costs, arith), inp, arith, _index=index)

    @classmethod
    def from_function(cls, states: Sequence, inputs: Sequence, f, cost, *, exact: bool | None = None,
                      atol: float = DEFAULT_ATOL, rtol: float = DEFAULT_RTOL) -> "FiniteSystem":
        """Build a system from ``f(x, u)`` and ``cost(x, u)`` over finite sets.

        ``f(x, u)`` returns the next state, or ``None`` where ``(x, u)`` is
        infeasible. States keep the given order (dead ends included);
        transitions are listed state by state, inputs in the given order.

        Raises
        ------
        ValueError
            If ``f`` returns a label that is not in ``states``, or no pair is
            feasible; and as :meth:`from_transitions`.

        Examples
        --------
        >>> s = FiniteSystem.from_function([0, 1, 2], [-1, 1], lambda x, u: x + u if 0 <= x + u <= 2 else None,
        ...                                lambda x, u: x)
        >>> s.n_transitions
        4
        """
        states = list(states)
        known = set()
        for s in states:
            _check_label(s, "state")
            known.add(s)
        transitions = []
        for x in states:
            for u in inputs:
                y = f(x, u)
                if y is None:
                    continue
                if y not in known:
                    raise ValueError(f"f({x!r}, {u!r}) = {y!r} is not one of the given states")
                transitions.append((x, u, y, cost(x, u)))
        if not transitions:
            raise ValueError("empty system: f(x, u) is None for every state and input")
        return cls.from_transitions(transitions, states=states, exact=exact, atol=atol, rtol=rtol)

    @classmethod
    def from_networkx(cls, G, *, cost: str = "cost", input: str = "input", order: str = "order",
                      exact: bool | None = None, atol: float = DEFAULT_ATOL, rtol: float = DEFAULT_RTOL) -> "FiniteSystem":
        """Build a system from a networkx ``DiGraph`` or ``MultiDiGraph``.

        Every node is a state (in ``G.nodes`` order, isolated nodes included);
        every edge is a transition with cost ``data[cost]`` and input
        ``data[input]``; an edge without an input attribute gets its head as
        input label. Transitions are taken in ``G.edges`` order, or sorted by
        the edge attribute ``order`` where every edge has it (as
        :meth:`to_networkx` writes), so a round trip keeps the first-listed rule.

        Raises
        ------
        ValueError
            An edge without the cost attribute, an undirected graph, and as
            :meth:`from_transitions`.
        """
        if not G.is_directed():
            raise ValueError("expected a networkx DiGraph or MultiDiGraph, got an undirected graph")
        edges = list(G.edges(data=True, keys=True)) if G.is_multigraph() else [(a, b, None, d) for a, b, d in G.edges(data=True)]
        if edges and all(order in d for *_, d in edges):
            edges.sort(key=lambda e: e[3][order])
        transitions = []
        for a, b, key, d in edges:
            name = (a, b) if key is None else (a, b, key)
            if cost not in d:
                raise ValueError(f"edge {name!r} has no {cost!r} attribute")
            transitions.append((a, d.get(input, b), b, d[cost]))
        return cls.from_transitions(transitions, states=list(G.nodes), exact=exact, atol=atol, rtol=rtol)

    @classmethod
    def from_arrays(cls, source, target, cost, input=None, labels=None, *, n_states: int | None = None,
                    exact: bool | None = None, atol: float = DEFAULT_ATOL, rtol: float = DEFAULT_RTOL,
                    points=None) -> "FiniteSystem":
        """Build a system from integer index arrays, without Python loops.

        Parameters
        ----------
        source, target : array_like of int, shape (E,)
            State indices of ``x`` and ``f(x, u)``.
        cost : array_like of real, shape (E,)
            ``l(x, u)``. A float dtype gives float mode; an integer dtype gives
            exact mode (object arrays: slow for big systems, pass
            ``exact=False`` for float mode); an object array is checked per
            element.
        input : array_like, shape (E,), optional
            Input labels. Default: the head's label (as for a networkx DiGraph).
        labels : sequence, optional
            State labels by index. Default: ``range(n_states)``.
        n_states : int, optional
            Number of states when ``labels`` is not given (default: largest
            index + 1).
        points : array_like, shape (n_states, dim), optional
            Coordinates of each state (gridded systems).

        Raises
        ------
        ValueError
            Empty arrays, mismatched lengths, indices out of range, NaN or
            infinite costs, repeated ``(state, input)`` pairs (naming the first).
        TypeError
            Non-integer indices; bool or complex costs.

        Examples
        --------
        >>> import numpy as np
        >>> s = FiniteSystem.from_arrays(np.array([0, 0, 1]), np.array([0, 1, 0]), np.array([1.0, 0.0, 2.0]))
        >>> s.states, s.exact
        ((0, 1), False)
        """
        # copies: the system's arrays are frozen and must not share (or freeze) the caller's arrays
        source = np.array(source)
        target = np.array(target)
        cost = np.array(cost)
        for name, arr in (("source", source), ("target", target)):
            if arr.ndim != 1:
                raise ValueError(f"{name} must be a 1-D array, got shape {arr.shape}")
            if arr.dtype.kind not in "iu" and not (arr.size == 0):
                raise TypeError(f"{name} must hold integer state indices, got dtype {arr.dtype}")
        E = len(source)
        if E == 0:
            raise ValueError("empty system: expected at least one transition")
        if len(target) != E or cost.shape != (E,):
            raise ValueError(f"source, target and cost must have the same length: got {E}, {len(target)}, {cost.shape}")
        if labels is not None:
            labels = list(labels)
            n = len(labels)
            for s in labels:
                _check_label(s, "state label")
            if len(set(labels)) != n:
                raise ValueError("labels contain a repeated state label")
        else:
            n = int(max(source.max(), target.max())) + 1 if n_states is None else int(n_states)
        for name, arr in (("source", source), ("target", target)):
            bad = np.flatnonzero((arr < 0) | (arr >= n))
            if len(bad):
                raise ValueError(f"{name}[{bad[0]}] = {arr[bad[0]]} is out of range: expected 0 <= index < {n}")
        if source.dtype not in (np.int32, np.intp):  # keep int32 index arrays as they are (no copy)
            source = source.astype(np.intp)
        if target.dtype not in (np.int32, np.intp):
            target = target.astype(np.intp)
        # costs
        kind = cost.dtype.kind
        if kind == "b":
            raise TypeError("cost has dtype bool; expected real numbers")
        if kind == "c":
            raise TypeError(f"cost has complex dtype {cost.dtype}; expected real numbers")
        if kind == "f":
            bad = np.flatnonzero(~np.isfinite(cost))
            if len(bad):
                raise ValueError(f"cost[{bad[0]}] of transition {source[bad[0]]} -> {target[bad[0]]} is {cost[bad[0]]}; expected a finite real number")
            values = cost
            all_exact = False
        elif kind in "iu":
            values = cost
            all_exact = True
        elif kind == "O":
            values = [check_number(c, f"cost[{k}] of transition {source[k]} -> {target[k]}") for k, c in enumerate(cost)]
            all_exact = all(is_exact_number(c) for c in values)
        else:
            raise TypeError(f"cost has dtype {cost.dtype}; expected real numbers")
        arith = _mode(all_exact, exact, atol, rtol)
        if arith.exact:
            costs = _convert_costs(list(values.tolist() if isinstance(values, np.ndarray) else values), arith)
        else:
            costs = np.asarray(values, dtype=np.float64)
        # inputs
        if input is None:
            _check_pairs_unique(source, target, labels)
            inputs = target if labels is None else np.asarray(labels, dtype=object)[target]
        else:
            inputs = np.array(input)
            if inputs.shape != (E,):
                raise ValueError(f"input must have shape ({E},), got {inputs.shape}")
            _check_pairs_unique(source, inputs, labels)
        return cls(labels if labels is not None else range(n), source, target, costs, inputs, arith,
                   points=points)

    # ------------------------------------------------------------------ export
    def to_networkx(self):
        """The system as a ``networkx.MultiDiGraph``.

        Nodes are the states in order; each transition is an edge keyed by its
        input with attributes ``cost``, ``input`` and ``order`` (its position in
        the given order, which :meth:`from_networkx` honours).
        """
        import networkx as nx

        G = nx.MultiDiGraph()
        G.add_nodes_from(self.states)
        for k, (x, u, y, c) in enumerate(self.transitions):
            G.add_edge(x, y, key=u, cost=c, input=u, order=k)
        return G


def _mode(all_exact: bool, exact: bool | None, atol, rtol) -> Arithmetic:
    if exact is not None and not isinstance(exact, bool):
        raise TypeError(f"exact={exact!r}: expected True, False or None")
    return Arithmetic(all_exact if exact is None else exact, atol, rtol)


def _decide_mode(costs, exact, atol, rtol) -> Arithmetic:
    return _mode(all(is_exact_number(c) for c in costs), exact, atol, rtol)


def _convert_costs(costs: list, arith: Arithmetic) -> np.ndarray:
    """Checked costs as an array of the system's mode (exact: int/Fraction objects)."""
    if not arith.exact:
        return np.asarray([float(c) for c in costs], dtype=np.float64)
    out = np.empty(len(costs), dtype=object)
    out[:] = [c if isinstance(c, Fraction) else int(c) if isinstance(c, numbers.Integral) else Fraction(float(c))
              for c in costs]
    return out


def _check_pairs_unique(source: np.ndarray, inputs: np.ndarray, labels) -> None:
    """Raise naming the first repeated (state, input) pair (vectorised for numeric inputs)."""
    if inputs.dtype.kind in "iufb":
        if len(source) < 2 or bool(np.all((source[1:] > source[:-1])
                                          | ((source[1:] == source[:-1]) & (inputs[1:] > inputs[:-1])))):
            return  # strictly increasing (state, input) pairs: unique without sorting
        order = np.lexsort((inputs, source))
        s, u = source[order], inputs[order]
        dup = np.flatnonzero((s[1:] == s[:-1]) & (u[1:] == u[:-1]))
        if len(dup):
            k = int(max(order[dup[0]], order[dup[0] + 1]))
            state = int(source[k]) if labels is None else labels[source[k]]
            raise ValueError(f"transition #{k} repeats the (state, input) pair {(state, inputs[k].item())!r}")
        return
    seen = set()
    for k, (x, u) in enumerate(zip(source.tolist(), inputs.tolist())):
        _check_label(u, f"input of transition #{k}")
        if (x, u) in seen:
            state = x if labels is None else labels[x]
            raise ValueError(f"transition #{k} repeats the (state, input) pair {(state, u)!r}")
        seen.add((x, u))
