"""Conversions between the numerical core's arrays and standard ROS 2 messages.

Frames: every message is in ``world`` (REP 103: x forward, y left, z up); odometry's child
frame ``com`` has identity orientation, so its twist is world-aligned. Units SI.

Time: the simulator stamps every message with *model* time ``t`` (s) plus a fixed offset
(parameter ``time_offset``, default 0), converted to integer nanoseconds by
:func:`stamp_ns`. The same integer is used wherever two messages must be matched (a swing
request ``leg{N}/swing`` <-> its answer ``leg{N}/placement``), so matching is exact.

Nothing here publishes; every builder returns a message object.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import (
    Point,
    PointStamped,
    PoseStamped,
    Quaternion,
    Vector3,
    Vector3Stamped,
    WrenchStamped,
)
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from bslip_ros.interfaces import COM, WORLD  # also the frames other modules take from here
from bslip_ros.live.view import FORCE_SCALE
from bslip_ros.results import GaitMonitor, heading, yaw_from_quaternion


# --- time ----------------------------------------------------------------------------------
def stamp_ns(t: float, offset: float = 0.0) -> int:
    """Model time ``t`` (s) + ``offset`` (s) as integer nanoseconds (rounded)."""
    return int(round((offset + t) * 1e9))


def time_msg(ns: int) -> Time:
    """``builtin_interfaces/Time`` from integer nanoseconds (>= 0)."""
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def ns_of(stamp: Time) -> int:
    """Integer nanoseconds of a ``builtin_interfaces/Time``."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def seconds_of(stamp: Time) -> float:
    """Seconds (float) of a ``builtin_interfaces/Time``."""
    return stamp.sec + 1e-9 * stamp.nanosec


def header(ns: int, frame_id: str = WORLD) -> Header:
    return Header(stamp=time_msg(ns), frame_id=frame_id)


def clock_msg(ns: int) -> Clock:
    return Clock(clock=time_msg(ns))


# --- geometry ------------------------------------------------------------------------------
def yaw_quaternion(yaw: float) -> Quaternion:
    """Rotation about world z by ``yaw`` (rad)."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))


def quaternion_yaw(q: Quaternion) -> float:
    """Yaw (rad) of a geometry_msgs/Quaternion (the results layer's one helper)."""
    return yaw_from_quaternion(q.x, q.y, q.z, q.w)


def add_stride_pose(monitor: GaitMonitor, msg: PoseStamped) -> None:
    """A ``stride`` pose into a :class:`~bslip_ros.results.GaitMonitor` (stamp in s, CoM x,
    y, velocity heading): the one way, for the gait service's ``walking_radius`` and the
    bringup summary alike."""
    p = msg.pose.position
    monitor.add(ns_of(msg.header.stamp) * 1e-9, p.x, p.y, quaternion_yaw(msg.pose.orientation))


def point(p: Sequence[float]) -> Point:
    return Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))


def vector3(v: Sequence[float]) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def xyz(v: Point | Vector3) -> np.ndarray:
    """(3,) array of a Point / Vector3."""
    return np.array([v.x, v.y, v.z], dtype=float)


# --- state messages ------------------------------------------------------------------------
def odometry(ns: int, y: Sequence[float], frame_id: str = WORLD) -> Odometry:
    """CoM position and velocity ``y = [x, y, z, vx, vy, vz]`` as nav_msgs/Odometry.

    Orientation identity (child frame ``com`` is world-aligned), so ``twist.twist.linear`` is
    the world-frame CoM velocity; angular velocity and covariances are zero (exact model)."""
    msg = Odometry(header=header(ns, frame_id), child_frame_id=COM)
    msg.pose.pose.position = point(y[:3])
    msg.pose.pose.orientation.w = 1.0
    msg.twist.twist.linear = vector3(y[3:6])
    return msg


def state_of_odometry(msg: Odometry) -> np.ndarray:
    """``[x, y, z, vx, vy, vz]`` (6,) of an Odometry (world frame)."""
    p, v = msg.pose.pose.position, msg.twist.twist.linear
    return np.array([p.x, p.y, p.z, v.x, v.y, v.z], dtype=float)


