"""Running independent tasks through a ``concurrent.futures`` executor (private).

Shared by :func:`~finite_empc.continuous.sweep.loop_sweep` (one task per
closed loop) and :func:`~finite_empc.continuous.verify.verify_closed_loop`
(one task per MPC step of a candidate loop). The caller may pass any executor
with ``map`` (and ``submit`` for progress); the default is a process pool over
the cores, whose workers, where the platform forks, inherit the tasks instead
of receiving them by pickle.
"""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor, as_completed

__all__ = ["run_tasks"]

#: A forked worker's function and items (set in the worker by :func:`_receive`, the pool's initializer).
_FORKED: list = []


def _receive(fn, items):
    _FORKED[:] = [fn, items]


def _forked(i: int):
    fn, items = _FORKED
    return fn(items[i])


def _run(executor, fn, items, progress) -> list:
    """``[fn(x) for x in items]`` on ``executor``, in order; ``progress(done, total)`` after each finished one."""
    if progress is None:
        return list(executor.map(fn, items))
    futures = {executor.submit(fn, x): i for i, x in enumerate(items)}
    out = [None] * len(items)
    for done, future in enumerate(as_completed(futures), 1):
        out[futures[future]] = future.result()
        progress(done, len(items))
    return out


def run_tasks(fn, items, *, executor=None, progress=None) -> list:
    """``[fn(x) for x in items]``, in order, on ``executor`` or on a process pool over the cores.

    ``fn`` must be a module-level function (pickled by reference); with a
    caller's executor the items travel by pickle, with the default pool they
    are inherited by fork where the platform forks. ``progress(done, total)``
    is called after each finished item. A caller's executor is left running.
    """
    items = list(items)
    if progress is not None and not callable(progress):
        raise TypeError(f"progress: expected a callable progress(done, total), got {type(progress).__name__}")
    if executor is not None:
        return _run(executor, fn, items, progress)
    if not items:
        return []
    jobs = max(1, min(len(items), os.cpu_count() or 1))
    if "fork" not in multiprocessing.get_all_start_methods():
        with ProcessPoolExecutor(jobs) as pool:
            return _run(pool, fn, items, progress)
    # under fork a worker's initargs are inherited, not pickled: each pool gets its own work, no shared global
    with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("fork"), initializer=_receive,
                             initargs=(fn, items)) as pool:
        return _run(pool, _forked, list(range(len(items))), progress)
