"""Bag files without a ROS graph: the recorder's MCAP read back by two independent readers
(rosbags and mcap-ros2-support), header stamps from raw CDR, safe bag names, reindex after a
hard kill, the offline analysis on a bag with known geometry, and the bag CLI's bad input."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml
from bag_checks import add_gait_topics
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray

from bslip_ros.bags.analysis import analyze, step_widths
from bslip_ros.bags.reader import read_walker_bag
from bslip_ros.bags.recorder import (
    TYPESTORE,
    WALKER_TOPIC_TYPES,
    BagNameError,
    BagRecorder,
    bag_directory,
    check_bag_name,
    header_stamp_ns,
)
from bslip_ros.bags.reindex import reindex_bag
from bslip_ros.cli.main import main as cli_main
from bslip_ros.results import GaitMonitor


def read_ros2_messages(path: str):
    """(schema, channel, message, decoded) of every message, by mcap + mcap-ros2-support."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as f:
        yield from make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()

REPO = Path(__file__).resolve().parents[1]


def _t(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _msg(msgtype: str, ns: int):
    """A message of ``msgtype`` stamped ``ns`` (header, clock field or first marker)."""
    cls = {"nav_msgs/msg/Odometry": Odometry, "geometry_msgs/msg/PoseStamped": PoseStamped,
           "geometry_msgs/msg/WrenchStamped": WrenchStamped,
           "geometry_msgs/msg/PointStamped": PointStamped,
           "geometry_msgs/msg/Vector3Stamped": Vector3Stamped,
           "diagnostic_msgs/msg/DiagnosticArray": DiagnosticArray}.get(msgtype)
    if cls is not None:
        m = cls()
        m.header.stamp = _t(ns)
        return m
    if msgtype == "rosgraph_msgs/msg/Clock":
        return Clock(clock=_t(ns))
    if msgtype == "visualization_msgs/msg/MarkerArray":
        mk = Marker()
        mk.header.stamp = _t(ns)
        return MarkerArray(markers=[mk, Marker()])
    raise AssertionError(msgtype)


@pytest.mark.parametrize("msgtype", sorted(set(WALKER_TOPIC_TYPES.values())))
def test_header_stamp_from_raw_cdr(msgtype):
    for ns in (0, 1, 999_999_999, 12_345_678_901_234):
        assert header_stamp_ns(msgtype, serialize_message(_msg(msgtype, ns))) == ns


def test_no_stamp_types_give_none():
    assert header_stamp_ns("std_msgs/msg/String", serialize_message(String(data="x"))) is None
    assert header_stamp_ns("visualization_msgs/msg/MarkerArray",
                           serialize_message(MarkerArray())) is None


@pytest.mark.parametrize("name", ["..", "../x", "a/b", "/abs", "", "a/../b", "x..", ".hidden",
                                  "a\\b", "bag name"])
def test_unsafe_bag_names_refused(name, tmp_path):
    with pytest.raises(BagNameError, match="bag_name"):
        check_bag_name(name)
    with pytest.raises(BagNameError):
        bag_directory(tmp_path, name)
    assert list(tmp_path.iterdir()) == []


def test_bag_directory_inside_output_dir_and_never_reused(tmp_path):
    first = bag_directory(tmp_path, "run")
    assert first == tmp_path.resolve() / "run"
    first.mkdir()
    assert bag_directory(tmp_path, "run") == tmp_path.resolve() / "run_1"
    assert check_bag_name("2026-12-13T03-40-00") == "2026-12-13T03-40-00"


def _write_walker_bag(path: Path, n: int = 3000) -> dict[str, list[int]]:
    """Every walker topic, stamps 1 ms apart (odom-rate topics) -> {topic: stamps}."""
    stamps: dict[str, list[int]] = {}
    with BagRecorder(path, chunk_bytes=32 * 1024) as rec:
        for name, msgtype in WALKER_TOPIC_TYPES.items():
            rec.add_topic(name if name.startswith("/") else "/" + name, msgtype)
        for i in range(n):
            ns = 1_000_000 * i
            for name, msgtype in WALKER_TOPIC_TYPES.items():
                every = 1 if name in ("odom", "com_pose", "leg1/wrench", "leg2/wrench",
                                      "/clock") else 100
                if i % every == 0:
                    topic = name if name.startswith("/") else "/" + name
                    rec.write(topic, ns, serialize_message(_msg(msgtype, ns)))
                    stamps.setdefault(topic, []).append(ns)
        assert rec.chunks_written > 10  # small chunks, not rosbags' 1 MiB
    return stamps


def test_recorded_bag_reads_back_with_rosbags_and_mcap_ros2(tmp_path):
    bag = tmp_path / "bag"
    stamps = _write_walker_bag(bag)
    topic_types = {(k if k.startswith("/") else "/" + k): v for k, v in WALKER_TOPIC_TYPES.items()}
    # metadata.yaml through rosbags' Reader: v9, mcap, counts, Jazzy type hashes
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    with Reader(bag) as reader:
        meta = {c.topic: (c.msgtype, c.msgcount, c.digest) for c in reader.connections}
    for topic, msgtype in topic_types.items():
        assert meta[topic][:2] == (msgtype, len(stamps[topic]))
        assert meta[topic][2] == TYPESTORE.hash_rihs01(msgtype)
    # AnyReader deserializes every message; bag time = header stamp
    got: dict[str, list[int]] = {}
    with AnyReader([bag]) as reader:
        for conn, t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            stamp = msg.clock if conn.msgtype.endswith("Clock") else (
                msg.markers[0].header.stamp if conn.msgtype.endswith("MarkerArray")
                else msg.header.stamp)
            assert stamp.sec * 1_000_000_000 + stamp.nanosec == t
            got.setdefault(conn.topic, []).append(t)
    assert got == stamps
    # mcap-ros2-support decodes the bare .mcap with its own CDR decoder and schemas
    counts: dict[str, int] = {}
    for schema, channel, message, decoded in read_ros2_messages(str(bag / "bag.mcap")):
        assert schema.name == topic_types[channel.topic]
        assert message.log_time in stamps[channel.topic] and decoded is not None
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
    assert counts == {t: len(s) for t, s in stamps.items()}


KILLED_WRITER = textwrap.dedent("""
    import json, os, sys
    from rclpy.serialization import serialize_message
    from nav_msgs.msg import Odometry
    from bslip_ros.bags.recorder import BagRecorder
    rec = BagRecorder(sys.argv[1], chunk_bytes=16 * 1024, chunk_seconds=3600).open()
    rec.add_topic('/odom', 'nav_msgs/msg/Odometry')
    m = Odometry()
    for i in range(2500):
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(i * 1_000_000, 1_000_000_000)
        rec.write('/odom', i * 1_000_000, serialize_message(m))
    pending = sum(len(v) for v in rec._writer.storage.chunk.msgs.values())
    print(json.dumps({'written': rec.counts['/odom'], 'pending': pending}), flush=True)
    os.kill(os.getpid(), 9)
""")


def test_hard_kill_then_reindex_recovers_every_closed_chunk(tmp_path):
    bag = tmp_path / "killed"
    proc = subprocess.run([sys.executable, "-c", KILLED_WRITER, str(bag)], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == -9, proc.stderr
    info = json.loads(proc.stdout)
    assert info["pending"] > 0  # a chunk really was lost in flight
    assert not (bag / "metadata.yaml").exists()
    with pytest.raises(Exception):  # noqa: B017 - rosbags refuses the torn bag
        Reader(bag).open()

    report = reindex_bag(bag)
    expected = info["written"] - info["pending"]
    assert report.counts["/odom"] == expected and not report.was_complete
    assert (bag / "killed.mcap.orig").exists()  # the torn original is kept
    with Reader(bag) as reader:
        assert [c.msgcount for c in reader.connections] == [expected]
        assert reader.duration == (expected - 1) * 1_000_000 + 1
    with AnyReader([bag]) as reader:
        ts = [t for _, t, _ in reader.messages()]
    assert ts == [i * 1_000_000 for i in range(expected)]
    assert sum(1 for _ in read_ros2_messages(str(bag / "killed.mcap"))) == expected
    # reindexing a complete bag changes nothing
    again = reindex_bag(bag)
    assert again.was_complete and again.counts == report.counts


def test_stride_radius_formula_on_exact_circles():
    for radius, sign in ((7.5, 1.0), (300.0, -1.0)):
        phi = sign * np.linspace(0.0, 1.0, 6)  # heading = tangent of the circle
        xs, ys = radius * np.sin(np.abs(phi)), sign * radius * (1 - np.cos(phi))
        monitor = GaitMonitor.of(range(len(phi)), xs, ys, phi)
        assert all(math.isclose(s.radius, sign * radius, rel_tol=1e-12)
                   for s in monitor.strides())
        s = monitor.summary().to_json()
        assert math.isclose(s["radius_mean"], sign * radius, rel_tol=1e-12)
        assert not s["straight"]
    straight = GaitMonitor.of([0, 1, 2], [0, 1, 2], [0, 0, 0], [0.0, 1e-14, -1e-13])
    straight = straight.summary().to_json()
    assert straight["straight"] and straight["radius_mean"] is None
    assert straight["radius_per_stride"] == [None, None]
    assert straight["curvature_mean"] == 0.0


def test_step_width_of_alternating_footholds():
    x = np.arange(8) * 0.3
    y = np.where(np.arange(8) % 2 == 0, 0.04, -0.04)
    assert np.allclose(step_widths(np.c_[x, y]), 0.08)


def test_analyze_bag_of_a_known_walk(tmp_path):
    """A synthetic walk with exact geometry and a conserved spring-mass energy."""
    bag = tmp_path / "walk"
    radius, k, m, g = 12.0, 14000.0, 80.0, 9.81
    with BagRecorder(bag) as rec:
        add_gait_topics(rec, k, k, m, g, extra=(
            ("/leg1/touchdown", "geometry_msgs/msg/PointStamped"),
            ("/leg2/touchdown", "geometry_msgs/msg/PointStamped")))
        e0 = 800.0
        for i in range(2001):  # vertical oscillation: KE + PE + spring energy = e0 exactly
            ns = i * 1_000_000
            z = 0.9 + 0.01 * math.sin(i * 0.01)
            f = 500.0 * (1 + math.cos(i * 0.01))
            ke = e0 - m * g * z - f * f / (2 * k)
            o = _msg("nav_msgs/msg/Odometry", ns)
            o.pose.pose.position.z = z
            o.twist.twist.linear.x = math.sqrt(2 * ke / m)
            rec.write("/odom", ns, serialize_message(o))
            w = _msg("geometry_msgs/msg/WrenchStamped", ns)
            w.wrench.force.z = f
            rec.write("/leg1/wrench", ns, serialize_message(w))
            rec.write("/leg2/wrench", ns, serialize_message(_msg(
                "geometry_msgs/msg/WrenchStamped", ns)))
            if i % 500 == 0:  # strides on a circle of ``radius``, 0.1 rad each
                phi = i / 500 * 0.1
                s = _msg("geometry_msgs/msg/PoseStamped", ns)
                s.pose.position.x, s.pose.position.y = radius * math.sin(phi), radius * (
                    1 - math.cos(phi))
                s.pose.orientation.z, s.pose.orientation.w = math.sin(phi / 2), math.cos(phi / 2)
                rec.write("/stride", ns, serialize_message(s))
            if i % 250 == 0:  # footholds +-5 cm to the side of the circle (its radius +-5 cm)
                leg = 1 + (i // 250) % 2
                phi = i / 500 * 0.1
                r = radius - (0.05 if leg == 1 else -0.05)
                p = _msg("geometry_msgs/msg/PointStamped", ns)
                p.point.x, p.point.y = r * math.sin(phi), radius - r * math.cos(phi)
                rec.write(f"/leg{leg}/touchdown", ns, serialize_message(p))
    report = analyze(read_walker_bag(bag))
    assert report["strides"]["n"] == 4
    assert np.allclose(report["strides"]["durations"], 0.5)
    assert math.isclose(report["radius"]["radius_mean"], radius, rel_tol=1e-12)
    # footholds: leg 1 on the circle R - 5 cm at the stride ends, leg 2 on R + 5 cm half way;
    # across the chord (normal at its mid angle) they are (R + 0.05) - (R - 0.05) cos(0.05)
    # apart; every stride has its three footholds (leg 1 also touches down at t = 0)
    assert report["step_width"]["n"] == 4
    expected = (radius + 0.05) - (radius - 0.05) * math.cos(0.05)
    assert math.isclose(report["step_width"]["mean"], expected, rel_tol=1e-9)
    assert math.isclose(report["peak_force"]["leg1"], 1000.0, rel_tol=1e-12)
    assert report["peak_force"]["leg2"] == 0.0
    assert abs(report["energy"]["max_abs_deviation"]) < 1e-9 * e0


def _bslip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(Path(sys.executable).parent / "bslip"), *args],
                          capture_output=True, text=True, timeout=120)


def test_bag_cli_json_plot_and_bad_input(tmp_path, capsys):
    bag = tmp_path / "bag"
    _write_walker_bag(bag, n=400)
    r = _bslip("analyze-bag", str(bag), "--json", "--plot", str(tmp_path / "png"))
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    assert report["topics"]["/odom"] == {"type": "nav_msgs/msg/Odometry", "count": 400}
    for png in report["plots"]:
        assert Path(png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for args, words in ((["analyze-bag", str(tmp_path / "none")], "no such bag"),
                        (["bag-reindex", str(tmp_path / "none")], "no such bag"),
                        (["replay", str(bag), "--rate", "0"], "--rate"),
                        (["replay", str(bag), "--rate", "nan"], "--rate"),
                        (["replay", str(bag), "--topics", "nope"], "nope"),
                        (["replay", str(tmp_path / "none")], "no such bag")):
        status = cli_main(list(args))  # in-process: the same entry point, no start-up cost
        err = capsys.readouterr().err
        assert status == 2, (args, err)
        assert words in err and "Traceback" not in err, (args, err)
    torn = tmp_path / "torn"
    torn.mkdir()
    (torn / "torn.mcap").write_bytes(b"\x89MCAP0\r\n")
    assert cli_main(["analyze-bag", str(torn)]) == 2
    assert "bag-reindex" in capsys.readouterr().err
    assert cli_main(["bag-reindex", str(torn)]) == 2  # a header and nothing else
    assert "no readable MCAP records" in capsys.readouterr().err
