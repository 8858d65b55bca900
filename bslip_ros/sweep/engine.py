"""Execution back-ends of the sweep engine: serial, a local process pool, or Dask.

Every back-end offers the same two operations, ``submit(func, *args) -> future`` and
``as_completed(futures) -> iterator of futures``; futures have ``.result()``. Nothing here
distributes work itself: the local back-end is :class:`concurrent.futures.ProcessPoolExecutor`
and the distributed one is a :class:`distributed.Client` (optionally on a ``LocalCluster``).

Results never depend on the back-end: a task's output is a pure function of its arguments,
and callers decide *what* to submit only from results already returned (see
:mod:`bslip_ros.sweep`).
"""

from __future__ import annotations

import concurrent.futures as cf
import logging
import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator
from typing import Any


def available_cores() -> int:
    """Number of CPU cores this process may run on (at least 1)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def validate_workers(workers: int | None) -> int:
    """Return the worker count to use: ``None`` -> all available cores.

    Raises ``ValueError`` naming the parameter for a count < 1.
    """
    if workers is None:
        return available_cores()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers = {workers!r} is out of range: must be an integer >= 1")
    return workers


def validate_scheduler(scheduler: str | None) -> str | None:
    """Check a Dask scheduler spec: ``None``, ``"local"`` or an address like ``tcp://host:8786``."""
    if scheduler is None or scheduler == "local":
        return scheduler
    if not isinstance(scheduler, str) or "://" not in scheduler:
        raise ValueError(
            f"scheduler = {scheduler!r} is not valid: must be 'local' (a Dask LocalCluster) "
            "or a Dask scheduler address such as tcp://host:8786"
        )
    return scheduler


class SerialEngine:
    """Runs each task in this process at submission time (the reference for all others)."""

    name = "serial"
    workers = 1

    def submit(self, func: Callable[..., Any], *args: Any) -> cf.Future:
        future: cf.Future = cf.Future()
        try:
            future.set_result(func(*args))
        except BaseException as exc:  # noqa: BLE001 - re-raised by .result()
            if isinstance(exc, KeyboardInterrupt):
                raise
            future.set_exception(exc)
        return future

    def as_completed(self, futures: Iterable[cf.Future]) -> Iterator[cf.Future]:
        return iter(list(futures))

    def close(self) -> None:
        pass


class ProcessEngine:
    """A local :class:`~concurrent.futures.ProcessPoolExecutor` with ``workers`` processes.

    Workers are forked (on Linux) so that JIT-compiled code already loaded in the parent is
    reused; they are started at the first submission.
    """

    name = "processes"

    def __init__(self, workers: int) -> None:
        self.workers = workers
        method = "fork" if "fork" in multiprocessing.get_all_start_methods() else None
        context = multiprocessing.get_context(method)
        self._pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=context)

    def submit(self, func: Callable[..., Any], *args: Any) -> cf.Future:
        return self._pool.submit(func, *args)

    def as_completed(self, futures: Iterable[cf.Future]) -> Iterator[cf.Future]:
        return cf.as_completed(list(futures))

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class DaskEngine:
    """A :class:`distributed.Client` on a scheduler address or on a new ``LocalCluster``.

    On a remote cluster the workers must be able to import :mod:`bslip_ros` (install the
    package on them); task functions are sent by reference.
    """

    name = "dask"

    def __init__(self, scheduler: str, workers: int | None = None) -> None:
        from distributed import Client, LocalCluster

        self._cluster = None
        if scheduler == "local":
            n = validate_workers(workers)
            self._cluster = LocalCluster(
                n_workers=n, threads_per_worker=1, processes=True,
                dashboard_address=":0", silence_logs=logging.ERROR,
            )
            self._client = Client(self._cluster)
        else:
            self._client = Client(scheduler)
        self.workers = max(1, len(self._client.scheduler_info().get("workers", {})))

    def submit(self, func: Callable[..., Any], *args: Any) -> Any:
        return self._client.submit(func, *args, pure=False)

    def as_completed(self, futures: Iterable[Any]) -> Iterator[Any]:
        from distributed import as_completed

        return iter(as_completed(list(futures)))

    def close(self) -> None:
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()


Engine = SerialEngine | ProcessEngine | DaskEngine


def open_engine(workers: int | None = None, scheduler: str | None = None) -> Engine:
    """Pick the back-end: Dask when ``scheduler`` is given, else processes, serial for 1 worker.

    Use as a context manager via :func:`engine_context` or call ``close()`` when done.
    """
    scheduler = validate_scheduler(scheduler)
    if scheduler is not None:
        return DaskEngine(scheduler, workers)
    n = validate_workers(workers)
    if n == 1:
        return SerialEngine()
    return ProcessEngine(n)


class engine_context:  # noqa: N801 - used like a function
    """``with engine_context(workers, scheduler) as engine:`` opens and closes a back-end."""

    def __init__(self, workers: int | None = None, scheduler: str | None = None) -> None:
        self._engine = open_engine(workers, scheduler)

    def __enter__(self) -> Engine:
        return self._engine

    def __exit__(self, *exc: object) -> None:
        self._engine.close()
