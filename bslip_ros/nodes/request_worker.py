"""Heavy service requests in a worker thread with a bounded queue (no rclpy here).

A service callback must never hold its executor for a long computation (the requests behind
it would wait, and with a shallow request queue be dropped), and must answer every request
exactly once. :class:`BoundedWorker` runs one job at a time in its own thread; a job whose
key is already queued or running is shared (the 50 requests of a burst for the same walker
cost one solve); beyond ``limit`` distinct jobs waiting it refuses at once, and the caller
answers ``success: false, "busy: N requests queued"``.

:class:`Pending` lets an rclpy coroutine callback wait for a job without blocking: it yields
until the job is done (the executor polls pending tasks each time it wakes; the worker wakes
it through ``wake``).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Hashable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

#: Distinct heavy jobs allowed to wait for the worker before requests are answered "busy".
DEFAULT_LIMIT = 8


class Busy(Exception):
    """The worker's queue is full; ``str()`` is the answer to give ("busy: N ...")."""


class BoundedWorker:
    """One worker thread, at most ``limit`` distinct jobs queued (running one included)."""

    def __init__(self, limit: int = DEFAULT_LIMIT, name: str = "bslip_worker",
                 wake: Callable[[], None] | None = None) -> None:
        self.limit = int(limit)
        self._wake = wake
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix=name)
        self._lock = threading.Lock()
        self._jobs: dict[Hashable, Future] = {}
        self._waiters = 0  # requests waiting for a job (shared ones counted each)

    @property
    def queued(self) -> int:
        """Requests waiting for a result now."""
        with self._lock:
            return self._waiters

    def submit(self, key: Hashable, job: Callable[[], Any]) -> Future:
        """The future of ``job`` (shared with a queued/running job of the same ``key``);
        raises :class:`Busy` when ``limit`` distinct jobs are waiting already."""
        with self._lock:
            fut = self._jobs.get(key)
            if fut is None:
                if len(self._jobs) >= self.limit:
                    raise Busy(f"busy: {self._waiters} requests queued ({len(self._jobs)} "
                               f"distinct jobs, limit {self.limit}); retry later")
                fut = self._pool.submit(self._run, key, job)
                self._jobs[key] = fut
            self._waiters += 1
        fut.add_done_callback(self._release)
        return fut

    def _run(self, key: Hashable, job: Callable[[], Any]) -> Any:
        try:
            return job()
        finally:
            with self._lock:
                self._jobs.pop(key, None)

    def _release(self, _fut: Future) -> None:
        with self._lock:
            self._waiters -= 1
        if self._wake is not None:
            self._wake()

    def shutdown(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)


class Pending:
    """``await Pending(future)`` inside an rclpy coroutine callback: the result (or raise)."""

    def __init__(self, future: Future) -> None:
        self.future = future

    def __await__(self):  # noqa: ANN204
        while not self.future.done():
            yield
        return self.future.result()
