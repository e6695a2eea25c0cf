"""MPC closed loops of a continuous model: one local solve (per seed) per MPC step.

:func:`closed_loop` simulates the MPC closed loop of the continuous system:
``mu_N^beta`` of eq. (mpc_cl) (``discount="linear"``), undiscounted MPC
``mu_N^1``, or p-step MPC ``nu_N`` (``discount="undiscounted", apply=p``).
At each MPC step the horizon-``N`` problem of
:func:`~finite_empc.continuous.local.solve_ocp` is solved from the current
state, from each seed; the lowest local optimum's first input(s) are applied.

Seeds decide which local optimum a step finds. The shifted previous plan is
what a warm-started continuous MPC solver has; a grid's optimal open loop
(:func:`grid_seeds`, or ``grid=`` here) starts in the basin of the grid's
global optimum, as :func:`finite_empc.continuous.refine.refine_closed_loop`
does (same seeds, same order; IPOPT with exact derivatives instead of SLSQP
with finite differences).

The result, :class:`ContinuousClosedLoop`, is a finite simulation; its
``J_T``, ``J^tr`` and ``J_av`` are the formulas of
:mod:`finite_empc._performance`, shared with the finite closed loops of
:mod:`finite_empc.mpc`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .._args import check_count, check_horizon
from ..discount import as_discount
from ..errors import InfeasibleError
from ..mpc._feedback import _resolve_solution
from ._nlp import (
    LocalSolution,
    check_model,
    check_solver,
    default_seed,
    initial_state,
    solve_local,
    weights,
)
from ._cycles import repeat
from ._seeds import GridSeeds, check_grid, grid_seeds, needed_horizon
from .certify import DEFAULT_MAX_NODES, first_input_margin, solve_global
from .model import ContinuousModel
from .results import ContinuousClosedLoop, StepRecord, l_star_reference

__all__ = ["StepRecord", "ContinuousClosedLoop", "closed_loop", "grid_seeds", "GridSeeds"]

def _shifted(plan, a: int):
    """The previous plan shifted by ``a`` steps, its last input (and state) repeated (``a = N``: only those)."""
    N = len(plan.inputs)
    xs, us = plan.states[a:], (plan.inputs[a:] if a < N else plan.inputs[-1:])
    return (np.vstack([xs, np.repeat(xs[-1:], N + 1 - len(xs), axis=0)]),
            np.vstack([us, np.repeat(us[-1:], N - len(us), axis=0)]))


def _solve(model, x, N, d, w, entries, solver, tol, max_iter, time_limit, check_ties, tie_distance, tie_tolerance,
           apply=1, max_nodes=DEFAULT_MAX_NODES):
    """One MPC step's plan (a LocalSolution-like tuple) and the extra StepRecord fields of a certified solve; the tie
    margin is that of the ``apply`` inputs the step applies (p-step MPC: the whole block)."""
    if solver == "local":
        return solve_local(model, x, N, w, entries, tol, max_iter), {}
    inputs, states, value, bound, gap, certified, _, found, projection, status = solve_global(
        model, x, N, d, entries, tol=tol, max_iter=max_iter, time_limit=time_limit, max_nodes=max_nodes)
    extra = {"gap": gap, "certified": certified, "seed": found.found_by}
    if check_ties:
        tm = first_input_margin(model, x, N, d, inputs[0] if apply == 1 else inputs[:apply], tie_distance,
                                tie_tolerance=tie_tolerance, value=value, time_limit=time_limit, max_nodes=max_nodes,
                                warm=found)
        extra.update(margin=tm.margin, determined=tm.certified)
        if tm.alternative is not None:
            extra["alternative"] = tm.alternative
    plan = LocalSolution(value=value, states=states, inputs=inputs, violation=0.0, projection=projection,
                         status="certified" if certified else "not certified", seed=-1, solved=found.nodes)
    return plan, extra


def closed_loop(model: ContinuousModel, x0, horizon: int, discount="linear", steps: int = 60, *, apply: int = 1,
                solver: str = "local", grid=None, solution=None, seeds=None, shift: bool = True, spread: int = 0,
                horizons=(), spread_steps: int | None = None, l_star=None, tol: float = 1e-12,
                max_iter: int = 3000, time_limit: float = 60.0, check_ties: bool = False, tie_distance: float = 1e-3,
                tie_tolerance: float = 1e-6, stop_periodic: float | None = None,
                follow_ties: int = 0, max_nodes: int = DEFAULT_MAX_NODES) -> ContinuousClosedLoop:
    """The MPC closed loop of the continuous system, one local solve (per seed) per MPC step.

    At ``t = 0, apply, 2 apply, ...`` the problem of :func:`~finite_empc.continuous.local.solve_ocp`
    is solved from ``x(t)`` (one cached NLP, ``x(t)`` a parameter) from each
    seed, in this order: with ``grid=``, the grid's optimal open loops
    (:func:`grid_seeds`); those of ``seeds(t, x(t))``; with ``shift=True``,
    the previous plan shifted by ``apply`` steps (the warm start of a
    continuous MPC solver); with none of these, the default seed. The first
    ``apply`` inputs of the lowest local optimum (a later seed must beat an
    earlier one by more than :data:`~finite_empc.continuous.local.SEED_TIE`)
    are applied: ``mu_N^beta`` of eq. (mpc_cl) for the linear discount;
    p-step MPC ``nu_N`` is ``discount="undiscounted", apply=p``. Every
    applied input is polished
    (:meth:`~finite_empc.continuous.model.ContinuousModel.project_input`) so
    that each ``x(t)`` lies inside ``X``.

    With ``grid=`` and ``shift=False`` the seeds are those of
    :func:`finite_empc.continuous.refine.refine_closed_loop` with the same
    ``spread``, ``horizons`` and ``spread_steps``.

    Parameters
    ----------
    model : ContinuousModel
    x0 : array_like or str
        Initial state in ``X``, or the name of one of ``model.initial_states`` (e.g. ``"x0^1"``).
    horizon : int
        ``N``.
    discount : str, Discount or callable
    steps : int
        Closed-loop steps (the paper simulates 60).
    apply : int
        Inputs applied per solve, ``1 <= apply <= N``.
    solver : str
        ``"local"`` (IPOPT) or ``"global"`` (every step a certified global
        optimum, :func:`~finite_empc.continuous.local.solve_ocp`; the seeds
        below start its local searches). A state that rounding to float64
        puts outside ``X`` is clipped back (by at most an ulp).
    grid : GriddedSystem, optional
        A grid of ``model`` whose optimal open loops seed every solve (its
        boxes, and its costs and moves on a sample of transitions, are checked
        against the model).
    solution : Solution, optional
        The grid's DP solution for ``discount`` (horizon at least ``N``;
        ``N + spread`` and the ``horizons`` for all their seeds). Default:
        solved on ``grid`` to ``max(N + spread, horizons)``.
    seeds : callable, optional
        ``seeds(t, x) -> list of seeds`` (as in :func:`~finite_empc.continuous.local.solve_ocp`),
        e.g. a :func:`grid_seeds` source.
    shift : bool
        Also seed with the shifted previous plan (default True).
    spread, horizons, spread_steps
        The grid seeds of the horizons ``N +- spread`` and ``horizons``, at
        the first ``spread_steps`` solves (default every solve); see
        :func:`grid_seeds`. Only with ``grid=``.
    l_star : float or PeriodicOrbit, optional
        Reference ``l*`` (and ``p*``) for :meth:`ContinuousClosedLoop.transient_performance`.
    tol, max_iter : float, int
        IPOPT settings.
    time_limit : float
        ``solver="global"``: per certified search (the optimum's, each tie
        margin's), in seconds.
    max_nodes : int
        ``solver="global"``: per certified search, its branch-and-bound node
        limit (default 100,000). A search that stops at either limit leaves
        its step uncertified, with the gap it reached.
    check_ties, tie_distance, tie_tolerance : bool, float, float
        ``solver="global"``: also certify each step's margin
        (:func:`~finite_empc.continuous.certify.first_input_margin` with these
        settings; with ``apply = p > 1`` the margin of the whole block of ``p``
        inputs the step applies: every plan one of whose first ``p`` inputs is
        ``tie_distance`` away); :attr:`ContinuousClosedLoop.undetermined`
        lists the steps where it is not proven.
    follow_ties : int
        With ``check_ties``: follow, besides the MPC's own choice, the
        near-tie plan found at undetermined steps (its first ``apply`` inputs,
        then MPC again, which may fork again), depth first from the earliest
        undetermined step, until this many branches are followed in the
        whole tree: :attr:`ContinuousClosedLoop.branches` (flattened, each a
        whole loop from ``x0``), ``transient_range`` / ``average_range`` over
        all of them, and :attr:`ContinuousClosedLoop.tie_tree_complete`
        (``unfollowed``: undetermined steps left unfollowed, or without a
        near-tie plan to follow). A branch's ``records`` are those of the
        solves it ran: the step where it applied the near-tie plan's input has
        none of its own (that solve is the MPC loop's record of the step).
        A near-tie inside a cycle that ``stop_periodic`` repeats forks at every
        lap.
    stop_periodic : float, optional
        Stop solving once ``x(t)`` is within this distance (max norm) of
        ``x(t - q)``, ``q`` a multiple of ``apply`` and ``q <= max(12, apply)``,
        at a solve time (e.g. ``1e-10``), and fill
        the remaining steps by repeating that cycle (``periodic_from`` says
        where). Default: solve every step.

    Returns
    -------
    ContinuousClosedLoop

    Raises
    ------
    TypeError
        A model that is not a ContinuousModel, ``seeds`` not callable, ``grid``
        not a GriddedSystem, a non-int option.
    ValueError
        Bad arguments (as in :func:`~finite_empc.continuous.local.solve_ocp`;
        ``apply > N``; a grid of another model; a ``solution`` of another
        grid, discount or too short a horizon; grid options without ``grid``;
        a seed from ``seeds`` whose cost is undefined, naming the step and the seed).
    InfeasibleError
        If a step has no feasible solution or its input cannot keep the next
        state in ``X`` (naming the step and the state).

    Examples
    --------
    >>> from finite_empc.continuous.examples import growth_model
    >>> cl = closed_loop(growth_model(), "x0", 2, "undiscounted", steps=40)
    >>> xs = 1.7 ** (1 / 0.66)  # the optimal steady state, l* = -log(5 xs^0.34 - xs)
    >>> round(float(cl.average_cost() + np.log(5 * xs ** 0.34 - xs)), 8)  # Fig. 'conv_speed': 0.0256512326473008
    0.02565123
    """
    check_model(model)
    check_solver(solver)
    if solver == "local" and check_ties:
        raise ValueError("check_ties: tie margins are certified; pass solver='global'")
    N = check_horizon(horizon)
    steps, apply = check_horizon(steps, "steps"), check_horizon(apply, "apply")
    max_nodes = check_horizon(max_nodes, "max_nodes")
    if apply > N:
        raise ValueError(f"apply={apply}: expected at most horizon={N}")
    if seeds is not None and not callable(seeds):
        raise TypeError(f"seeds: expected a callable seeds(t, x) -> list of seeds, got {type(seeds).__name__}")
    if isinstance(seeds, GridSeeds) and seeds.horizon != N:
        raise ValueError(f"seeds: grid seeds of horizon {seeds.horizon}, but horizon={N}")
    d = as_discount(discount)
    w = weights(d, N)
    x = initial_state(model, x0)
    ls, period = (None, None) if l_star is None else l_star_reference(l_star)
    source = None
    if grid is None:
        given = [k for k, v in (("solution", solution), ("spread_steps", spread_steps)) if v is not None]
        given += [k for k, v in (("spread", spread), ("horizons", tuple(horizons))) if v]
        if given:
            raise ValueError(f"{', '.join(given)}: options of the grid seeds; "
                             "pass grid= (a GriddedSystem of the model)")
    else:
        check_grid(model, grid)
        spread = check_count(spread, "spread")
        horizons = sorted({check_horizon(n, "horizons item") for n in horizons})
        sol = _resolve_solution(grid, N if solution is not None else needed_horizon(N, spread, horizons), d, solution)
        source = grid_seeds(grid, sol, N, spread=spread, horizons=horizons, spread_steps=spread_steps, apply=apply)
    states, inputs, records, prev, worst, periodic_from, forks = [x], [], [], None, 0.0, None, []
    while len(inputs) < steps:
        t = len(inputs)
        entries = [] if source is None else [(label, s, True) for label, s in source.named(t, x.copy())]
        if isinstance(seeds, GridSeeds):
            entries += [(label, s, True) for label, s in seeds.named(t, x.copy())]
        elif seeds is not None:
            entries += [(f"seeds[{i}]", s, False) for i, s in enumerate(list(seeds(t, x.copy()) or []))]
        if shift and prev is not None:
            entries.append(("shifted", _shifted(prev, apply), True))
        if not entries:
            entries = [("default", s, True) for s in default_seed(model, N)]
        try:
            plan, extra = _solve(model, x, N, d, w, entries, solver, tol, max_iter, time_limit, check_ties,
                                 tie_distance, tie_tolerance, apply, max_nodes)
        except InfeasibleError as e:
            raise InfeasibleError(f"closed loop step t={t}, state x={x.tolist()}: {e}") from None
        except ValueError as e:
            raise ValueError(f"closed loop step t={t}, state x={x.tolist()}: {e}") from None
        label = extra.pop("seed") if "seed" in extra else entries[plan.seed][0] if plan.seed < len(entries) \
            else "default"
        worst, start, applied = max(worst, plan.violation), x.copy(), plan.projection
        for u in plan.inputs[:min(apply, steps - t)]:
            u, x, change, viol = model.project_input(x, u)
            if viol > 1e-12:
                raise InfeasibleError(f"closed loop step t={len(inputs)}, state x={states[-1].tolist()}: no input "
                                      f"near {u.tolist()} keeps the next state in the box (violation {viol:.3g})")
            inputs.append(u)
            states.append(x)
            applied = max(applied, change)
        alternative = extra.pop("alternative", None)
        if extra.get("determined") is False:
            forks.append((t, start, alternative))  # alternative None: undetermined, but nothing to follow
        records.append(StepRecord(step=t, state=start, value=plan.value, status=plan.status, seed=label,
                                  candidates=plan.solved, projection=applied, **extra))
        prev = plan
        q = repeat(states, len(states) - 1, stop_periodic, apply, longest=max(12, apply)) if stop_periodic is not None \
            else None
        if q is not None:  # x(t), the last state and a solve time, repeats x(t - q)
            periodic_from = len(states) - 1
            while len(inputs) < steps:  # the MPC map is a function of the state: the cycle repeats
                inputs.append(inputs[-q])
                states.append(states[-q])
            # a near-tie inside the repeated cycle recurs at every later lap: each recurrence is a fork too
            lap = [f for f in forks if f[0] >= periodic_from - q]
            forks += [(t0 + j * q, states[t0 + j * q].copy(), alt) for t0, _, alt in lap
                      for j in range(1, (steps - 1 - t0) // q + 1)]
            forks.sort(key=lambda f: f[0])
            break
    X, U = np.array(states), np.array(inputs).reshape(len(inputs), model.input_dim)
    worst = max(worst, model.trajectory_violation(X, U))
    budget, branches, unfollowed = check_count(follow_ties, "follow_ties"), [], 0
    kw = dict(horizon=N, discount=d, steps=steps, apply=apply, solver=solver, seeds=seeds, shift=shift, tol=tol,
              max_iter=max_iter, time_limit=time_limit, check_ties=check_ties, tie_distance=tie_distance,
              tie_tolerance=tie_tolerance, stop_periodic=stop_periodic, l_star=l_star, max_nodes=max_nodes)
    for t, start, alternative in forks:
        if alternative is None or budget == 0:
            unfollowed += 1
            continue
        budget -= 1
        try:
            tree = _branch(model, X, U, records, t, start, alternative, {**kw, "follow_ties": budget}, (ls, period))
        except InfeasibleError:
            # a branch from a state that admits no exactly feasible plan cannot be followed: the tree stays
            # incomplete, the loop itself stands (measured once before session 17, at p*-step N = 7, when the
            # near-tie plan was applied as found: a state 6e-17 from where every input leaves X in exact arithmetic;
            # first_input_margin now makes that plan exactly feasible first)
            unfollowed += 1
            continue
        budget -= len(tree) - 1
        unfollowed += tree[0].unfollowed  # the branch's count covers the sub-branches forking from it
        branches += tree
    return ContinuousClosedLoop(horizon=N, discount=d.name, apply=apply, states=X, inputs=U,
                                costs=np.asarray(model.stage_cost(X[:-1], U), dtype=float).reshape(len(U)),
                                records=tuple(records), max_violation=worst, l_star=ls, period=period,
                                periodic_from=periodic_from, branches=tuple(branches), unfollowed=unfollowed)


def _branch(model, X, U, records, t, start, alternative, kw, reference) -> list:
    """The loop that applies the near-tie plan's first inputs at step ``t``, then MPC again, and its own branches.

    Returns ``[branch, *sub-branches]``, each a whole loop from ``x0`` (the
    sub-branches fork from ``branch`` later; ``kw["follow_ties"]`` of them at
    most); ``unfollowed`` of each counts the undetermined steps left unfollowed in its own subtree.
    """
    steps, apply = kw["steps"], kw["apply"]
    states, inputs, x = list(X[:t + 1]), list(U[:t]), start.copy()
    for u in np.asarray(alternative)[:min(apply, steps - t)]:
        u, x, _, viol = model.project_input(x, u)
        if viol > 1e-12:
            raise InfeasibleError(f"tie branch at step t={t}: the near-tie input {u.tolist()} leaves the box")
        inputs.append(u)
        states.append(x)
    rest = steps - len(inputs)
    head = [r for r in records if r.step < t]
    if rest <= 0:
        return [_joined(model, kw, reference, states, inputs, head, None, 0)]
    sub = closed_loop(model, x, **{**kw, "steps": rest})
    return [_joined(model, kw, reference, states, inputs, head, tail, tail.unfollowed) for tail in (sub, *sub.branches)]


def _joined(model, kw, reference, states, inputs, head, tail, unfollowed) -> ContinuousClosedLoop:
    """The loop ``states``/``inputs`` (up to a branch point) continued by the loop ``tail`` from there."""
    shift = len(inputs)
    if tail is not None:
        states = states + list(tail.states[1:])
        inputs = inputs + list(tail.inputs)
        head = head + [dataclasses.replace(r, step=r.step + shift) for r in tail.records]
    Xb, Ub = np.array(states), np.array(inputs).reshape(len(inputs), model.input_dim)
    return ContinuousClosedLoop(horizon=kw["horizon"], discount=kw["discount"].name, apply=kw["apply"], states=Xb,
                                inputs=Ub, costs=np.asarray(model.stage_cost(Xb[:-1], Ub), dtype=float).reshape(len(Ub)),
                                records=tuple(head), max_violation=model.trajectory_violation(Xb, Ub),
                                l_star=reference[0], period=reference[1], unfollowed=unfollowed)
