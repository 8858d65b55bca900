"""The measured walking radius from stride poses (ROS-free).

A :class:`RadiusMonitor` keeps the CoM pose at every Poincaré section it is given (stamp,
x, y, heading yaw; the simulator's ``stride`` topic) and measures the walking radius of the
last N strides with the bag analysis' estimator (:func:`bslip_ros.bags.analysis.stride_radii`,
:func:`~bslip_ros.bags.analysis.summarize_radii`): per stride the signed curvature
2 sin(gamma/2) / d, then their mean and spread. A stamp earlier than the last one starts a new
run (sim time went backwards: a restarted simulator or a replay). Thread-safe: poses come in
on one thread, the radius is read on another.
"""

from __future__ import annotations

import threading
from collections import deque

from bslip_ros.bags.analysis import stride_radii, summarize_radii

#: stride poses remembered (the window of a request is at most this long)
MEMORY = 100_000


class RadiusMonitor:
    """Stride poses (stamp ns, x m, y m, yaw rad) and the radius of the last strides."""

    def __init__(self, memory: int = MEMORY) -> None:
        self.poses: deque[tuple[int, float, float, float]] = deque(maxlen=memory)
        self._lock = threading.Lock()

    def add(self, stamp_ns: int, x: float, y: float, yaw: float) -> None:
        """One stride pose; an earlier stamp than the last one starts a new run."""
        with self._lock:
            if self.poses and stamp_ns < self.poses[-1][0]:
                self.poses.clear()
            self.poses.append((int(stamp_ns), float(x), float(y), float(yaw)))

    def measured(self, window: int) -> dict:
        """The radius summary of the last ``window`` strides (``summarize_radii``'s keys plus
        ``window`` and ``stride_stamps`` in s); ValueError with fewer than 2 poses."""
        with self._lock:
            poses = list(self.poses)[-(int(window) + 1):]
        if len(poses) < 2:
            raise ValueError(f"need at least 2 stride poses on 'stride' to measure a radius, "
                             f"have {len(poses)}")
        out = summarize_radii(stride_radii([p[1] for p in poses], [p[2] for p in poses],
                                           [p[3] for p in poses]))
        out["window"] = int(window)
        out["stride_stamps"] = [p[0] * 1e-9 for p in poses]
        return out
