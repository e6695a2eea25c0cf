"""The paper's examples as systems.

* :func:`motivating_example`: Example 'Motivating example' (Müller and Grüne's
  Example 4), exact.
* :func:`harmonic_oscillator`: Example 'Harmonic oscillator' on a uniform grid
  (rule *inner* of :mod:`finite_empc.grid`: every grid cycle is a feasible
  orbit, ``l*_grid >= l*``); :func:`oscillator_initial_states` gives the
  paper's ``x0^1, x0^2, x0^3``, :func:`oscillator_matrices` the exact
  discretisation.
* :func:`economic_growth`: Example 'Economic growth' (``x+ = u``,
  ``l = -log(5 x^0.34 - u)``, ``X = [0.1, 10]``) on a graded grid around the
  optimal steady state :data:`GROWTH_STEADY_STATE`.
* :func:`oscillator_model`, :func:`growth_model`: the same two problems as
  continuous models (:class:`~finite_empc.continuous.ContinuousModel`),
  written once; the grids above are built from these objects (their boxes,
  costs and admissibility), so the grid, the local solver and the global
  solver answer the same problem.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from .continuous.examples import growth_model, oscillator_matrices, oscillator_model
from .system import FiniteSystem

__all__ = [
    "motivating_example",
    "harmonic_oscillator",
    "oscillator_initial_states",
    "oscillator_matrices",
    "oscillator_model",
    "growth_model",
    "OSCILLATOR_REFINED_ORBIT",
    "economic_growth",
    "GROWTH_STEADY_STATE",
]


def motivating_example(eps=Fraction(1, 2)) -> FiniteSystem:
    """The motivating example: ``x+ = u`` on ``{-1, 0, 1}``.

    Transitions, in this order (the first-listed rule decides the tie at
    ``x = -1`` for ``N = 1``): ``(-1, -1)`` cost 1, ``(-1, 0)`` cost 1,
    ``(0, 1)`` cost 0, ``(1, 0)`` cost ``1 + eps``. The optimal orbit is
    ``((0, 1), (1, 0))`` with ``l* = (1 + eps)/2`` (``3/4`` for the paper's
    ``eps = 1/2``).

    Parameters
    ----------
    eps : int, Fraction or float
        The paper uses ``eps = 1/2``; a float gives a float-mode system.

    Examples
    --------
    >>> motivating_example().transitions
    [(-1, -1, -1, Fraction(1, 1)), (-1, 0, 0, Fraction(1, 1)), (0, 1, 1, Fraction(0, 1)), (1, 0, 0, Fraction(3, 2))]
    """
    return FiniteSystem.from_transitions([(-1, -1, -1, 1), (-1, 0, 0, 1), (0, 1, 1, 0), (1, 0, 0, 1 + eps)])


# ---------------------------------------------------------------- gridded examples
def oscillator_initial_states(w0: float = 2 * math.pi / 6, u_max: float = 0.1) -> dict:
    """The paper's initial states of Example 'Harmonic oscillator' (those of :func:`oscillator_model`).

    ``"x0^1" = (u_max/w0)(-1, -1)`` (a steady state at a corner of the box of
    steady states), ``"x0^2" = (0.1, 0)`` and ``"x0^3" = 2 x0^2 - x0^1``.

    Examples
    --------
    >>> {k: np.round(v, 4).tolist() for k, v in oscillator_initial_states().items()}
    {'x0^1': [-0.0955, -0.0955], 'x0^2': [0.1, 0.0], 'x0^3': [0.2955, 0.0955]}
    """
    return {k: np.array(v, dtype=float) for k, v in oscillator_model(w0=w0, u_max=u_max).initial_states.items()}


#: The optimal 6-periodic orbit of Example 'Harmonic oscillator' (paper's parameters), one lap of
#: states: computed by :func:`finite_empc.continuous.refine.refine_orbit` (SLSQP) from the optimal orbit of
#: ``harmonic_oscillator(0.04, orbit_points=False)``; mean cost -0.20561567868961603 (the paper: -0.2056157). Used by
#: ``harmonic_oscillator(orbit_points=True)`` to put this orbit on the grid without needing scipy.
OSCILLATOR_REFINED_ORBIT = np.array([
    [-1.0, -0.5222173794721058], [-0.012793631693718074, -0.9966882762796542],
    [0.7263147338246081, -0.47447089680754817], [0.726314734128306, 0.47447089663220776],
    [-0.012793631390019227, 0.9966882764549947], [-1.0, 0.522217379822787]])


def harmonic_oscillator(spacing: float = 0.01, *, w0: float = 2 * math.pi / 6, h: float = 1.0,
                        x_max: float = 1.0, u_max: float = 0.1, extra=((), ()), orbit_points: bool = True,
                        tol: float = 1e-9, atol: float = 1e-9, rtol: float = 1e-9):
    """Example 'Harmonic oscillator' on a uniform grid (rule *inner*).

    ``x+ = A x + B u`` (see :func:`oscillator_matrices`, ``w0 = 2 pi/6``,
    ``h = 1``), ``||x||_inf <= x_max = 1``, ``||u||_inf <= u_max = 0.1``,
    ``l(x, u) = x_1^3`` (stored once per state, in
    :attr:`~finite_empc.grid.GriddedSystem.state_costs`).

    The grid is uniform per axis, aligned so that the three initial states of
    :func:`oscillator_initial_states` lie exactly on it, plus the box edges
    ``+-x_max`` on each axis (the optimal orbit touches ``x_1 = -1``) and, by
    default (``orbit_points=True``), the coordinates of the refined continuous
    optimal orbit :data:`OSCILLATOR_REFINED_ORBIT`, so that the paper's
    6-periodic orbit is a grid cycle. The
    offsets of ``x0^2`` from ``x0^1`` are ``D_1 = 0.1 + u_max/w0`` along ``x_1``
    and ``D_2 = u_max/w0`` along ``x_2``; axis ``j`` uses the spacing
    ``D_j/k_j`` with ``k_j = round(D_j/spacing)`` (``x0^3 = 2 x0^2 - x0^1`` is
    then on the grid too). The default ``spacing=0.01`` gives spacings
    ``(0.00977, 0.00955)``, a ``211 x 217`` grid, 42,487 states after pruning
    and 1.57e7 transitions (built in about 3 s, 0.8 GB peak; ``p*_grid = 6``,
    ``l*_grid = l*`` up to ``tol``). With ``orbit_points=False`` (the plain
    grid: ``207 x 211``, 40,566 states, 1.43e7 transitions) the optimal grid
    cycle has period 12 and ``l*_grid`` is 4.7 % above ``l*``: the plain
    grid's discretisation error, which the paper reproduction reports for four
    spacings. The inner rule makes
    every transition a feasible move (input bounds relaxed by ``tol = 1e-9``),
    so the grid's ``l*`` is an upper bound on the paper's ``l* = -0.2056157``
    and every grid closed loop is a feasible closed loop of the continuous
    system.

    Parameters
    ----------
    spacing : float
        Wanted grid spacing (rounded per axis as above; see ``system.spacing``).
    w0, h, x_max, u_max : float
        The paper's parameters.
    orbit_points : bool
        Add the coordinates of :data:`OSCILLATOR_REFINED_ORBIT` to the axes
        (default True; only for the paper's ``w0``, ``h``, ``x_max``,
        ``u_max``, so pass False for other parameters): the continuous optimal
        orbit is then a grid cycle, ``p*_grid = 6`` and ``l*_grid = l*`` up to
        ``tol`` on every spacing. The grid still restricts transients (the
        paths towards the orbit) to grid points;
        :func:`finite_empc.continuous.refine.refine_closed_loop` removes that
        error locally. False gives the plain uniform grid.
    extra : pair of sequences of float
        Extra points for the ``x_1`` and the ``x_2`` axis, e.g. the coordinates
        of a refined orbit (:func:`finite_empc.continuous.refine.axis_points`
        of a :func:`~finite_empc.continuous.refine.refine_orbit` result): then
        that continuous orbit is a grid cycle and ``l*_grid`` is ``l*`` up to
        ``tol``.
    tol : float
        Tolerance on the input bounds.
    atol, rtol : float
        Tie tolerance of the float-mode system.

    Returns
    -------
    GriddedSystem
        Labels ``0..n-1``; ``system.points``, ``system.locate(point)``;
        ``system.spacing`` is the pair of spacings used, ``system.model`` the
        continuous problem (a :class:`~finite_empc.grid.GridModel`).

    Examples
    --------
    >>> s = harmonic_oscillator(spacing=0.1)
    >>> all(np.allclose(s.points[s.locate(x)], x, rtol=0, atol=1e-12)
    ...     for x in oscillator_initial_states().values())
    True
    """
    from .grid import Grid, inner_linear_system, uniform_axis

    if not spacing > 0:
        raise ValueError(f"spacing={spacing!r}: expected > 0")
    model = oscillator_model(w0=w0, h=h, x_max=x_max, u_max=u_max)
    x0 = model.initial_states
    offsets = (0.1 + u_max / w0, u_max / w0)
    steps = tuple(D / max(1, int(round(D / spacing))) for D in offsets)
    if len(extra) != 2:
        raise ValueError(f"extra: expected a pair (points of axis x_1, points of axis x_2), got {len(extra)} items")
    if orbit_points:
        if (w0, h, x_max, u_max) != (2 * math.pi / 6, 1.0, 1.0, 0.1):
            raise ValueError("orbit_points=True: the stored orbit is for the paper's w0 = 2 pi/6, h = 1, "
                             "x_max = 1, u_max = 0.1; pass orbit_points=False, or refine an orbit for other "
                             "parameters with finite_empc.continuous.refine.refine_orbit")
        extra = tuple(np.concatenate([np.asarray(extra[j], dtype=float), OSCILLATOR_REFINED_ORBIT[:, j]])
                      for j in range(2))
    lo, hi = model.state_lo, model.state_hi
    axes = [uniform_axis(lo[j], hi[j], spacing=st, align=x0["x0^1"][j], include_ends=True,
                         extra=np.clip(np.asarray(extra[j], dtype=float), lo[j], hi[j]))
            for j, st in enumerate(steps)]
    A, B = oscillator_matrices(w0, h)  # the model's f(x, u) = A x + B u
    no_input = np.zeros(model.input_dim)

    def state_cost(x):  # the model's l(x, u) = x_1^3 does not depend on u
        return model.stage_cost(x, np.broadcast_to(no_input, (len(x), model.input_dim)))

    return inner_linear_system(Grid.from_axes(*axes), A, B, input_lo=model.input_lo, input_hi=model.input_hi,
                               state_cost=state_cost, tol=tol, atol=atol, rtol=rtol, spacing=steps)


#: Optimal steady state of Example 'Economic growth': ``argmax 5 x^0.34 - x = 1.7**(1/0.66)``.
GROWTH_STEADY_STATE = 1.7 ** (1 / 0.66)


def economic_growth(first_step: float = 1e-9, ratio: float = 1.06, *, lo: float = 0.1, hi: float = 10.0,
                    atol: float = 0.0, rtol: float = 0.0):
    """Example 'Economic growth' on a graded 1-D grid (rule *inner*, ``x+ = u``).

    ``x+ = u``, ``l(x, u) = -log(5 x^0.34 - u)``, ``X = [0.1, 10]`` (the
    paper's ``N = 1`` values pin the lower bound: ``mu_1`` drives ``x`` to
    ``0.1``), and the pair ``(x, u)`` is admissible iff ``u in X`` and
    ``5 x^0.34 - u > 0``. The grid (:func:`~finite_empc.grid.graded_axis`) is
    geometric around the optimal steady state ``x_s = 1.7^(1/0.66) = 2.2344``
    (on the grid, so ``l*_grid = l* = -log(5 x_s^0.34 - x_s)``), with steps
    ``first_step * ratio**k`` away from it: relative resolution ``ratio - 1``
    at every distance from ``x_s``, which the ``J_av - l* ~ 1e-9`` of the
    paper's Fig. 'conv_speed' needs. Defaults give 665 states and 4.3e5
    transitions. The tie tolerance is zero (only equal floats tie): the
    value differences that decide ``J_av - l* ~ 1e-14`` at ``N = 15`` are far
    below the default ``1e-9`` (with ``1e-13`` the closed loop stalls at
    ``2e-13``).

    Parameters
    ----------
    first_step, ratio : float
        Grading of the grid around ``x_s``.
    lo, hi : float
        The state box ``X``.
    atol, rtol : float
        Tie tolerance of the float-mode system.

    Returns
    -------
    GriddedSystem

    Examples
    --------
    >>> s = economic_growth(first_step=1e-3, ratio=1.5)
    >>> s.n_states, float(s.points[s.locate([2.234])][0]) == GROWTH_STEADY_STATE
    (40, True)
    """
    from .grid import Grid, graded_axis, inner_linear_system

    model = growth_model(lo=lo, hi=hi)
    axis = graded_axis(model.state_lo[0], model.state_hi[0], GROWTH_STEADY_STATE, first_step=first_step,
                       ratio=ratio)
    # the model's x+ = u is the linear rule with A = 0, B = 1; cost and admissibility are the model's own
    return inner_linear_system(Grid.from_axes(axis), [[0.0]], [[1.0]], input_lo=model.input_lo,
                               input_hi=model.input_hi, cost=model.stage_cost,
                               admissible=lambda x, u: model.admissibility(x, u) > 0, tol=0.0, atol=atol, rtol=rtol)
