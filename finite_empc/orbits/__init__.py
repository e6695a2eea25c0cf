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
  reduced costs ``r = l(x, u) - l* + lambda(x) - lambda(f(x, u)) >= 0`` on
  every considered transition (exactly in exact mode; in float mode within
  the tolerance ``tau_C`` below). A failed check raises.
* :func:`orbit_costs` -- ``l^p(Pi^p)``, the least mean cost of a closed walk of
  length exactly ``p``, for ``p = 1..P`` (the paper's Fig.
  'optimal_period_length').

**Tolerances (float mode; exact mode compares exactly).** With ``max |l|``
the largest cost magnitude of the considered transitions and ``x`` the bias of
Howard's current policy:

* *Howard's stopping test* (its own, independent of the system's tie
  tolerance, so it does not collapse to 0 on a system with ``atol = rtol =
  0``): a state switches to a successor reaching a cheaper cycle only if the
  mean drops by more than ``HOWARD_ATOL + HOWARD_RTOL max |l|``, and to a
  cheaper bias only if ``l + x(f)`` drops by more than ``tau_H = HOWARD_ATOL +
  HOWARD_RTOL (max |l| + max |x|) + 2 max |residual|``, where the residual
  ``l - eta + x(f) - x`` of the policy's own transitions measures the
  evaluation's round-off. Defaults ``HOWARD_ATOL = 0`` (a scale-free test;
  all-zero costs evaluate exactly) and ``HOWARD_RTOL = 1e-14`` (about 45 ulp).
  Every switch is then a true improvement, so float mode cannot cycle; the
  iteration stops when no state switches.
* *Certificate*: ``r >= -(tie + tau_C)`` on every considered transition, with
  ``tie = atol + rtol (|l* + lambda(f(x, u))| + max |l|)`` (the system's tie
  tolerance, :mod:`finite_empc.arithmetic`) and ``tau_C = CERT_ATOL +
  CERT_RTOL (max |l| + max |lambda|) + 2 tau_H`` (defaults ``CERT_ATOL = 0``,
  ``CERT_RTOL = 1e-13``). For ``method="karp"``, ``tau_H`` is replaced by
  ``HOWARD_RTOL (max |l| + max |lambda|) + 4 n eps max |l|`` (its sums run
  over ``n`` steps).
* *Ties (critical transitions)*: ``r <= tie + tau_H``. So with a zero tie
  tolerance, transitions Howard cannot tell apart from optimal at
  ``HOWARD_RTOL`` count as critical, and the returned orbit's mean is within
  about ``tau_H`` of ``l*``.

**Memory.** Every pass over the transitions (policy improvement, the
look-ahead, the certificate, the critical mask) runs block by block over rows
of about ``block_sizes()['rows']`` transitions (:func:`finite_empc.block_sizes`), like
:func:`finite_empc.dp.bellman_step`; when nothing is pruned the graph shares
the system's arrays instead of copying them, index arrays stay int32, and
pruning sorts in blocks (:data:`_SIZES["sort"]`). ``optimal_orbit`` on the
1.66e8-transition oscillator grid needs no memory beyond the system's own
(measured in ``benchmarks/bench_orbit.py --big``).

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

from ._graph import CERT_ATOL, CERT_RTOL, HOWARD_ATOL, HOWARD_RTOL
from ._howard import LOOKAHEAD
from .costs import OrbitCosts, orbit_costs
from .orbit import Orbit, optimal_orbit

__all__ = ["Orbit", "OrbitCosts", "optimal_orbit", "orbit_costs", "HOWARD_ATOL", "HOWARD_RTOL", "CERT_ATOL",
           "CERT_RTOL", "LOOKAHEAD"]