def com_pose(ns: int, y: Sequence[float], frame_id: str = WORLD) -> PoseStamped:
    """CoM pose; orientation = heading of the horizontal velocity (yaw only)."""
    msg = PoseStamped(header=header(ns, frame_id))
    msg.pose.position = point(y[:3])
    msg.pose.orientation = yaw_quaternion(heading(y[3:6]))
    return msg


def wrench(ns: int, force: Sequence[float], frame_id: str = WORLD) -> WrenchStamped:
    """Force of a leg on the CoM (N, world) as WrenchStamped (torque zero: point mass)."""
    msg = WrenchStamped(header=header(ns, frame_id))
    msg.wrench.force = vector3(force)
    return msg


def point_stamped(ns: int, p: Sequence[float], frame_id: str = WORLD) -> PointStamped:
    return PointStamped(header=header(ns, frame_id), point=point(p))


def placement(ns: int, u: Sequence[float], frame_id: str) -> Vector3Stamped:
    """Answer to a swing request: unit direction CoM -> foot in ``frame_id`` ("world" or
    "heading"), stamped ``ns`` = the request's stamp."""
    return Vector3Stamped(header=header(ns, frame_id), vector=vector3(u))


def disturbance(record, offset: float = 0.0, frame_id: str = WORLD
                ) -> tuple[str, Vector3Stamped | PointStamped]:
    """(topic, message) of an applied disturbance (a
    :class:`bslip_ros.session.DisturbanceRecord`), stamped at its model time + ``offset``:
    a push as Δv (m/s, world) on ``disturbance/push``, a ground step as the foot point on
    ``disturbance/ground_step`` (bslip_ros.interfaces)."""
    from bslip_ros.interfaces import GROUND_STEP_APPLIED, PUSH_APPLIED

    ns = stamp_ns(record.t, offset)
    if record.kind.value == "push":
        return PUSH_APPLIED, Vector3Stamped(header=header(ns, frame_id),
                                            vector=vector3(record.dv))
    return GROUND_STEP_APPLIED, point_stamped(ns, record.point, frame_id)


# --- markers -------------------------------------------------------------------------------
def _color(r: float, g: float, b: float, a: float = 1.0) -> ColorRGBA:
    return ColorRGBA(r=r, g=g, b=b, a=a)


LEG_COLORS = {1: _color(0.1, 0.5, 1.0), 2: _color(1.0, 0.35, 0.1)}


def walker_markers(
    ns: int,
    y: Sequence[float],
    feet: dict[int, Sequence[float]],
    footholds: Iterable[tuple[int, Sequence[float]]],
    trail: Iterable[Sequence[float]],
    frame_id: str = WORLD,
    namespace: str = "walker",
    forces: Sequence[Sequence[float]] | None = None,
    force_scale: float = FORCE_SCALE,
) -> MarkerArray:
    """The walker for RViz / Foxglove: CoM sphere (id 0), legs in stance as lines (id 1),
    recent footholds colored by leg (id 2: leg 1 (right) blue, leg 2 (left) orange), CoM trail
    (id 3), and with ``forces`` ((2, 3), N, world) the force of each leg in stance as an arrow
    starting at its foot (id 10 + leg; ``force_scale`` N drawn as 1 m; a leg in swing gets a
    DELETE of its arrow)."""
    hdr = header(ns, frame_id)
    forever = Duration(sec=0, nanosec=0)
    com = Marker(header=hdr, ns=namespace, id=0, type=Marker.SPHERE, action=Marker.ADD,
                 lifetime=forever, color=_color(0.9, 0.9, 0.9))
    com.pose.position = point(y[:3])
    com.pose.orientation.w = 1.0
    com.scale = Vector3(x=0.15, y=0.15, z=0.15)

    legs = Marker(header=hdr, ns=namespace, id=1, type=Marker.LINE_LIST, action=Marker.ADD,
                  lifetime=forever)
    legs.pose.orientation.w = 1.0
    legs.scale.x = 0.03
    for leg, p in sorted(feet.items()):
        legs.points += [point(y[:3]), point(p)]
        legs.colors += [LEG_COLORS[leg], LEG_COLORS[leg]]

    holds = Marker(header=hdr, ns=namespace, id=2, type=Marker.SPHERE_LIST, action=Marker.ADD,
                   lifetime=forever)
    holds.pose.orientation.w = 1.0
    holds.scale = Vector3(x=0.06, y=0.06, z=0.02)
    for leg, p in footholds:
        holds.points.append(point(p))
        holds.colors.append(LEG_COLORS[leg])

    path = Marker(header=hdr, ns=namespace, id=3, type=Marker.LINE_STRIP, action=Marker.ADD,
                  lifetime=forever, color=_color(0.6, 0.6, 0.6, 0.8))
    path.pose.orientation.w = 1.0
    path.scale.x = 0.01
    path.points = [point(p) for p in trail]
    markers = [com, legs, holds]
    if len(path.points) >= 2:  # a LINE_STRIP needs two points
        markers.append(path)
    if forces is not None:
        markers += force_arrows(hdr, feet, forces, force_scale, namespace)
    return MarkerArray(markers=markers)


