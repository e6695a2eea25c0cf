"""When a closed loop has become periodic: the one test shared by ``closed_loop`` and ``verify_closed_loop`` (private).

Both stop at the first state that repeats an earlier one: the MPC map is a
function of the state, so from there on the loop repeats its cycle. For
p-step MPC only the solve times ``t = 0, p, 2p, ...`` count.
"""

from __future__ import annotations

import numpy as np

__all__ = ["repeat"]


def repeat(states, t: int, tol: float, apply: int = 1, longest: int = 12):
    """The least period ``q`` (a multiple of ``apply``, ``q <= min(longest, t)``) with ``max |x(t) - x(t - q)| <=
    tol``, or None."""
    for q in range(apply, min(longest, t) + 1, apply):
        if np.abs(states[t] - states[t - q]).max() <= tol:
            return q
    return None
