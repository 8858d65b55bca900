"""Checks of recorded bags with two independent readers, and small ROS call helpers.

:func:`check_bag` opens a bag with rosbags (Reader: metadata.yaml; AnyReader: every message
deserialized) and with mcap + mcap-ros2-support (its own CDR decoder, from the schemas in the
file), and asserts: every topic's type, per-topic counts equal metadata.yaml's, bag stamps
non-decreasing per topic and equal to the header stamp. Returns the per-topic counts.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from ros_helpers import call_service
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader
from std_srvs.srv import Trigger

BIN = Path(sys.executable).parent


def read_ros2_messages(path: str):
    """(schema, channel, message, decoded) of every message, by mcap + mcap-ros2-support."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as f:
        yield from make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()


def chunk_counts(mcap: Path) -> list[tuple[int, int, int]]:
    """[(offset, length, messages)] of every chunk of an intact ``mcap``, per the mcap library
    (summary chunk index, message-index records), not our reader."""
    from mcap.reader import make_reader
    from mcap.records import Chunk, MessageIndex
    from mcap.stream_reader import StreamReader

    with open(mcap, "rb") as f:
        spans = [(c.chunk_start_offset, c.chunk_length)
                 for c in make_reader(f).get_summary().chunk_indexes]
    counts: list[int] = []
    with open(mcap, "rb") as f:
        for record in StreamReader(f, emit_chunks=True).records:
            if isinstance(record, Chunk):
                counts.append(0)
            elif isinstance(record, MessageIndex):
                counts[-1] += len(record.records)
    return [(o, n, c) for (o, n), c in zip(spans, counts, strict=True)]


def _stamp_ns(msgtype: str, msg: object) -> int | None:
    if msgtype == "rosgraph_msgs/msg/Clock":
        s = msg.clock
    elif msgtype == "visualization_msgs/msg/MarkerArray":
        if not msg.markers:
            return None
        s = msg.markers[0].header.stamp
    elif hasattr(msg, "header"):
        s = msg.header.stamp
    else:
        return None
    return s.sec * 1_000_000_000 + s.nanosec


def check_bag(bag: Path, expected_types: dict[str, str] | None = None) -> dict[str, int]:
    """Assert the bag is complete and consistent (module docstring); returns topic -> count."""
    bag = Path(bag)
    with Reader(bag) as reader:
        meta = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
        assert reader.message_count == sum(n for _, n in meta.values())
    if expected_types:
        for topic, msgtype in expected_types.items():
            assert topic in meta, f"{topic} missing in {sorted(meta)}"
            assert meta[topic][0] == msgtype, (topic, meta[topic])
    counts: dict[str, int] = {}
    last: dict[str, int] = {}
    with AnyReader([bag]) as reader:
        for conn, t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            stamp = _stamp_ns(conn.msgtype, msg)
            if stamp is not None:
                assert stamp == t, (conn.topic, stamp, t)
            assert t >= last.get(conn.topic, t), f"{conn.topic}: stamps not monotonic"
            last[conn.topic] = t
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    assert counts == {t: n for t, (_, n) in meta.items() if n}, (counts, meta)
    mcap_counts: dict[str, int] = {}
    mcap_files = sorted(bag.glob("*.mcap"))
    assert len(mcap_files) == 1, mcap_files
    for schema, channel, message, decoded in read_ros2_messages(str(mcap_files[0])):
        assert schema.name == meta[channel.topic][0]
        stamp = _stamp_ns(schema.name, decoded)
        if stamp is not None:
            assert stamp == message.log_time
        mcap_counts[channel.topic] = mcap_counts.get(channel.topic, 0) + 1
    assert mcap_counts == counts
    return {t: n for t, (_, n) in meta.items()}


def assert_diagnostics_complete_after_start(bag: Path, published: int) -> None:
    """Every simulator ``/diagnostics`` message from the start of the walk on is in ``bag``.

    Each message carries its own sequence number (``published /diagnostics``, itself
    included) and the odom count so far. The ones published while the simulator still waited
    for its subscribers (``published /odom`` = 0) may precede the recorder's match
    (VOLATILE): a start-up race of the publisher, not a recorder loss. So: the recorded
    sequence is contiguous, ends at ``published``, and starts before the first odom sample.
    """
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/diagnostics"]
        values = [dict((kv.key, kv.value) for kv in reader.deserialize(raw, c.msgtype)
                       .status[0].values) for c, _, raw in reader.messages(connections=conns)]
    values = [v for v in values if "published /diagnostics" in v]  # the simulator's only
    seq = [int(v["published /diagnostics"]) for v in values]
    assert seq and seq == list(range(seq[0], published + 1)), (seq, published)
    assert seq[0] == 1 or int(values[0]["published /odom"]) == 0, \
        f"diagnostics {seq[0] - 1} published after the walk started are missing: {values[0]}"


#: Trigger services that only answer a query: safe to re-send (see ``call_service``)
QUERY_SERVICES = ("walking_radius", "find_periodic_solution")