def force_arrows(hdr: Header, feet: dict[int, Sequence[float]],
                 forces: Sequence[Sequence[float]], force_scale: float = FORCE_SCALE,
                 namespace: str = "walker") -> list[Marker]:
    """One ARROW marker per leg (id 10 + leg) from the foot along the leg's force (the
    ground reaction force acts at the foot); DELETE for a leg in swing."""
    out = []
    for leg in (1, 2):
        arrow = Marker(header=hdr, ns=namespace, id=10 + leg, type=Marker.ARROW,
                       lifetime=Duration(sec=0, nanosec=0))
        foot = feet.get(leg)
        f = np.asarray(forces[leg - 1], dtype=float)
        if foot is None or not np.any(f):
            arrow.action = Marker.DELETE
        else:
            arrow.action = Marker.ADD
            arrow.pose.orientation.w = 1.0
            tip = np.asarray(foot, dtype=float) + f / float(force_scale)
            arrow.points = [point(foot), point(tip)]
            arrow.scale = Vector3(x=0.02, y=0.05, z=0.08)  # shaft, head diameter, head length
            arrow.color = LEG_COLORS[leg]
        out.append(arrow)
    return out


class StateMessages:
    """Preallocated per-sample messages (odom, com_pose, two wrenches, clock), refilled in
    place for every sample: building fresh messages costs ~90 us per sample in rclpy,
    refilling ~5 us. ``publish`` serializes at once, so reuse is safe."""

    def __init__(self, frame_id: str = WORLD) -> None:
        self.odom = Odometry(header=Header(frame_id=frame_id), child_frame_id=COM)
        self.odom.pose.pose.orientation.w = 1.0
        self.pose = PoseStamped(header=Header(frame_id=frame_id))
        self.wrench = {leg: WrenchStamped(header=Header(frame_id=frame_id)) for leg in (1, 2)}
        self.clock = Clock()
        self._stamps = [self.odom.header.stamp, self.pose.header.stamp,
                        self.wrench[1].header.stamp, self.wrench[2].header.stamp,
                        self.clock.clock]

    def fill(self, ns: int, y: np.ndarray, forces: np.ndarray) -> None:
        """Set every message to the sample at ``ns`` (stamp), state ``y`` (6,), leg forces
        ``forces`` (2, 3) (N, world)."""
        sec, nanosec = divmod(int(ns), 1_000_000_000)
        for stamp in self._stamps:
            stamp.sec = sec
            stamp.nanosec = nanosec
        x, yy, z, vx, vy, vz = (float(c) for c in y)
        p = self.odom.pose.pose.position
        p.x, p.y, p.z = x, yy, z
        v = self.odom.twist.twist.linear
        v.x, v.y, v.z = vx, vy, vz
        q = self.pose.pose.position
        q.x, q.y, q.z = x, yy, z
        half = 0.5 * heading((vx, vy))
        o = self.pose.pose.orientation
        o.z, o.w = math.sin(half), math.cos(half)
        for leg in (1, 2):
            f = self.wrench[leg].wrench.force
            f.x, f.y, f.z = (float(c) for c in forces[leg - 1])
