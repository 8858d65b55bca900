"""A stand-in publisher of the walker's topics (real rclpy, real DDS) for recorder tests/bench.

Publishes with the simulator's topic names and types, header stamps on a synthetic sim time
(t = i / rate): at ``--rate`` Hz odom, com_pose, leg1/wrench, leg2/wrench, /clock; every
``--stride-period`` s of sim time a ``stride`` pose on a circle of radius ``--radius`` m
(CoM position and heading, as the simulator's stride events), two touchdowns and two takeoffs;
markers and diagnostics at 10 Hz. QoS: RELIABLE, KEEP_LAST ``--qos-depth`` (default 5000, the
simulator's default: at 1 kHz the writer can repair a lost sample for 5 s), /clock included.

Waits until every topic has ``--wait-for`` matched subscriptions (the recorder), publishes for
``--duration`` s of sim time at real time x ``--speed``, waits until every reliable sample
is acknowledged (<= 20 s), then prints one JSON line with the published count per (absolute)
topic and exits 0.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped, PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import Marker, MarkerArray


def stamp(t: float) -> Time:
    sec = math.floor(t)
    return Time(sec=int(sec), nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--duration", type=float, default=5.0, help="sim seconds to publish")
    ap.add_argument("--speed", type=float, default=1.0, help="sim seconds per wall second")
    ap.add_argument("--radius", type=float, default=20.0)
    ap.add_argument("--stride-period", type=float, default=1.0)
    ap.add_argument("--step-width", type=float, default=0.08)
    ap.add_argument("--wait-for", type=int, default=1)
    ap.add_argument("--no-clock", action="store_true")
    ap.add_argument("--qos-depth", type=int, default=5000,
                    help="KEEP_LAST depth of every topic (default: the simulator's qos_depth)")
    args = ap.parse_args(rclpy.utilities.remove_ros_args(sys.argv)[1:])

    rclpy.init(args=sys.argv)
    node = rclpy.create_node("fake_walker")
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=args.qos_depth,
                     reliability=ReliabilityPolicy.RELIABLE)
    clock_qos = qos  # /clock reliable like the simulator's
    pubs = {
        "odom": node.create_publisher(Odometry, "odom", qos),
        "com_pose": node.create_publisher(PoseStamped, "com_pose", qos),
        "leg1/wrench": node.create_publisher(WrenchStamped, "leg1/wrench", qos),
        "leg2/wrench": node.create_publisher(WrenchStamped, "leg2/wrench", qos),
        "stride": node.create_publisher(PoseStamped, "stride", qos),
        "leg1/touchdown": node.create_publisher(PointStamped, "leg1/touchdown", qos),
        "leg2/touchdown": node.create_publisher(PointStamped, "leg2/touchdown", qos),
        "leg1/takeoff": node.create_publisher(PointStamped, "leg1/takeoff", qos),
        "leg2/takeoff": node.create_publisher(PointStamped, "leg2/takeoff", qos),
        "markers": node.create_publisher(MarkerArray, "markers", qos),
        "diagnostics": node.create_publisher(DiagnosticArray, "diagnostics", qos),
    }
    if not args.no_clock:
        pubs["/clock"] = node.create_publisher(Clock, "/clock", clock_qos)
    counts = {p.topic_name: 0 for p in pubs.values()}

    deadline = time.monotonic() + 30.0
    while any(p.get_subscription_count() < args.wait_for for p in pubs.values()):
        if time.monotonic() > deadline:
            print(json.dumps({"error": "no subscriber"}), flush=True)
            return 1
        time.sleep(0.05)
    time.sleep(0.2)

    def pub(key: str, msg: object) -> None:
        pubs[key].publish(msg)
        counts[pubs[key].topic_name] += 1

    n = int(round(args.duration * args.rate))
    period = 1.0 / args.rate
    speed_v = 2.0 * math.pi * args.radius / (20.0 * args.stride_period)  # arbitrary
    omega = speed_v / args.radius
    odom = Odometry()
    odom.header.frame_id = "world"
    odom.child_frame_id = "com"
    pose = PoseStamped()
    pose.header.frame_id = "world"
    w1, w2 = WrenchStamped(), WrenchStamped()
    w1.header.frame_id = w2.header.frame_id = "world"
    clock = Clock()
    per_stride = int(round(args.stride_period * args.rate))
    print(json.dumps({"start_wall": time.time()}), flush=True)
    t0 = time.monotonic()
    for i in range(n + 1):
        t = i * period
        target = t0 + t / args.speed
        delay = target - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        st = stamp(t)
        phi = omega * t
        x, y = args.radius * math.sin(phi), args.radius * (1.0 - math.cos(phi))
        z = 0.95 + 0.02 * math.cos(4 * math.pi * t / args.stride_period)
        vx, vy = speed_v * math.cos(phi), speed_v * math.sin(phi)
        odom.header.stamp = st
        odom.pose.pose.position.x, odom.pose.pose.position.y = x, y
        odom.pose.pose.position.z = z
        odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = (math.sin(phi / 2),
                                                                      math.cos(phi / 2))
        odom.twist.twist.linear.x, odom.twist.twist.linear.y = vx, vy
        pub("odom", odom)
        pose.header.stamp = st
        pose.pose = odom.pose.pose
        pub("com_pose", pose)
        w1.header.stamp = w2.header.stamp = st
        w1.wrench.force.z = 800.0 * max(0.0, math.sin(2 * math.pi * t / args.stride_period))
        w2.wrench.force.z = 800.0 * max(0.0, -math.sin(2 * math.pi * t / args.stride_period))
        pub("leg1/wrench", w1)
        pub("leg2/wrench", w2)
        if "/clock" in pubs:
            clock.clock = st
            pub("/clock", clock)
        if i % per_stride == 0:
            s = PoseStamped()
            s.header.stamp, s.header.frame_id = st, "world"
            s.pose.position.x, s.pose.position.y = x, y
            s.pose.orientation.z, s.pose.orientation.w = math.sin(phi / 2), math.cos(phi / 2)
            pub("stride", s)
            for leg, side in ((1, 1.0), (2, -1.0)):
                p = PointStamped()
                p.header.stamp, p.header.frame_id = st, "world"
                p.point.x = x - side * 0.5 * args.step_width * math.sin(phi)
                p.point.y = y + side * 0.5 * args.step_width * math.cos(phi)
                pub(f"leg{leg}/touchdown", p)
                pub(f"leg{leg}/takeoff", p)
        if i % max(1, int(args.rate / 10)) == 0:
            ma = MarkerArray()
            mk = Marker()
            mk.header.stamp, mk.header.frame_id = st, "world"
            ma.markers.append(mk)
            pub("markers", ma)
            d = DiagnosticArray()
            d.header.stamp = st
            d.status.append(DiagnosticStatus(name="fake_walker", message="ok"))
            pub("diagnostics", d)
    wall = time.monotonic() - t0
    from rclpy.duration import Duration

    acked = all(p.wait_for_all_acked(Duration(seconds=20.0)) for p in pubs.values())
    time.sleep(0.2)
    print(json.dumps({"counts": counts, "wall": wall, "acked": acked}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
