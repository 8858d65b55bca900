"""Walker updates checked for a periodic gait in a worker thread (ROS-free).

A front end that accepts a walker update cheaply (types and ranges, the core's checks) and
must not solve while accepting it (a ROS on-set parameter callback) hands the new walker to
:meth:`WalkerUpdates.check`; the solve (:func:`bslip_ros.session.start.check_gait`, which
never raises) runs in one worker thread, in order. The front end collects the outcomes with
:meth:`WalkerUpdates.done` (in submission order) on its own thread: apply the walker of a
passed check, keep the walker it has for a failed one and set its parameters back to
:attr:`WalkerUpdates.walking` (:meth:`WalkerUpdates.set_back`).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from concurrent.futures import Future, ThreadPoolExecutor

from bslip_ros.model import PeriodicSolution, WalkerParams

from .start import GaitCheck, check_gait


def _same(a: object, b: object) -> bool:
    """Equal values (NaN equals NaN: "derived")."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


class WalkerUpdates:
    """Gait checks of walker updates, in submission order (see module docstring).

    ``walking``: the flat parameter values of the walker that walks (updated by every
    passed check)."""

    def __init__(self, walking: Mapping[str, object]) -> None:
        self.walking = dict(walking)
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="bslip_gait_check")
        self._queue: deque[tuple[Future, dict]] = deque()
        #: updates whose gait check failed (since the start)
        self.refused = 0

    def check(self, params: WalkerParams, values: Mapping[str, object],
              previous: PeriodicSolution | None = None) -> None:
        """Check ``params`` (flat parameter ``values``) for a periodic gait, in the worker
        (from ``previous``'s x_c)."""
        self._queue.append((self._pool.submit(check_gait, params, previous), dict(values)))

    @property
    def pending(self) -> bool:
        """Some update is waiting for its outcome (checking, or not collected yet)."""
        return bool(self._queue)

    def done(self) -> list[tuple[GaitCheck, dict]]:
        """The outcomes ready so far, in submission order, with their values (collected:
        each is returned once)."""
        out = []
        while self._queue and self._queue[0][0].done():
            future, values = self._queue.popleft()
            result = future.result()
            if result.ok:
                self.walking = values
            else:
                self.refused += 1
            out.append((result, values))
        return out

    def set_back(self, current: Mapping[str, object]) -> dict[str, object]:
        """The parameters (name -> value) to set so that ``current`` shows the walker that
        walks again; {} when nothing differs or a later update is still pending."""
        if self.pending:
            return {}
        return {name: value for name, value in self.walking.items()
                if name in current and not _same(current[name], value)}

    def shutdown(self) -> None:
        """Stop the worker (a running check finishes in the background)."""
        self._pool.shutdown(wait=False, cancel_futures=True)
