"""Is a claimed closed loop the MPC's? :func:`verify_closed_loop` certifies a candidate loop step by step.

A paper's figure, or a local solver, shows a closed loop: its states and the
inputs applied. It is the MPC closed loop ``mu_N`` (eq. (mpc_cl)) exactly when,
at every state of the loop, the first input of *every* optimal plan of the
horizon-``N`` problem is the loop's input; it is *an* MPC closed loop (the
MPC with some choice among tied optima) when at every state the loop's input
starts an optimal plan. :func:`verify_closed_loop` checks
that with certified global optima (``solve_ocp(..., solver="global")``, the
bound proven in exact arithmetic) and certified tie margins
(:func:`~finite_empc.continuous.certify.first_input_margin`), one task per
step, so the steps run in parallel (a ``concurrent.futures`` executor, as
:func:`~finite_empc.continuous.sweep.loop_sweep`), where
:func:`~finite_empc.continuous.loop.closed_loop` (``solver="global"``) has to
solve them one after another. The candidate's states are re-simulated from
``x0`` and its inputs, each input projected so that the next state lies in
``X`` exactly (:meth:`~finite_empc.continuous.model.ContinuousModel.project_input`).
Once the candidate is periodic (a state repeats to ``stop_periodic``), the
MPC map, a function of the state, repeats the cycle: the steps up to there
decide the whole loop.

p-step MPC (``apply = p``, e.g. ``nu_N`` of Section 'p-step MPC' with
``discount="undiscounted"``) solves at ``t = 0, p, 2p, ...`` and applies the
first ``p`` inputs of the plan: only those states are checked, a step compares
the whole block of ``p`` inputs, and its tie margin is that of the block (the
plans one of whose first ``p`` inputs is ``tie_distance`` away; a ``(p, m)``
reference of :func:`~finite_empc.continuous.certify.first_input_margin`). The
candidate is periodic once a solve-time state repeats.

Per step the verdict is:

* ``"agrees"``: the optimum is certified, its first input (block) is within
  ``match`` of the candidate's, and every plan whose first input (one of the
  block's) is ``tie_distance`` away costs at least ``tie_tolerance`` more (the
  step is determined);
* ``"near-tie"``: the candidate's input starts an optimal plan, but other
  optimal first inputs are not excluded: the optimum is certified and its
  first input is within ``match`` of the candidate's, without the margin; or
  the optimum starts elsewhere and a certified search with the first input
  fixed to the candidate's
  (:func:`~finite_empc.continuous.certify.first_input_cost`) finds a plan
  within ``tie_tolerance`` of the optimum. An MPC with another tie-break may
  leave the candidate loop here;
* ``"differs"``: no optimal plan starts with the candidate's input: certified
  and determined, and the optimum's first input (an input of the block) is
  more than ``tie_distance`` from the candidate's; or that fixed-input search
  proves every plan starting with it ``tie_tolerance`` above the optimum. The
  MPC leaves the candidate loop here;
* ``"undetermined"``: anything else (a gap above the tolerance; a margin not
  proven or a first input between ``match`` and ``tie_distance`` away, where
  the fixed-input search ends at its limits).

The loop's verdict is that of its first step that neither agrees nor is a
near-tie: ``"refuted"`` (a ``"differs"``) or ``"undetermined"``; else
``"confirmed"`` when every step agrees, ``"consistent"`` when some are
near-ties: the candidate is then *an* MPC closed loop (every input it applies
starts an optimal plan), not proven the only one. Both cover every step up to
the cycle (or every given step, if the candidate is not periodic: then only
those steps).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .._args import check_horizon
from ..discount import as_discount
from ..errors import InfeasibleError
from ._cycles import repeat
from ._executor import run_tasks
from ._nlp import check_model, default_seed, initial_state
from .certify import DEFAULT_TIME_LIMIT, check_limits, first_input_cost, first_input_margin, solve_global
from .model import ContinuousModel
from .structure import require_structure

__all__ = ["StepCheck", "LoopCheck", "verify_closed_loop"]

#: Verdicts of a step and of a loop.
STEP_VERDICTS = ("agrees", "near-tie", "differs", "undetermined")
LOOP_VERDICTS = ("confirmed", "consistent", "refuted", "undetermined")


@dataclass(frozen=True)
class StepCheck:
    """One step of :func:`verify_closed_loop`: the certified optimum at the candidate's state ``x(step)``.

    Attributes
    ----------
    step : int
        The time ``t`` (a multiple of ``apply``).
    state, input : ndarray
        The candidate's state and (projected) input at this step; with
        ``apply = p > 1`` the input is the block ``u(t..t+K-1)``, shape
        ``(K, m)``, ``K = min(p, inputs left)``.
    value, gap : float
        The certified optimum's cost and its proven gap.
    certified : bool
        Gap within the solver's tolerance (1e-9 absolute and relative).
    first_input : ndarray
        The certified optimum's first input (with ``apply > 1``: its first ``K``, shape ``(K, m)``).
    distance : float
        ``max |first_input - input|``.
    margin : float
        Proven lower bound on how much more a plan whose first input (one of
        its first ``K``) is ``tie_distance`` from ``first_input`` costs
        (``inf``: no such plan).
    determined : bool
        ``margin >= tie_tolerance``.
    verdict : str
        ``"agrees"``, ``"near-tie"``, ``"differs"`` or ``"undetermined"`` (see the module docstring).
    nodes : int
        Branch-and-bound nodes of the solve, the margin and the fixed-input search.
    seconds : float
    candidate_value, candidate_bound : float
        The fixed-input search (:func:`~finite_empc.continuous.certify.first_input_cost`),
        where it ran: the best plan found that starts with the candidate's
        input, and the proven bound on all of them (NaN where it did not run).
    """

    step: int
    state: np.ndarray
    input: np.ndarray
    value: float
    gap: float
    certified: bool
    first_input: np.ndarray
    distance: float
    margin: float
    determined: bool
    verdict: str
    nodes: int
    seconds: float
    candidate_value: float = float("nan")
    candidate_bound: float = float("nan")


@dataclass(frozen=True)
class LoopCheck:
    """What :func:`verify_closed_loop` found.

    Attributes
    ----------
    horizon, apply : int
    discount : str
    states, inputs : ndarray
        The candidate loop as re-simulated (``len(inputs) + 1`` states) and its projected inputs.
    steps : tuple of StepCheck
        One per checked step: ``t = 0, apply, 2 apply, ...`` up to the cycle (or the inputs' end).
    periodic_from, period : int or None
        ``x(periodic_from) = x(periodic_from - period)`` to ``stop_periodic``,
        both multiples of ``apply`` (None: the candidate is not periodic within
        its inputs; every input was checked).
    verdict : str
        ``"confirmed"``, ``"consistent"``, ``"refuted"`` or ``"undetermined"``.
    decided_at : int or None
        The first step that neither agrees nor is a near-tie (None if
        confirmed or consistent).
    projection : float
        Largest change of a candidate input by the projection into the boxes.
    """

    horizon: int
    discount: str
    states: np.ndarray
    inputs: np.ndarray
    steps: tuple
    periodic_from: int | None
    period: int | None
    verdict: str
    decided_at: int | None
    projection: float
    apply: int = 1

    @property
    def worst_gap(self) -> float:
        """The largest certified gap over the checked steps."""
        return max((s.gap for s in self.steps), default=0.0)

    @property
    def near_ties(self) -> tuple:
        """The steps whose verdict is ``"near-tie"`` (up to :attr:`decided_at`, where the loop's verdict is made)."""
        end = math.inf if self.decided_at is None else self.decided_at
        return tuple(s.step for s in self.steps if s.verdict == "near-tie" and s.step < end)

    @property
    def least_margin(self) -> float:
        """The smallest proven margin over the checked steps."""
        return min((s.margin for s in self.steps), default=float("inf"))

    def summary(self) -> str:
        """One line: the verdict, where it was decided, gaps and margins."""
        where = (f" up to its cycle (period {self.period} from step {self.periodic_from})"
                 if self.periodic_from is not None else
                 f" of the {len(self.steps)} given" + (f" (solves of {self.apply} inputs each)" if self.apply > 1
                                                       else ""))
        many = "s" if len(self.near_ties) > 1 else ""
        ties = f"near-tie{many} at step{many} {', '.join(map(str, self.near_ties))}"
        head = {"confirmed": "confirmed: the certified MPC applies the candidate's input at every step" + where,
                "consistent": "consistent: the candidate's input starts a certified optimal plan at every step"
                              + where + f"; {ties} (other optimal inputs not excluded: the MPC loop is not proven "
                              "unique)",
                "refuted": f"refuted at step {self.decided_at}: the certified MPC applies another input there",
                "undetermined": f"undetermined at step {self.decided_at}"}[self.verdict]
        return (f"{head}; {sum(s.certified for s in self.steps)} of {len(self.steps)} steps certified, worst gap "
                f"{self.worst_gap:.1e}, "
                f"least margin {self.least_margin:.2e}")


def _cycle(states, tol, apply=1):
    """The first ``(t, q)`` with ``x(t) = x(t - q)`` to ``tol``, ``t`` and ``q`` multiples of ``apply`` (the solve
    times of p-step MPC), ``q <= max(12, apply)``; None if none."""
    for t in range(apply, len(states), apply):
        q = repeat(states, t, tol, apply, longest=max(12, apply))
        if q is not None:
            return t, q
    return None


def _check_step(args) -> StepCheck:
    model, t, x, u, seed, N, d, options = args
    t0 = time.perf_counter()
    entries = [("candidate", seed, True)] + [("default", s, True) for s in default_seed(model, N)]
    inputs, _, value, _, gap, certified, _, found, _, _ = solve_global(
        model, x, N, d, entries, tol=1e-12, max_iter=3000, time_limit=options["time_limit"])
    first = inputs[0] if u.ndim == 1 else inputs[:len(u)]  # a block of p-step MPC: its first K inputs
    tm = first_input_margin(model, x, N, d, first, options["tie_distance"], tie_tolerance=options["tie_tolerance"],
                            value=value, time_limit=options["time_limit"], warm=found)
    distance = float(np.abs(first - u).max())
    nodes, cost = found.nodes + tm.nodes, None
    if certified and distance <= options["match"]:
        verdict = "agrees" if tm.certified else "near-tie"
    elif certified and tm.certified and distance > options["tie_distance"]:
        verdict = "differs"
    elif certified:  # the optimum starts elsewhere, and no margin says that the candidate's input is worse
        cost = first_input_cost(model, x, N, d, u, value=value, tie_tolerance=options["tie_tolerance"], seeds=[seed],
                                time_limit=options["time_limit"], warm=found)
        nodes += cost.nodes
        verdict = "near-tie" if cost.optimal else "differs" if cost.worse else "undetermined"
    else:
        verdict = "undetermined"
    return StepCheck(step=t, state=x, input=u, value=value, gap=gap, certified=certified, first_input=first.copy(),
                     distance=distance, margin=tm.margin, determined=tm.certified, verdict=verdict,
                     nodes=nodes, seconds=time.perf_counter() - t0,
                     candidate_value=math.nan if cost is None else float(cost.value),
                     candidate_bound=math.nan if cost is None else float(cost.bound))


def verify_closed_loop(model: ContinuousModel, x0, horizon: int, discount, inputs, *, match: float = 1e-6,
                       tie_distance: float = 1e-3, tie_tolerance: float = 1e-6,
                       time_limit: float = DEFAULT_TIME_LIMIT, stop_periodic: float = 1e-10, apply: int = 1,
                       executor=None, progress=None) -> LoopCheck:
    """Whether the candidate loop from ``x0`` with ``inputs`` is the certified MPC closed loop ``mu_N``.

    See the module docstring for the verdicts. Each step's horizon-``N``
    problem is seeded with the candidate's own inputs from that step on (the
    cycle repeated, or the last input), and with the default seeds.

    Parameters
    ----------
    model : ContinuousModel
        With a ``LinearCubic`` structure (as ``solver="global"`` needs).
    x0 : array_like or str
        Initial state, or the name of one of ``model.initial_states``.
    horizon : int
        ``N``.
    discount : str, Discount or callable
        Weights ``w_N(k) >= 0`` (``"undiscounted"``, ``"linear"``, ...).
    inputs : array_like, shape (T, m)
        The candidate's applied inputs ``u(0..T-1)``; each is projected into
        the boxes (the change is :attr:`LoopCheck.projection`).
    match : float
        A step agrees when the certified first input is within this of the candidate's (max norm).
    tie_distance, tie_tolerance : float
        The tie margin (:func:`~finite_empc.continuous.certify.first_input_margin`).
    time_limit : float
        Seconds per certified search (the optimum, and each half-box of the margin).
    stop_periodic : float
        The candidate is periodic once a state repeats to this (max norm,
        period at most 12, or ``apply``); later steps are not checked.
    apply : int
        Inputs applied per solve, ``1 <= apply <= horizon`` (p-step MPC:
        ``apply = p``; see the module docstring).
    executor : concurrent.futures.Executor, optional
        Runs the steps (default: a process pool over the cores; see
        :func:`~finite_empc.continuous.sweep.loop_sweep`).
    progress : callable, optional
        ``progress(done, total)`` after each checked step.

    Returns
    -------
    LoopCheck

    Raises
    ------
    TypeError
        ``model`` not a ContinuousModel.
    ValueError
        ``inputs`` not of shape ``(T, m)`` with ``T >= 1`` finite values,
        nonpositive tolerances, ``match > tie_distance``, bad limits, ``apply``
        not in ``1..horizon``, a model without the structure.
    InfeasibleError
        A candidate input whose next state cannot be kept in ``X`` (naming the step).

    Examples
    --------
    >>> from finite_empc.continuous import oscillator_model, closed_loop
    >>> from concurrent.futures import ThreadPoolExecutor
    >>> m = oscillator_model()
    >>> cl = closed_loop(m, "x0^1", 2, "undiscounted", steps=3, solver="global")
    >>> with ThreadPoolExecutor(1) as ex:
    ...     check = verify_closed_loop(m, "x0^1", 2, "undiscounted", cl.inputs, executor=ex)
    >>> check.verdict, len(check.steps)
    ('confirmed', 1)
    """
    check_model(model)
    require_structure(model)
    N = check_horizon(horizon)
    p = check_horizon(apply, "apply")
    if p > N:
        raise ValueError(f"apply={apply}: expected at most horizon={N}")
    d = as_discount(discount)
    check_limits(time_limit, 0.0, 0.0)
    for name, v in (("match", match), ("tie_distance", tie_distance), ("tie_tolerance", tie_tolerance),
                    ("stop_periodic", stop_periodic)):
        if not (isinstance(v, (int, float)) and v > 0 and np.isfinite(v)):
            raise ValueError(f"{name}={v!r}: expected a finite number > 0")
    if match > tie_distance:
        raise ValueError(f"match={match!r} > tie_distance={tie_distance!r}: a step's first input would count as the "
                         "candidate's while a plan that far away may tie")
    U = np.asarray(inputs, dtype=float)
    if U.ndim == 1 and model.input_dim == 1:
        U = U[:, None]
    if U.ndim != 2 or U.shape[1] != model.input_dim or len(U) == 0:
        raise ValueError(f"inputs: expected shape (T, {model.input_dim}) with T >= 1, got {np.shape(inputs)}")
    if not np.all(np.isfinite(U)):
        bad = int(np.flatnonzero(~np.isfinite(U).all(axis=1))[0])
        raise ValueError(f"inputs[{bad}] = {U[bad].tolist()}: expected finite numbers")
    x = initial_state(model, x0)
    states, applied, projection = [x], [], 0.0
    for t, u in enumerate(U):
        u2, x, _, viol = model.project_input(x, u)
        if viol > 1e-12:
            raise InfeasibleError(f"inputs[{t}] = {u.tolist()} at x({t}) = {states[-1].tolist()}: no input near it "
                                  f"keeps the next state in the box (violation {viol:.3g})")
        projection = max(projection, float(np.abs(u2 - u).max()))  # clipping and correction together
        applied.append(u2)
        states.append(x)
    X, Ua = np.array(states), np.array(applied)
    cycle = _cycle(X, stop_periodic, p)
    periodic_from, period = cycle if cycle is not None else (None, None)
    T = periodic_from if cycle is not None else len(Ua)
    if cycle is not None:  # the candidate's inputs from each step on, the cycle repeated (seeds)
        ext = list(Ua[:T]) + [Ua[T - period + (i % period)] for i in range(N)]
    else:
        ext = list(Ua) + [Ua[-1]] * N
    ext = np.array(ext)
    options = dict(time_limit=float(time_limit), tie_distance=float(tie_distance), tie_tolerance=float(tie_tolerance),
                   match=float(match))
    # the input a step applies: u(t), or for p-step MPC the block u(t..t+p-1) (shorter where the inputs end)
    work = [(model, t, X[t].copy(), (Ua[t] if p == 1 else Ua[t:t + p]).copy(), ext[t:t + N].copy(), N, d, options)
            for t in range(0, T, p)]
    checks = tuple(run_tasks(_check_step, work, executor=executor, progress=progress))
    bad = next((s for s in checks if s.verdict not in ("agrees", "near-tie")), None)
    if bad is None:
        verdict = "consistent" if any(s.verdict == "near-tie" for s in checks) else "confirmed"
    else:
        verdict = "refuted" if bad.verdict == "differs" else "undetermined"
    return LoopCheck(horizon=N, discount=d.name, states=X, inputs=Ua, steps=checks, periodic_from=periodic_from,
                     period=period, verdict=verdict, decided_at=None if bad is None else bad.step,
                     projection=projection, apply=p)
