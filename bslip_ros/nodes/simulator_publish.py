"""The simulator's publications: one publisher per interface topic, each message counted.

Published (names relative, frame ``frame_id``, default ``world``): ``odom``
(nav_msgs/Odometry, child frame ``com``, world-aligned twist), ``com_pose`` (yaw = heading of
the horizontal velocity), ``leg{1,2}/wrench`` (force of the leg on the CoM, N; zero in swing),
``leg{1,2}/touchdown`` and ``leg{1,2}/takeoff`` (foot point, stamped at the event),
``leg{1,2}/swing`` (swing requests), ``stride`` (CoM and heading at every section),
``markers`` (with the leg forces as arrows at the feet), ``/diagnostics`` (absolute:
:mod:`bslip_ros.nodes.diagnostic_names`), ``/clock``; the state at every event instant is a sample.

:class:`WalkPublisher` turns the walk session's records (:mod:`bslip_ros.session.records`)
into standard messages on the simulator's topics (:data:`bslip_ros.interfaces.SIMULATOR_TOPICS`,
names relative, frame ``frame_id``) and counts every message per topic (``published``: the
reference for "published = recorded" checks, in every diagnostics message and printed at
exit). It keeps what the markers draw (CoM trail, recent footholds) and the stride poses and
section states a run's summary reads (``stride_poses``, ``section_xc``).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Mapping

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, PoseStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.publisher import Publisher
from rosgraph_msgs.msg import Clock as ClockMsg
from visualization_msgs.msg import MarkerArray

from bslip_ros import interfaces as io
from bslip_ros.nodes import messages as m
from bslip_ros.nodes.diagnostic_names import hardware_id
from bslip_ros.nodes.topic_qos import overridable, stream_qos, topic_qos
from bslip_ros.session import (
    EventKind,
    EventRecord,
    Sample,
    SessionState,
    StrideRecord,
    SwingRequest,
)
from bslip_ros.session.pacing import Hold, PacedWalk

#: KEEP_LAST depth limit of ``markers`` (MarkerArray with the CoM trail: ~11 KB each)
MARKERS_DEPTH = 1000

#: rclpy message class of each interface type
MESSAGE_CLASSES = {
    io.ODOMETRY: Odometry, io.POSE: PoseStamped, io.WRENCH: WrenchStamped, io.POINT: PointStamped,
    io.VECTOR: Vector3Stamped, io.MARKERS_TYPE: MarkerArray, io.DIAGNOSTICS_TYPE: DiagnosticArray,
    io.CLOCK_TYPE: ClockMsg,
}


class WalkPublisher:
    """The simulator's publishers and what they publish (see module docstring)."""

    def __init__(self, node: Node, frame: str, depth: int, trail_length: int) -> None:
        self.frame = frame
        self.hardware_id = hardware_id(node)
        self._msgs = m.StateMessages(frame)
        # topic_qos: swing requests TRANSIENT_LOCAL (for a controller that (re)starts during
        # a hold, and a recorder that matches late), the rest VOLATILE; markers (~11 KB
        # each) at most MARKERS_DEPTH deep (docs/reliability.md). Events, strides,
        # diagnostics and /clock keep ``depth`` too (the writer's history is its repair
        # window); /clock stays compatible with rclpy's best-effort depth-1 time-source
        # subscriber
        self.pubs: dict[str, Publisher] = {}
        #: messages published per topic (absolute name)
        self.published: dict[str, int] = {}
        for topic, kind in io.SIMULATOR_TOPICS.items():
            qos = stream_qos(min(depth, MARKERS_DEPTH)) if topic == io.MARKERS \
                else topic_qos(topic, depth)  # (fresh: an override changes the profile)
            pub = node.create_publisher(MESSAGE_CLASSES[kind], topic, qos,
                                        qos_overriding_options=overridable())
            self.pubs[topic] = pub
            self.published[pub.topic_name] = 0
        self.stride_poses: deque[PoseStamped] = deque(maxlen=100_000)
        #: x_c at every completed stride's section (the start excluded)
        self.section_xc: deque[np.ndarray] = deque(maxlen=100_000)
        self._next_marker_t = -np.inf
        self._trail: deque[np.ndarray] = deque(maxlen=max(1, int(trail_length)))
        self._footholds: deque[tuple[int, np.ndarray]] = deque(maxlen=12)

    def publish(self, topic: str, msg: object) -> None:
        """Publish on one of the simulator's topics and count it."""
        pub = self.pubs[topic]
        pub.publish(msg)
        self.published[pub.topic_name] += 1

    def sample(self, sample: Sample, ns: int, publish_clock: bool, markers_rate: float) -> None:
        """The state messages of one sample (odom, pose, wrenches; /clock; markers)."""
        msgs = self._msgs
        msgs.fill(ns, sample.y, sample.forces)
        if publish_clock:
            self.publish(io.CLOCK, msgs.clock)
        self.publish(io.ODOM, msgs.odom)
        self.publish(io.COM_POSE, msgs.pose)
        for leg in io.LEGS:
            self.publish(io.wrench_topic(leg), msgs.wrench[leg])
        if markers_rate > 0.0 and (sample.t >= self._next_marker_t or sample.last):
            self._next_marker_t = sample.t + 1.0 / markers_rate
            self._trail.append(sample.y[:3].copy())
            self.publish(io.MARKERS, m.walker_markers(
                ns, sample.y, sample.feet, list(self._footholds), list(self._trail), self.frame,
                forces=sample.forces))

    def event(self, record: EventRecord, ns: int) -> None:
        """A touchdown or takeoff (the foot point, stamped at the event)."""
        point = m.point_stamped(ns, record.point, self.frame)
        if record.kind is EventKind.TOUCHDOWN:
            self.publish(io.touchdown_topic(record.leg), point)
            self._footholds.append((record.leg, record.point.copy()))
        else:
            self.publish(io.takeoff_topic(record.leg), point)

    def stride(self, record: StrideRecord, ns: int) -> None:
        """The CoM and heading at a section."""
        msg = m.com_pose(ns, record.y, self.frame)
        self.stride_poses.append(msg)
        self.publish(io.STRIDE, msg)
        if record.index > 0:
            self.section_xc.append(record.xc)

    def swing(self, record: SwingRequest, ns: int) -> None:
        """A swing request (the CoM state at takeoff)."""
        self.publish(io.swing_topic(record.leg), m.odometry(ns, record.y, self.frame))

    def diagnostics(self, status: DiagnosticStatus, ns: int) -> None:
        """One status on ``diagnostics``, stamped ``ns``."""
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = m.time_msg(ns)
        self.publish(io.DIAGNOSTICS, msg)

    def missing_subscribers(self, wanted: int, all_topics: bool) -> str:
        """Why the start is still held ("" = not held): odom short of ``wanted``
        subscribers, or (``all_topics``) the topics nobody subscribes to yet."""
        have = self.pubs[io.ODOM].get_subscription_count()
        if have < wanted:
            return f"odom has {have} of {wanted} subscribers"
        if all_topics:
            lonely = [p.topic_name for p in self.pubs.values() if p.get_subscription_count() == 0]
            if lonely:
                return "no subscriber yet on " + ", ".join(lonely)
        return ""

    def subscriber_counts(self) -> tuple[int, ...]:
        """The subscriber count of every publisher."""
        return tuple(p.get_subscription_count() for p in self.pubs.values())

    def walk_status(self, name: str, level: bytes, message: str, walk: PacedWalk,
                    extra: Mapping[str, str]) -> None:
        """Publish the walker's status ``name`` on ``diagnostics``: the walk's state, model
        time, strides, requests and refusals, ``extra`` keys, the reason and the message
        counts ("published <topic>", this diagnostics message included)."""
        session = walk.session
        topic = self.pubs[io.DIAGNOSTICS].topic_name
        values = {"state": walk.label, "model_time": f"{walk.last_t:.6f}",
                  "strides": str(walk.strides), **extra, "requests": str(session.requests),
                  "refusals": str(session.refusals), "reason": walk.reason}
        status = DiagnosticStatus(
            level=level, name=name, message=message, hardware_id=self.hardware_id,
            values=[KeyValue(key=k, value=v) for k, v in values.items()] + [
                KeyValue(key=f"published {t}", value=str(n + (t == topic)))
                for t, n in sorted(self.published.items())])
        self.diagnostics(status, walk.status_stamp())

    @staticmethod
    def walk_summary(walk: PacedWalk, missing: Callable[[], str]) -> tuple[bytes, str]:
        """(level, message) of the walker's periodic status (``missing``: why the start is
        held for subscribers)."""
        state = walk.state
        if state is SessionState.FAILED:
            return DiagnosticStatus.ERROR, f"walker failed: {walk.reason}"
        if walk.overdue:
            walk.reason = (walk.reason.split("; holding:")[0] + "; holding: "
                           + walk.placement_diagnosis())
            return DiagnosticStatus.ERROR, walk.reason
        if state is SessionState.DONE:
            return DiagnosticStatus.OK, f"done: {walk.reason}"
        if walk.hold is Hold.SUBSCRIBERS:
            return DiagnosticStatus.OK, "waiting: " + (missing() or "subscribers settling")
        return DiagnosticStatus.OK, f"walking, {walk.strides} strides"
