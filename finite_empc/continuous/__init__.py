"""Continuous systems: the model written once, local solves with exact derivatives, grid seeds.

The home of the paper's continuous examples (Example 'Harmonic oscillator',
Example 'Economic growth'):

* :class:`ContinuousModel` (``model.py``): dynamics ``f(x, u, ops)``, stage
  cost ``cost(x, u, ops)``, state and input boxes, optional admissibility,
  named initial states; written once with arithmetic operators and ``ops``
  functions, so the same model evaluates on numpy arrays (grids,
  simulation) and CasADi symbols (the NLP). :func:`oscillator_model` and
  :func:`growth_model` (``examples.py``) are the paper's two problems;
  :mod:`finite_empc.models` builds its grids from them.
* :func:`solve_ocp` (``local.py``): the horizon-``N`` problem (eq. (costfct),
  every discount that :func:`finite_empc.solve` accepts) by multiple shooting
  with IPOPT and exact derivatives (CasADi), from several seeds; returns a
  :class:`Plan` whose ``value`` and ``states`` are the numpy simulation of the
  returned inputs (never the solver's own iterate), with ``max_violation``.
* :func:`optimal_periodic_orbit` (``periodic.py``): ``l^p(Pi^p)`` of
  Definition 'Optimal periodic orbit' for one period, locally.
* :func:`orbit_costs` (``periods.py``): locally optimal ``l^p`` for every
  period ``p = 1..P`` (Fig. 'optimal_period_length'), seeded by a grid's best
  closed walks and by laps of shorter periods.
* :func:`closed_loop` (``loop.py``; its :class:`ContinuousClosedLoop` in ``results.py``): the MPC closed loop on the continuum
  (``mu_N^beta``, ``mu_N^1``, p-step), each step seeded by the grid's optimal
  open loops (:func:`grid_seeds`) and by the shifted previous plan; every
  applied input is projected so that the next state lies in the box.
* :func:`mpc_steady_state` (``steady.py``): the steady state a closed loop
  converges to, as the fixed point of the MPC map ``x -> mu_N(x)``
  (secant/Aitken-accelerated, warm-started solves): Fig. 'conv_speed' of the
  growth model at every printed horizon up to ``N = 10^4``.
* ``solver="global"`` of :func:`solve_ocp`, :func:`optimal_periodic_orbit`
  and :func:`closed_loop` (``certify.py``, ``certificate.py``): certified
  global optima of models with a ``LinearCubic`` structure (``structure.py``),
  the bound proven in exact arithmetic by :func:`~finite_empc.continuous.certificate.check_certificate`.
* :func:`storage_function` (``storage.py``, kernel ``_polybox.py``): a
  polynomial storage whose dissipation inequality is proven on the whole
  constraint set, so ``l^p >= bound`` for every period at once
  (Assumption 'Strict dissipativity', non-strict form); :func:`check_storage`
  re-proves one.
* :func:`loop_sweep` (``sweep.py``): many closed loops through a
  ``concurrent.futures`` executor (a process pool, or a dask cluster).
* :func:`verify_closed_loop` (``verify.py``): whether a claimed closed loop
  (a paper's figure, a local loop) is the MPC's, one certified optimum and
  tie margin per step of the candidate, the steps in parallel.
* :func:`discount_sweep` (``discounts.py``): the discount study (``J_av - l*``,
  ``J^tr``) of continuous closed loops for many discounts and horizons, in a
  :class:`~finite_empc.mpc.DiscountSweep`.
* :mod:`finite_empc.continuous.refine`: the older SLSQP refinement
  (``refine_orbit``, ``refine_open_loop``, ``refine_closed_loop``; needs
  scipy), kept as a cross-check of the IPOPT solves.

Every result says which solver produced it and with which tolerance; a local
optimum is reported as local (the growth model is convex, so its local
optimum is global), a certified one with its proven gap.
"""

from .discounts import discount_sweep
from .examples import growth_model, oscillator_matrices, oscillator_model
from .local import Plan, clear_cache, solve_ocp
from .loop import GridSeeds, closed_loop, grid_seeds
from .model import ContinuousModel
from .periodic import PeriodicOrbit, optimal_periodic_orbit
from .periods import PeriodCosts, orbit_costs
from .results import ContinuousClosedLoop, StepRecord
from .steady import SteadyState, SteadyStateError, mpc_steady_state
from .storage import ContinuousStorage, check_storage, storage_function
from .sweep import loop_sweep
from .verify import LoopCheck, StepCheck, verify_closed_loop

__all__ = ["ContinuousModel", "oscillator_model", "growth_model", "oscillator_matrices", "solve_ocp", "Plan",
           "clear_cache", "optimal_periodic_orbit", "PeriodicOrbit", "closed_loop", "ContinuousClosedLoop",
           "StepRecord", "grid_seeds", "GridSeeds", "mpc_steady_state", "SteadyState", "SteadyStateError",
           "loop_sweep", "discount_sweep", "orbit_costs", "PeriodCosts", "storage_function", "check_storage",
           "ContinuousStorage", "verify_closed_loop", "LoopCheck", "StepCheck"]
