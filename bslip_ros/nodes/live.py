"""The live view's ROS side: ``bslip_live`` subscribes to one walker and feeds the view.

:class:`LiveNode` subscribes to the walker's topics in its namespace (``odom``,
``leg{N}/wrench``, ``leg{N}/touchdown``, ``leg{N}/takeoff``, ``stride``) and to the
diagnostics (``/diagnostics``, the walker's statuses: ``hardware_id`` its namespace), and
shows them with
:class:`bslip_ros.live.view.FoxgloveView` at ``rate`` Hz of wall time. The 500 Hz streams
are read BEST_EFFORT with depth 1 (a view wants the latest sample: it matches a reliable and
a best-effort writer, never slows the walker), the events RELIABLE (every touchdown shown).

Run by ``bslip live`` (its own process, next to a running walker) and ``bslip-bringup --live``
(in the walker's process). docs/simulator.md "Live view".
"""

from __future__ import annotations

import sys

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from bslip_ros import interfaces as io
from bslip_ros.live.view import DEFAULT_PORT, FoxgloveView, WalkerState
from bslip_ros.nodes import messages as m

#: the latest sample only, from a reliable or best-effort writer
LATEST = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                    reliability=ReliabilityPolicy.BEST_EFFORT,
                    durability=DurabilityPolicy.VOLATILE)
#: every event (touchdown, takeoff, stride, diagnostics)
EVENTS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)


class LiveNode(Node):
    """See the module docstring. ``port`` 0 picks a free port (printed on stdout)."""

    def __init__(self, host: str = "127.0.0.1", port: int = DEFAULT_PORT, rate: float = 30.0,
                 trail_length: int = 400, namespace: str | None = None, **kwargs) -> None:
        super().__init__("bslip_live", namespace=namespace, **kwargs)
        ns = self.get_namespace()
        self.state = WalkerState(trail_length=trail_length)
        self.view = FoxgloveView(base=ns if ns != "/" else "/walker", host=host, port=port)
        self._ns = ns
        self.create_subscription(Odometry, io.ODOM, self._odom, LATEST)
        for leg in io.LEGS:
            self.create_subscription(WrenchStamped, io.wrench_topic(leg),
                                     lambda msg, leg=leg: self._wrench(leg, msg), LATEST)
            self.create_subscription(PointStamped, io.touchdown_topic(leg),
                                     lambda msg, leg=leg: self._touchdown(leg, msg), EVENTS)
            self.create_subscription(PointStamped, io.takeoff_topic(leg),
                                     lambda msg, leg=leg: self._takeoff(leg, msg), EVENTS)
        self.create_subscription(PoseStamped, io.STRIDE, self._stride, EVENTS)
        self.create_subscription(DiagnosticArray, io.DIAGNOSTICS, self._diagnostics, EVENTS)
        self.create_timer(1.0 / float(rate), self._frame)
        print(f"bslip live: serving walker {ns} to Foxglove on {self.view.url} "
              f"(channels under {self.view.base}/)", flush=True)

    def _odom(self, msg: Odometry) -> None:
        p, v = msg.pose.pose.position, msg.twist.twist.linear
        self.state.com_sample(m.ns_of(msg.header.stamp), (p.x, p.y, p.z), (v.x, v.y, v.z))

    def _wrench(self, leg: int, msg: WrenchStamped) -> None:
        self.state.force_sample(leg, m.xyz(msg.wrench.force))

    def _touchdown(self, leg: int, msg: PointStamped) -> None:
        self.state.touchdown(leg, m.ns_of(msg.header.stamp), m.xyz(msg.point))

    def _takeoff(self, leg: int, msg: PointStamped) -> None:
        self.state.takeoff(leg, m.ns_of(msg.header.stamp), m.xyz(msg.point))

    def _stride(self, msg: PoseStamped) -> None:
        self.state.stride(m.ns_of(msg.header.stamp), m.xyz(msg.pose.position),
                          m.quaternion_yaw(msg.pose.orientation))

    def _diagnostics(self, msg: DiagnosticArray) -> None:
        stamp = m.ns_of(msg.header.stamp)
        for status in msg.status:
            if status.hardware_id != self._ns:
                continue  # another walker's (hardware_id: its namespace)
            self.state.diagnostic(stamp, int.from_bytes(bytes(status.level), "little")
                                  if isinstance(status.level, bytes) else int(status.level),
                                  status.name, status.message,
                                  [(kv.key, kv.value) for kv in status.values])

    def _frame(self) -> None:
        self.view.frame(self.state)

    def destroy_node(self) -> None:
        self.view.close()
        print(f"bslip live: {self.state.samples} samples received, sent per channel: "
              f"{self.view.logged}", file=sys.stderr, flush=True)
        super().destroy_node()
