"""Many continuous closed loops through a ``concurrent.futures`` executor: :func:`loop_sweep`.

A sweep of certified (or local) closed loops over horizons, schemes and
initial states is embarrassingly parallel: each loop is one task. The caller
may pass any executor with ``map`` (``concurrent.futures`` semantics): the
default is a process pool over the cores; a ``dask.distributed`` client's
``client.get_executor()`` runs the same sweep on a cluster. Tasks travel by
pickle: a model built by :mod:`~finite_empc.continuous.examples` pickles by
its recipe (``ContinuousModel.recipe``), other models need an executor that
pickles closures (dask's cloudpickle) or threads. The default pool, where the
platform can fork (Linux), hands the tasks to its workers by fork instead, so
that unpicklable options (a seeding grid and its DP solutions) work there too.
"""

from __future__ import annotations

from ._executor import run_tasks
from .loop import closed_loop
from .model import ContinuousModel
from .results import ContinuousClosedLoop

__all__ = ["loop_sweep"]

#: The keys a task may set (the rest of closed_loop's options are shared by all tasks).
TASK_KEYS = ("x0", "horizon", "discount", "steps", "apply", "solution")


def _one(args):
    model, task, options = args
    return closed_loop(model, **task, **options)


def loop_sweep(model: ContinuousModel, tasks, *, executor=None, progress=None, **options) -> list[ContinuousClosedLoop]:
    """``[closed_loop(model, **task, **options) for task in tasks]``, run by ``executor``.

    Parameters
    ----------
    model : ContinuousModel
    tasks : iterable of dict
        Each with ``x0`` and ``horizon`` and optionally ``discount``,
        ``steps``, ``apply``, ``solution`` (the arguments of
        :func:`~finite_empc.continuous.loop.closed_loop` that vary; a
        ``solution``, the grid DP of the task's discount, is pickled with the task).
    executor : concurrent.futures.Executor, optional
        Anything with ``map(fn, iterable)``, e.g. a ``ProcessPoolExecutor``,
        a ``ThreadPoolExecutor`` or ``dask.distributed.Client(...).get_executor()``.
        Default: a process pool over ``os.cpu_count()`` processes, shut down
        afterwards (a caller's executor is left running); where the platform
        forks, its workers get the tasks by fork (nothing is pickled on the way
        in), elsewhere by pickle.
    progress : callable, optional
        ``progress(done, total)`` after each finished loop (then the executor
        needs ``submit``, as every ``concurrent.futures`` executor has).
    **options
        Shared options of ``closed_loop`` (``solver="global"``,
        ``check_ties=True``, ``l_star``, ...).

    Returns
    -------
    list of ContinuousClosedLoop
        In the order of ``tasks``.

    Raises
    ------
    TypeError, ValueError
        A task that is not a dict, lacks ``x0`` or ``horizon``, or sets a key
        other than :data:`TASK_KEYS`; a shared option that is a task key.

    Examples
    --------
    >>> from concurrent.futures import ThreadPoolExecutor
    >>> from finite_empc.continuous.examples import growth_model
    >>> with ThreadPoolExecutor(2) as ex:
    ...     loops = loop_sweep(growth_model(), [{"x0": "x0", "horizon": N} for N in (1, 2)], executor=ex,
    ...                        discount="undiscounted", steps=5)
    >>> [loop.horizon for loop in loops]
    [1, 2]
    """
    if not isinstance(model, ContinuousModel):
        raise TypeError(f"model: expected a ContinuousModel, got {type(model).__name__}")
    shared = sorted(set(options) & {"x0", "horizon"})
    if shared:
        raise ValueError(f"{', '.join(shared)}: per-task arguments; put them into each task")
    tasks = list(tasks)
    for i, task in enumerate(tasks):
        if not isinstance(task, dict):
            raise TypeError(f"tasks[{i}]: expected a dict such as {{'x0': ..., 'horizon': N}}, got {type(task).__name__}")
        missing = [k for k in ("x0", "horizon") if k not in task]
        unknown = sorted(set(task) - set(TASK_KEYS))
        if missing or unknown:
            raise ValueError(f"tasks[{i}]: " + (f"missing {', '.join(missing)}" if missing else
                                                f"unknown keys {', '.join(unknown)} (allowed: {', '.join(TASK_KEYS)})"))
    work = [(model, task, options) for task in tasks]
    return run_tasks(_one, work, executor=executor, progress=progress)
