"""The library's own exceptions, to catch apart from bad arguments.

* :class:`InfeasibleError` (a ``ValueError``): a problem that has no feasible
  solution, e.g. an MPC step whose horizon cannot be completed from the state
  reached, or a continuous step outside the constraints. The message names the
  step and the state.
* :class:`CertificateError` (a ``RuntimeError``): a certificate that the
  library checks before returning a result (the reduced costs of an optimal
  orbit, a storage function, a lower bound) failed. On exact systems this
  never happens; in float mode a tolerance too tight for the data can cause it.
* :class:`SteadyStateError` (a ``RuntimeError``): an iteration that should
  settle on a steady state (the fixed point of an MPC map,
  :func:`finite_empc.continuous.mpc_steady_state`) did not.

Arguments of the wrong type or value still raise ``TypeError`` and
``ValueError`` naming the offending item.
"""

from __future__ import annotations

__all__ = ["InfeasibleError", "CertificateError", "SteadyStateError"]


class InfeasibleError(ValueError):
    """No feasible solution exists (an infeasible horizon, step or start)."""


class CertificateError(RuntimeError):
    """A certificate checked by the library failed."""


class SteadyStateError(RuntimeError):
    """An MPC map's iteration did not settle on a fixed point (the closed loop may not converge to a steady state)."""
