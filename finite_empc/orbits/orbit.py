"""The optimal periodic orbit ``Pi*`` (Definition 'Optimal periodic orbit'): :func:`optimal_orbit`, :class:`Orbit`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import CertificateError
from ..system import FiniteSystem

from ._graph import (
    HOWARD_ATOL,
    HOWARD_RTOL,
    _check_certificate,
    _compress,
    _considered,
    _core_cycle,
    _Graph,
)
from ._howard import _howard, _howard_potential
from ._karp import _karp

INF = math.inf

__all__ = ["Orbit", "optimal_orbit"]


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
    l_star : Fraction or float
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
    l_star: object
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
    CertificateError (a RuntimeError)
        If the optimality certificate fails (never expected; in float mode a
        tolerance too tight for the data can cause it).

    Notes
    -----
    Howard: the initial policy is the first-listed minimiser of ``l +
    V_5(f)`` (five value-iteration steps, :data:`LOOKAHEAD`); each iteration
    evaluates the policy by pointer doubling (``O(n log n)``) and improves it
    in one blocked pass over the ``E`` transitions; the number of iterations
    is small in practice (see ``benchmarks/bench_orbit.py``). Memory: a few
    state-sized arrays and block-sized temporaries besides the system's own
    arrays (plus the returned ``critical`` mask). Karp: ``3 n`` vectorised
    steps of ``O(E)``.
    See the module docstring for the tie rule and the phase convention.

    Examples
    --------
    >>> from finite_empc.models import motivating_example
    >>> orb = optimal_orbit(motivating_example())
    >>> orb.l_star, orb.period, orb.pairs, orb.unique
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
        if not arith.exact:  # Karp's sums run over n steps: their round-off grows like n eps max |l|
            scale = g.cost_scale()
            g.howard_tol = (HOWARD_ATOL + HOWARD_RTOL * (scale + float(np.abs(lam).max()))
                            + 4 * g.n * np.finfo(float).eps * scale)
    return _certified_orbit(g, lstar, lam, method, iterations)


def _certified_orbit(g: _Graph, lstar, lam, method: str, iterations: int) -> Orbit:
    arith, s = g.arith, g.system
    crit_local = _check_certificate(g, lstar, lam, f"optimal_orbit(method={method!r})")
    cyc, unique = _core_cycle(g, crit_local)
    if cyc is None:
        raise CertificateError(f"optimal_orbit(method={method!r}): the critical subgraph has no cycle")
    pos = [int(g.position(e)) for e in cyc]
    total = sum((s.costs[p] for p in pos), arith.zeros(1)[0])
    mean = arith.divide(total, len(pos))
    if arith.exact and mean != lstar:
        raise CertificateError(f"optimal_orbit(method={method!r}): returned cycle has mean {mean} != l* = {lstar}")
    states = tuple(s.states[s.tails[p]] for p in pos)
    critical = g.global_mask(crit_local)
    critical.setflags(write=False)
    considered = np.zeros(s.n_states, dtype=bool)
    considered[g.states] = True
    considered.setflags(write=False)
    potential = {s.states[i]: arith.output(v) for i, v in zip(g.states.tolist(), lam)}
    return Orbit(states=states, inputs=tuple(s.inputs[p] for p in pos), positions=tuple(pos),
                 l_star=arith.output(mean), period=len(pos), minimal=len(set(states)) == len(states),
                 unique=unique, potential=potential, critical=critical, considered=considered, method=method,
                 iterations=iterations)