def call_trigger(ros_node, name: str, timeout: float = 60.0) -> tuple[bool, str]:
    """Call a std_srvs/Trigger service from the test node; returns (success, message).
    Queries (:data:`QUERY_SERVICES`) are re-sent if an answer is lost; others sent once."""
    idempotent = name.rsplit("/", 1)[-1] in QUERY_SERVICES
    result = call_service(ros_node, Trigger, name, Trigger.Request(), timeout, idempotent)
    return result.success, result.message


def set_parameter(ros_node, node_name: str, name: str, value: object,
                  timeout: float = 20.0) -> tuple[bool, str]:
    """SetParameters on a remote node; returns (successful, reason)."""
    pv = ParameterValue()
    if isinstance(value, bool):
        pv.type, pv.bool_value = ParameterType.PARAMETER_BOOL, value
    elif isinstance(value, int):
        pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, value
    elif isinstance(value, float):
        pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, value
    else:
        pv.type, pv.string_value = ParameterType.PARAMETER_STRING, str(value)
    request = SetParameters.Request(parameters=[Parameter(name=name, value=pv)])
    r = call_service(ros_node, SetParameters, f"{node_name}/set_parameters", request, timeout,
                     idempotent=True).results[0]
    return r.successful, r.reason


def bslip(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    """Run the ``bslip`` CLI of this venv."""
    return subprocess.run([str(BIN / "bslip"), *args], capture_output=True, text=True,
                          timeout=timeout)


def bslip_json(*args: str) -> dict:
    r = bslip(*args, "--json")
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def wait_radius(ros_node, n_strides: int, node: str = "/bslip_analyzer",
                timeout: float = 30.0) -> dict:
    """The analyzer's ``~/walking_radius`` answer once it covers ``n_strides`` (the analyzer
    may lag behind the walk under load)."""
    deadline = time.monotonic() + timeout
    while True:
        ok, msg = call_trigger(ros_node, f"{node}/walking_radius")
        if ok and json.loads(msg)["n_strides"] >= n_strides:
            return json.loads(msg)
        assert time.monotonic() < deadline, msg
        time.sleep(0.2)


def add_gait_topics(rec, k1: float, k2: float, m: float, g: float,  # noqa: ANN001
                    extra: tuple[tuple[str, str], ...] = ()) -> None:
    """Declare a gait bag's topics (odom, both wrenches, stride poses, then ``extra`` (topic,
    type) pairs, /bslip/walker) in the open BagRecorder ``rec`` and write the walker JSON
    (k1, k2 in N/m, m in kg, g in m/s²) that analyze-bag reads, at stamp 0."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from bslip_ros.bags.recorder import WALKER_INFO_TOPIC

    for topic, msgtype in (("/odom", "nav_msgs/msg/Odometry"),
                           ("/leg1/wrench", "geometry_msgs/msg/WrenchStamped"),
                           ("/leg2/wrench", "geometry_msgs/msg/WrenchStamped"),
                           ("/stride", "geometry_msgs/msg/PoseStamped"), *extra,
                           (WALKER_INFO_TOPIC, "std_msgs/msg/String")):
        rec.add_topic(topic, msgtype)
    walker = {"walker": {"k1": k1, "k2": k2, "m": m, "g": g}}
    rec.write(WALKER_INFO_TOPIC, 0, serialize_message(String(data=json.dumps(walker))))


def write_circle_bag(path: Path, n: int = 1200, chunk_bytes: int = 4096,
                     radius: float = 9.0, stride_every: int = 100) -> dict:
    """A synthetic walk on a circle of ``radius`` (odom, two wrenches, stride poses every
    ``stride_every`` samples, 0.1 rad apart, and /bslip/walker), 1 ms apart, in small chunks
    (many chunks to damage). Returns {"messages": n, "chunks": n, "strides": n}."""
    import math

    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message

    from bslip_ros.bags.recorder import BagRecorder

    def stamp(m, ns: int):  # noqa: ANN001, ANN202
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        return m

    strides = 0
    with BagRecorder(path, chunk_bytes=chunk_bytes) as rec:
        add_gait_topics(rec, 14000.0, 14000.0, 80.0, 9.81)
        for i in range(n):
            ns = i * 1_000_000
            phi = i / stride_every * 0.1
            o = stamp(Odometry(), ns)
            o.pose.pose.position.x = radius * math.sin(phi)
            o.pose.pose.position.y = radius * (1 - math.cos(phi))
            o.pose.pose.position.z = 0.9
            o.twist.twist.linear.x = 1.0
            rec.write("/odom", ns, serialize_message(o))
            w = stamp(WrenchStamped(), ns)
            w.wrench.force.z = 700.0 + i % 50
            rec.write("/leg1/wrench", ns, serialize_message(w))
            rec.write("/leg2/wrench", ns, serialize_message(stamp(WrenchStamped(), ns)))
            if i % stride_every == 0:
                s = stamp(PoseStamped(), ns)
                s.pose.position.x, s.pose.position.y = (o.pose.pose.position.x,
                                                        o.pose.pose.position.y)
                s.pose.orientation.z, s.pose.orientation.w = math.sin(phi / 2), math.cos(phi / 2)
                rec.write("/stride", ns, serialize_message(s))
                strides += 1
        messages = sum(rec.counts.values())
    return {"messages": messages, "chunks": rec.chunks_written, "strides": strides}
