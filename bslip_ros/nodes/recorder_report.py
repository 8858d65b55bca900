"""What the recorder reports: a closed bag's summary and a storage failure's diagnostics.

:func:`bag_info` is the JSON of ``~/stop_recording`` (README "Analyzer and bags");
:class:`FailureReport` holds the last storage failure (disk full, I/O error, bag removed) as a
``diagnostic_msgs/DiagnosticStatus`` (ERROR) and republishes it every
:data:`FAILURE_PERIOD_S` while it lasts (diagnostics are periodic: a monitor that subscribes
or matches late still sees it), until a new bag opens (:meth:`FailureReport.clear`).
"""

from __future__ import annotations

import contextlib
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from bslip_ros.bags.loss import LossCounter
from bslip_ros.bags.recorder import BagRecorder, StorageError
from bslip_ros.interfaces import DIAGNOSTICS
from bslip_ros.nodes.diagnostic_names import hardware_id, status_name

#: period (s, wall) of the storage failure's diagnostics status while it lasts
FAILURE_PERIOD_S = 1.0


def bag_info(rec: BagRecorder, drained: int, loss: LossCounter | None = None) -> dict:
    """The summary of the closed bag ``rec`` (``drained``: messages taken at stop; ``loss``:
    messages lost between the simulator and the bag, :mod:`bslip_ros.bags.loss`)."""
    stats = rec.stats
    return {
        "bag": str(rec.path),
        "counts": rec.counts,
        "messages": sum(rec.counts.values()),
        "write_latency_us": {
            "mean": 1e6 * stats.total / stats.n if stats.n else None,
            "max": 1e6 * stats.max if stats.n else None,
        },
        "chunks": rec.chunks_written,
        "drained_at_stop": drained,
        "loss": (loss or LossCounter()).report(),  # last: the bag and its counts lead
    }


class FailureReport:
    """The current storage failure of ``node``'s recorder, published on ``diagnostics``."""

    def __init__(self, node: Node) -> None:
        self._node = node
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS, 100)
        self.status: DiagnosticStatus | None = None
        #: the failure in words (None before the first)
        self.text: str | None = None
        self._due = 0.0
        self._lost = 0  # the loss count last reported

    def report(self, rec: BagRecorder, exc: StorageError) -> None:
        """Log the failure of bag ``rec`` (ERROR) and publish it (now and periodically)."""
        node = self._node
        self.text = (f"recording stopped: {exc}; {rec.path} keeps its complete chunks (run "
                     f"'bslip bag-reindex {rec.path}' for metadata.yaml); the node keeps "
                     "running")
        node.get_logger().error(self.text)
        status = DiagnosticStatus(level=DiagnosticStatus.ERROR,
                                  name=status_name(node, "recorder"),
                                  message=f"recording stopped: {exc}",
                                  hardware_id=hardware_id(node))
        status.values = [KeyValue(key="bag", value=str(rec.path)),
                         KeyValue(key="reason", value=str(exc)),
                         KeyValue(key="messages written", value=str(sum(rec.counts.values())))]
        self.status = status
        self.publish()

    def loss(self, rec: BagRecorder | None, counter: LossCounter) -> None:
        """Messages lost into bag ``rec`` so far: a WARN status (published now and
        periodically, so the bag records it too) once the count grows; logged once per
        growth."""
        total = counter.total()
        if not total or total == self._lost:
            return
        self._lost = total
        node = self._node
        lost = {t: n for t, n in counter.lost.items() if n}
        where = "" if rec is None else f" into {rec.path}"
        node.get_logger().warning(f"{total} messages lost between the simulator and the "
                                  f"recorder{where}: {lost}", throttle_duration_sec=5.0)
        status = DiagnosticStatus(level=DiagnosticStatus.WARN,
                                  name=status_name(node, "recorder"),
                                  message=f"{total} messages lost{where}",
                                  hardware_id=hardware_id(node))
        status.values = [KeyValue(key="messages lost", value=str(total)),
                         *(KeyValue(key=f"lost {t}", value=str(n)) for t, n in lost.items())]
        self.status = status
        self.publish()

    def clear(self) -> None:
        """Recording again: the failure is no longer current."""
        self.status = None
        self._lost = 0

    def tick(self) -> None:
        """Republish the current failure when it is due."""
        if self.status is not None and time.monotonic() >= self._due:
            self.publish()

    def publish(self) -> None:
        """Publish the current storage failure on ``diagnostics``."""
        if self.status is None:
            return
        self._due = time.monotonic() + FAILURE_PERIOD_S
        msg = DiagnosticArray(status=[self.status])
        msg.header.stamp = self._node.get_clock().now().to_msg()
        with contextlib.suppress(Exception):  # never let reporting crash the node
            self._pub.publish(msg)
