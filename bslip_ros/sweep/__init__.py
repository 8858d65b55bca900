"""The sweep engine: run many independent tasks serially, on local cores or on Dask.

One engine serves the Figure 3 maps, the energy scans and Table 1.

Simple API (for independent tasks, e.g. Table 1's re-solves at +-h)::

    from bslip_ros.sweep import run_tasks
    results = run_tasks(func, tasks, workers=None, scheduler=None, progress=True)

- ``func`` is a module-level (picklable) function called as ``func(task)`` for each element of
  ``tasks``; ``results[i] == func(tasks[i])``, always in task order, whatever the back-end.
- ``workers``: ``None`` = every available core (a local process pool), ``1`` = serial in this
  process (no pool), ``n`` = n processes.
- ``scheduler``: ``None`` (local), ``"local"`` (a Dask ``LocalCluster`` with ``workers``
  single-threaded worker processes), or a Dask scheduler address such as
  ``"tcp://host:8786"`` (the cluster's workers must have :mod:`bslip_ros` installed).
- ``progress``: a tqdm bar on stderr, shown only if the sweep lasts more than one second.
- ``on_result(index, result)``: optional callback in the calling process as each task
  finishes (in completion order), e.g. to write results to a file as they come.
- An exception raised by a task is re-raised in the caller.

Dependent sweeps (the maps) use :func:`engine_context` and submit tasks whose arguments come
only from results already returned, so the output is identical to a serial run (see
:mod:`bslip_ros.figures.radius_map` for the deterministic scheme).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from typing import Any

from bslip_ros.sweep.engine import (
    DaskEngine,
    Engine,
    ProcessEngine,
    SerialEngine,
    available_cores,
    engine_context,
    open_engine,
    validate_scheduler,
    validate_workers,
)

__all__ = [
    "DaskEngine", "Engine", "ProcessEngine", "SerialEngine", "available_cores",
    "engine_context", "open_engine", "progress_bar", "run_tasks", "validate_scheduler",
    "validate_workers",
]


def progress_bar(total: int | None, desc: str, enabled: bool = True, unit: str = "task"):
    """A tqdm progress bar on stderr that appears only after 1 s (``enabled=False``: silent)."""
    from tqdm import tqdm

    tqdm.monitor_interval = 0  # no monitor thread (we fork worker processes)
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, delay=1.0,
                disable=not enabled, leave=False, dynamic_ncols=True)


def run_tasks(
    func: Callable[[Any], Any],
    tasks: Sequence[Any],
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    desc: str = "sweep",
    on_result: Callable[[int, Any], None] | None = None,
) -> list[Any]:
    """Run ``func(task)`` for every task; return the results in task order (see module doc)."""
    tasks = list(tasks)
    results: list[Any] = [None] * len(tasks)
    if not tasks:
        return results
    if scheduler is None and workers is None:
        workers = min(available_cores(), len(tasks))
    with engine_context(workers, scheduler) as engine, \
            progress_bar(len(tasks), desc, progress) as bar:
        index_of = {}
        futures = []
        for i, task in enumerate(tasks):
            future = engine.submit(func, task)
            index_of[id(future)] = i
            futures.append(future)
        for future in engine.as_completed(futures):
            i = index_of[id(future)]
            results[i] = future.result()
            if on_result is not None:
                on_result(i, results[i])
            bar.update(1)
    return results
