"""Gridded continuous systems: box-constrained ``x+ = f(x, u)`` as a :class:`FiniteSystem`.

The paper solves its examples (Example 'Harmonic oscillator', Example
'Economic growth') as continuous nonlinear programs. Here a continuous system
with a state box, an input box and a stage cost is restricted to a finite
grid of states and solved *exactly on the grid* by the rest of the package:
the answer is global on the grid (no local optima) but carries a
discretisation error, which :mod:`finite_empc.continuous.refine` measures
(local continuous solves started from the grid's answers).

Grids
-----
A :class:`Grid` is a tensor product of sorted 1-D axes; its points are
numbered in C order (last axis fastest). Axes come from

* :func:`uniform_axis`: a given spacing or point count, optionally aligned so
  that a given point lies exactly on the axis, plus extra points (e.g. the
  box's end points);
* :func:`graded_axis`: geometric spacing around a centre (fine near the
  centre, coarse far from it), plus the end points.

Modules: :mod:`~finite_empc.grid.axes` (axes and grids),
:mod:`~finite_empc.grid.gridded` (:class:`GriddedSystem` and the continuous
problem behind it, :class:`GridModel`), :mod:`~finite_empc.grid.rules` (the
transition rules and pruning).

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
state (``x+`` determines ``u``); under the input-grid rule it is the index of
the input-grid point. Either way :meth:`GriddedSystem.input_values` gives the
continuous input of every transition (float, shape ``(n_transitions, d_u)``),
and ``system.model`` (a :class:`GridModel`) the continuous problem: ``f``,
``cost``, the boxes, ``admissible`` and, for the inner rule, ``A`` and ``B``.

Costs
-----
The :class:`FiniteSystem` stores one cost per transition. Pass
``state_cost(x)`` when the cost depends only on the state (as the oscillator's
``l = x_1^3``): it is evaluated once per state (kept as
:attr:`GriddedSystem.state_costs`) and repeated per transition; otherwise
``cost(x, u)`` is evaluated per transition, vectorised.
"""


from .axes import Grid, graded_axis, uniform_axis
from .gridded import GriddedSystem, GridModel
from .rules import inner_linear_system, input_grid_system, prune_dead_ends

__all__ = [
    "Grid",
    "uniform_axis",
    "graded_axis",
    "GriddedSystem",
    "GridModel",
    "inner_linear_system",
    "input_grid_system",
    "prune_dead_ends",
]
