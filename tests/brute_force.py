"""Independent brute-force reference for the dynamic programming of :mod:`finite_empc.dp`.

Enumerates every feasible input sequence of length ``n`` from a state of a
small system given as a plain list of transitions ``(x, u, y, cost)`` and
evaluates ``J_n(x, u) = sum_{k<n} w_n(k) l(x_k, u_k)`` (eq. (costfct)) with
Python ``Fraction`` s. It uses nothing of :mod:`finite_empc` (neither the CSR
arrays nor :mod:`finite_empc.dp`), so the tests compare two independent
computations.

Weights are given as a plain function ``w(n, k)``; :data:`WEIGHTS` holds the
library's four discount kinds written out again from their definitions.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from math import inf

__all__ = ["BruteForce", "Optimum", "WEIGHTS", "half_linear", "linear", "undiscounted", "exponential"]


def linear(n, k):
    """The paper's ``beta_n(k) = (n - k)/n`` (eq. (beta))."""
    return Fraction(n - k, n)


def undiscounted(n, k):
    return 1


def exponential(b):
    b = Fraction(b)
    return lambda n, k: b**k


def half_linear(n, k):
    """Undiscounted in the first half of the horizon, linear in the second (the conclusion's question)."""
    return 1 if 2 * k < n else Fraction(2 * (n - k), n)


WEIGHTS = {"linear": linear, "undiscounted": undiscounted, "exponential(1/2)": exponential(Fraction(1, 2)),
           "half_linear": half_linear}


@dataclass(frozen=True)
class Optimum:
    """Brute-force optimum of horizon ``n`` from one state.

    Attributes
    ----------
    value : Fraction or inf
        ``V_n(x)``.
    first_inputs : frozenset
        All inputs ``u`` that start an optimal sequence.
    first_costs : dict
        Per feasible first input, the least cost of a sequence starting with it.
    sequence : tuple or None
        The lexicographically first optimal input sequence, transitions compared
        by their listed position (the first-listed rule).
    states : tuple or None
        The states visited by ``sequence`` (``n + 1`` of them).
    """

    value: object
    first_inputs: frozenset
    first_costs: dict
    sequence: tuple | None
    states: tuple | None


class BruteForce:
    """All input sequences of a small system.

    Parameters
    ----------
    transitions : list of (x, u, y, cost)
        In their listed order (exact costs: int or ``Fraction``).
    states : sequence, optional
        Extra states (dead ends that never appear in a transition).
    """

    def __init__(self, transitions, states=()):
        self.transitions = list(transitions)
        self.out = {}
        for s in states:
            self.out.setdefault(s, [])
        for x, u, y, c in self.transitions:
            self.out.setdefault(x, []).append((u, y, Fraction(c)))
            self.out.setdefault(y, [])

    def sequences(self, x, n):
        """Every feasible input sequence of length ``n`` from ``x`` as ``(inputs, states, stage_costs)``.

        Listed in lexicographic order of the transitions' listed positions.
        """
        if n == 0:
            yield (), (x,), ()
            return
        for u, y, c in self.out[x]:
            for inputs, states, costs in self.sequences(y, n - 1):
                yield (u,) + inputs, (x,) + states, (c,) + costs

    def cost(self, x, inputs, w, n=None):
        """``sum_k w(n, k) l(x_k, u_k)`` of a given input sequence (``None`` if infeasible)."""
        n = len(inputs) if n is None else n
        total = Fraction(0)
        for k, u in enumerate(inputs):
            nxt = [(y, c) for v, y, c in self.out[x] if v == u]
            if not nxt:
                return None
            y, c = nxt[0]
            total += Fraction(w(n, k)) * c
            x = y
        return total

    def optimum(self, x, n, w) -> Optimum:
        """Brute-force ``V_n(x)``, all optimal first inputs and the first-listed optimal sequence."""
        weights = [Fraction(w(n, k)) for k in range(n)]
        best, best_seq, best_states = inf, None, None
        first_costs = {}
        for inputs, states, costs in self.sequences(x, n):
            J = sum((wk * c for wk, c in zip(weights, costs)), Fraction(0))
            u0 = inputs[0]
            if u0 not in first_costs or J < first_costs[u0]:
                first_costs[u0] = J
            if J < best:  # strict: the first (lexicographic) optimal sequence is kept
                best, best_seq, best_states = J, inputs, states
        firsts = frozenset(u for u, J in first_costs.items() if J == best)
        return Optimum(best, firsts, first_costs, best_seq, best_states)
