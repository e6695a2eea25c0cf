"""finite_empc: exact dynamic programming on finite systems for economic MPC.

Implements, on finite-state systems, the objects of Schwenkel, Hadorn, Müller,
Allgöwer, *Linearly discounted economic MPC without terminal conditions for
periodic optimal operation*.
"""

from .arithmetic import Arithmetic
from .discount import Discount, exponential, linear, undiscounted, weights
from .dp import Solution, cost, solve, trajectory
from .system import FiniteSystem

__all__ = [
    "Arithmetic",
    "Discount",
    "FiniteSystem",
    "Solution",
    "cost",
    "exponential",
    "linear",
    "solve",
    "trajectory",
    "undiscounted",
    "weights",
]
__version__ = "0.1.0"
