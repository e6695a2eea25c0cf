"""finite_empc: exact dynamic programming on finite systems for economic MPC.

Implements, on finite-state systems, the objects of Schwenkel, Hadorn, Müller,
Allgöwer, *Linearly discounted economic MPC without terminal conditions for
periodic optimal operation*: value functions of the linearly discounted and
other costs (:func:`solve`), optimal periodic orbits (:func:`optimal_orbit`),
storage functions (:func:`storage_function`), MPC closed loops
(:mod:`finite_empc.closed_loop`: ``closed_loop``, ``horizon_sweep``; not
re-exported here, so that ``finite_empc.closed_loop`` stays the module); theorem checks live in
:mod:`finite_empc.theory`, hypothesis strategies in
:mod:`finite_empc.strategies`, gridded systems in :mod:`finite_empc.grid`,
the paper's examples in :mod:`finite_empc.models`.
"""

from .arithmetic import Arithmetic
from .closed_loop import ClosedLoop
from .discount import Discount, exponential, linear, undiscounted, weights
from .dissipativity import reachability, storage_function
from .dp import Solution, cost, solve, trajectory
from .orbits import Orbit, optimal_orbit, orbit_costs
from .system import FiniteSystem

__all__ = [
    "Arithmetic",
    "ClosedLoop",
    "Discount",
    "FiniteSystem",
    "Orbit",
    "Solution",
    "cost",
    "exponential",
    "linear",
    "optimal_orbit",
    "orbit_costs",
    "reachability",
    "solve",
    "storage_function",
    "trajectory",
    "undiscounted",
    "weights",
]
__version__ = "0.1.0"
