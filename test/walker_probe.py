"""Test-side helpers for the simulator / controller node tests.

:class:`WalkerProbe` subscribes (in the test process) to every simulator topic with a deep
reliable queue and keeps each message with its stamp; :func:`node_args` builds the
``--ros-args`` of an executable from a config file and per-node overrides (node-specific
``-p node:name:=value``, which beats the file's blocks); :func:`set_parameters` calls a
node's real ``set_parameters`` service. The physics checks in the tests compute everything
from these standard messages and the core (``bslip_ros.model``), never from node internals.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_helpers import RosTestNode, call_service, spin_until
from visualization_msgs.msg import MarkerArray

from bslip_ros import interfaces as io
from bslip_ros.model import state_to_xc
from bslip_ros.nodes.topic_qos import contract_qos

CONFIG = Path(__file__).resolve().parents[1] / "config"
SIM = "bslip_simulator"
CTRL = "bslip_controller"


def _fmt(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(_fmt(v) for v in value) + "]"
    return str(value)


def node_args(executable: str, node: str, config: str | None = None, **params: object
              ) -> list[str]:
    """``[executable, --ros-args, --params-file config/<config>, -p node:k:=v ...]``."""
    argv = [executable, "--ros-args"]
    if config:
        argv += ["--params-file", str(CONFIG / config)]
    for key, value in params.items():
        argv += ["-p", f"{node}:{key}:={_fmt(value)}"]
    return argv


def ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def xyz(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


def yaw(q) -> float:
    return 2.0 * math.atan2(q.z, q.w)


def odometry_state(o: Odometry) -> np.ndarray:
    """[x, y, z, vx, vy, vz] of an Odometry (odom or a swing request)."""
    return np.concatenate([xyz(o.pose.pose.position), xyz(o.twist.twist.linear)])


class WalkerProbe:
    """Everything the simulator publishes (and a controller's placements), as received by a
    test node."""

    EVENT_TOPICS = tuple(io.touchdown_topic(leg) for leg in io.LEGS) + tuple(
        io.takeoff_topic(leg) for leg in io.LEGS)

    def __init__(self, handle: RosTestNode, depth: int = 50000,
                 topics: tuple[str, ...] | None = None) -> None:
        """``topics``: subscribe to only these of the simulator's (relative names, e.g.
        ``("odom",)``; default all, and the placements): a test that reads odom alone then
        keeps up at 500 Hz on a busy machine."""
        self.handle = handle
        node = handle.node
        qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
        self.odom: list[Odometry] = []
        self.wrench: dict[int, list[WrenchStamped]] = {1: [], 2: []}
        self.events: dict[str, list[PointStamped]] = {t: [] for t in self.EVENT_TOPICS}
        self.strides: list[PoseStamped] = []
        self.com_pose: list[PoseStamped] = []
        self.markers: list[MarkerArray] = []
        self.diagnostics: list[DiagnosticArray] = []
        #: swing requests (simulator) and placements (a controller) per leg
        self.swing: dict[int, list[Odometry]] = {1: [], 2: []}
        self.placement: dict[int, list[Vector3Stamped]] = {1: [], 2: []}
        self.odom_arrival: list[float] = []  # time.monotonic() when each odom was taken
        #: resolved topic name -> the list its messages go to (see :meth:`receive_all`)
        self.received: dict[str, list] = {}
        self._placement_subs: list = []

        def subscribe(msg_type, topic: str, kept: list, callback=None) -> None:
            if topics is not None and topic not in topics:
                return
            sub = node.create_subscription(msg_type, topic, callback or kept.append, qos)
            self.received[sub.topic_name] = kept

        subscribe(Odometry, "odom", self.odom, self._on_odom)
        for leg in (1, 2):
            subscribe(WrenchStamped, f"leg{leg}/wrench", self.wrench[leg])
        for topic in self.EVENT_TOPICS:
            subscribe(PointStamped, topic, self.events[topic])
        subscribe(PoseStamped, "stride", self.strides)
        subscribe(PoseStamped, "com_pose", self.com_pose)
        subscribe(MarkerArray, "markers", self.markers)
        subscribe(DiagnosticArray, "diagnostics", self.diagnostics)
        for leg in io.LEGS:
            subscribe(Odometry, io.swing_topic(leg), self.swing[leg])
            # not the simulator's: kept out of ``received`` (see receive_all); read as a
            # recorder does (TRANSIENT_LOCAL, bslip_ros.nodes.topic_qos)
            if topics is not None:
                continue
            self._placement_subs.append(node.create_subscription(
                Vector3Stamped, io.placement_topic(leg), self.placement[leg].append,
                contract_qos(depth)))

    def sees_a_controller(self, timeout: float = 30.0) -> bool:
        """Spin until both placement subscriptions matched a controller's publisher
        (placements are TRANSIENT_LOCAL: answers sent before that are received too, but a
        controller that is not yet seen cannot be waited for)."""
        return self.spin_until(lambda: all(sub.get_publisher_count() >= 1
                                           for sub in self._placement_subs), timeout)

    def _on_odom(self, msg: Odometry) -> None:
        self.odom.append(msg)
        self.odom_arrival.append(time.monotonic())

    def spin_until(self, predicate, timeout: float) -> bool:
        return spin_until(self.handle.executor, predicate, timeout)

    def drain(self, seconds: float = 0.5) -> None:
        """Spin a little longer so queued messages are taken."""
        spin_until(self.handle.executor, lambda: False, seconds)

    def receive_all(self, published: dict[str, int], timeout: float = 30.0) -> None:
        """Spin until each topic of the probe has received as many messages as ``published``
        (the simulator's own counts, :func:`ros_helpers.published_per_topic`) says went out.

        ``/diagnostics`` is not waited for: the simulator publishes it from its start, before
        this probe's subscription may have matched (VOLATILE), so the first ones can be
        missed without any loss in delivery."""
        wanted = {t: n for t, n in published.items() if t in self.received}
        unknown = set(self.received) - set(wanted) - {"/diagnostics"}
        assert not unknown, f"no publication counts for {sorted(unknown)}: {published}"
        wanted.pop("/diagnostics", None)

        def behind() -> dict[str, tuple[int, int]]:  # topic: (received, published)
            return {t: (len(self.received[t]), n) for t, n in wanted.items()
                    if len(self.received[t]) < n}

        assert self.spin_until(lambda: not behind(), timeout), \
            f"probe still behind after {timeout} s, topic: (received, published): {behind()}"

    def drain_until_quiet(self, quiet: float = 1.0, timeout: float = 30.0) -> None:
        """Spin until no odom arrived for ``quiet`` s (the queues are empty)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            n = len(self.odom)
            self.drain(quiet)
            if len(self.odom) == n:
                return

    # --- derived views ------------------------------------------------------------------
    def event_sequence(self) -> list[tuple[int, str, int, np.ndarray]]:
        """(stamp ns, kind, leg, point) of every event, sorted by stamp."""
        out = []
        for topic, msgs in self.events.items():
            leg, kind = int(topic[3]), topic.split("/")[1]
            out += [(ns(msg.header.stamp), kind, leg, xyz(msg.point)) for msg in msgs]
        return sorted(out, key=lambda e: e[0])

    def odom_by_stamp(self) -> dict[int, np.ndarray]:
        return {ns(o.header.stamp): odometry_state(o) for o in self.odom}

    def section_xcs(self) -> list[np.ndarray]:
        """x_c at each stride pose after the start, from the state at that stamp (odom, or
        leg 2's swing request, which is opened at the section) and the last leg-1 touchdown
        point before it (docs/model.md: l1 = |r - p1|, zeta)."""
        states = self.odom_by_stamp()
        states.update((ns(o.header.stamp), odometry_state(o)) for o in self.swing[2])
        td1 = sorted((ns(p.header.stamp), xyz(p.point)) for p in self.events["leg1/touchdown"])
        out = []
        for pose in self.strides[1:]:
            t = ns(pose.header.stamp)
            before = [p for s, p in td1 if s < t]
            if not before or t not in states:
                break
            out.append(state_to_xc(states[t], before[-1]))
        return out

    def diagnostic_statuses(self) -> list:
        return [s for array in self.diagnostics for s in array.status]

    def all_stamps(self) -> dict[str, list[int]]:
        """Stamps (ns) per simulator topic, in arrival order."""
        return {topic: [ns(msg.header.stamp) if hasattr(msg, "header") else None
                        for msg in msgs] for topic, msgs in self.received.items()}


class ProbeController:
    """A controller inside the test process: answers each swing request with
    ``answer(leg, request_odometry) -> (direction, frame, stamp_ns)`` on leg{N}/placement."""

    def __init__(self, handle: RosTestNode, answer, depth: int = 5000) -> None:
        node = handle.node
        self.answer = answer
        self.requests: dict[int, list[Odometry]] = {1: [], 2: []}
        qos = contract_qos(depth)  # as the controller node's (TRANSIENT_LOCAL both ways)
        self.pub = {leg: node.create_publisher(Vector3Stamped, io.placement_topic(leg), qos)
                    for leg in io.LEGS}
        for leg in io.LEGS:
            node.create_subscription(Odometry, io.swing_topic(leg),
                                     lambda msg, leg=leg: self._on_request(leg, msg), qos)

    def _on_request(self, leg: int, msg: Odometry) -> None:
        self.requests[leg].append(msg)
        direction, frame, stamp = self.answer(leg, msg)
        out = Vector3Stamped()
        out.header.stamp.sec, out.header.stamp.nanosec = divmod(int(stamp), 1_000_000_000)
        out.header.frame_id = frame
        out.vector.x, out.vector.y, out.vector.z = (float(c) for c in direction)
        self.pub[leg].publish(out)


def parameter_value(value: object) -> ParameterValue:
    if isinstance(value, bool):
        return ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value)
    if isinstance(value, int):
        return ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
    if isinstance(value, float):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    if isinstance(value, str):
        return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    if isinstance(value, (list, tuple)):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY,
                              double_array_value=[float(v) for v in value])
    raise TypeError(value)


def call(handle: RosTestNode, srv_type, name: str, request, timeout: float = 10.0,
         idempotent: bool = False, reuse: bool | None = None):
    """A service call from the test node (see ros_helpers.call_service)."""
    return call_service(handle, srv_type, name, request, timeout, idempotent=idempotent,
                        reuse=reuse)


def set_parameters(handle: RosTestNode, node: str, **values: object):
    """Set each parameter in its own request item; returns the SetParametersResult list."""
    request = SetParameters.Request(parameters=[
        ParameterMsg(name=k, value=parameter_value(v)) for k, v in values.items()])
    return call(handle, SetParameters, f"/{node}/set_parameters", request,
                idempotent=True).results


def get_parameters(handle: RosTestNode, node: str, *names: str) -> list[ParameterValue]:
    request = GetParameters.Request(names=list(names))
    return call(handle, GetParameters, f"/{node}/get_parameters", request,
                idempotent=True).values


def describe_parameters(handle: RosTestNode, node: str, *names: str) -> list:
    request = DescribeParameters.Request(names=list(names))
    return call(handle, DescribeParameters, f"/{node}/describe_parameters", request,
                idempotent=True).descriptors
