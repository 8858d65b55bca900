"""``bslip live``: a Foxglove WebSocket client gets every advertised channel (issue 20).

A namespaced walker (``bslip-simulator`` under ``/robot1``, BO in-process) and ``bslip live
--namespace /robot1 --port 0`` run in their own processes; a plain WebSocket client (the
``websockets`` package, subprotocol ``foxglove.sdk.v1``) reads the server's
``advertise``, subscribes to every channel and decodes each channel's messages with the
schema the server advertised (protobuf FileDescriptorSet, or JSON). Checked on the decoded
messages: the CoM pose is the walker's (z near the leg length), the force arrows start at a
foot on the ground (z = 0) and point up, stride events and the walker's diagnostics arrive.
Plus the ROS-free parts: the arrow orientation and the message without foxglove-sdk.
"""

from __future__ import annotations

import base64
import json
import math
import re
import struct
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from ros_helpers import node_output

from bslip_ros.live.view import FOXGLOVE_REQUIREMENT, arrow_quaternion

BIN = Path(sys.executable).parent
SUBPROTOCOL = "foxglove.sdk.v1"


def _rotate_x(q) -> np.ndarray:
    """+x rotated by the unit quaternion q = (x, y, z, w)."""
    x, y, z, w = q
    return np.array([1 - 2 * (y * y + z * z), 2 * (x * y + z * w), 2 * (x * z - y * w)])


@pytest.mark.parametrize("direction", [(0, 0, 1), (1, 0, 0), (-1, 0, 0), (0.3, -0.2, 0.9),
                                       (-0.1, 0.05, -1.0)])
def test_arrow_quaternion_points_along_the_force(direction):
    d = np.asarray(direction, dtype=float)
    q = arrow_quaternion(d)
    assert math.isclose(sum(c * c for c in q), 1.0, rel_tol=1e-12)
    assert np.allclose(_rotate_x(q), d / np.linalg.norm(d), atol=1e-12)


def test_without_foxglove_the_message_names_the_requirement(monkeypatch):
    import subprocess

    code = ("import sys; sys.modules['foxglove'] = None\n"
            "from bslip_ros.cli.main import main; sys.exit(main(['live']))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert FOXGLOVE_REQUIREMENT in proc.stderr and "Traceback" not in proc.stderr


def _decoder(channel: dict):
    """bytes -> decoded message, from the advertised schema."""
    if channel["encoding"] == "json":
        return lambda data: json.loads(data)
    assert channel["encoding"] == "protobuf", channel
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for f in files.file:
        pool.Add(f)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))
    return cls.FromString


def _wait_url(proc, timeout: float) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        found = re.search(r"on (ws://\S+)", node_output(proc))
        if found:
            return found.group(1)
        assert proc.poll() is None, node_output(proc)
        time.sleep(0.2)
    raise AssertionError("bslip live printed no URL\n" + node_output(proc))


@pytest.mark.ros
def test_a_websocket_client_receives_every_channel(launch):
    pytest.importorskip("foxglove")
    pytest.importorskip("google.protobuf")
    from websockets.sync.client import connect

    launch([str(BIN / "bslip-simulator"), "--ros-args", "-r", "__ns:=/robot1",
            "-p", "leg_placement:=bo", "-p", "real_time_factor:=1.0",
            "-p", "markers_rate:=0.0", "-p", "diagnostics_period:=0.5"], "sim")
    live = launch([str(BIN / "bslip"), "live", "--namespace", "/robot1", "--port", "0",
                   "--rate", "20"], "live")
    url = _wait_url(live, 120)
    got: dict[str, list] = {}
    with connect(url, subprotocols=[SUBPROTOCOL], open_timeout=60) as ws:
        channels: dict[int, dict] = {}
        deadline = time.monotonic() + 30
        while len(channels) < 7 and time.monotonic() < deadline:
            msg = ws.recv(timeout=30)
            if isinstance(msg, str) and json.loads(msg)["op"] == "advertise":
                for c in json.loads(msg)["channels"]:
                    channels[c["id"]] = c
        topics = sorted(c["topic"] for c in channels.values())
        assert topics == sorted(f"/robot1/{n}" for n in (
            "scene", "com_pose", "com_path", "transforms", "events", "diagnostics", "state")), \
            topics
        decoders = {cid: _decoder(c) for cid, c in channels.items()}
        subs = {i: cid for i, cid in enumerate(channels)}
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": i, "channelId": cid} for i, cid in subs.items()]}))
        deadline = time.monotonic() + 120  # the walker starts (solves its gait) meanwhile
        while time.monotonic() < deadline:
            msg = ws.recv(timeout=120)
            if isinstance(msg, str) or msg[0] != 1:  # 1 = MessageData
                continue
            sub, _log_time = struct.unpack_from("<IQ", msg, 1)
            topic = channels[subs[sub]]["topic"].rsplit("/", 1)[-1]
            got.setdefault(topic, []).append(decoders[subs[sub]](msg[13:]))
            events = [e.message for e in got.get("events", [])]
            arrows = [a for s in got.get("scene", []) for e in s.entities for a in e.arrows]
            if len(got) == 7 and any("stride" in e for e in events) and arrows:
                break
    assert len(got) == 7, (sorted(got), node_output(live))
    pose = got["com_pose"][-1].pose.position
    assert 0.8 < pose.z < 1.1 and got["com_pose"][-1].frame_id == "world"
    assert len(got["com_path"][-1].poses) >= 1
    arrows = [a for s in got["scene"] for e in s.entities for a in e.arrows]
    assert all(abs(a.pose.position.z) < 1e-9 for a in arrows)  # at a foot on the ground
    assert all(_rotate_x((a.pose.orientation.x, a.pose.orientation.y, a.pose.orientation.z,
                          a.pose.orientation.w))[2] > 0.5 for a in arrows)  # pushing up
    events = " ".join(e.message for e in got["events"])
    assert "touchdown" in events and "stride" in events
    assert any(d.name == "robot1/bslip_simulator: walker" for d in got["diagnostics"])
    state = got["state"][-1]
    assert state["version"] == 1 and math.isclose(
        state["speed"], float(np.linalg.norm(state["velocity"])), rel_tol=1e-12)
    tf = got["transforms"][-1].transforms[0]
    assert (tf.parent_frame_id, tf.child_frame_id) == ("world", "robot1/com")


@pytest.mark.ros
def test_bringup_live_serves_its_walker(launch, tmp_path):
    pytest.importorskip("foxglove")
    from websockets.sync.client import connect

    repo = Path(__file__).resolve().parents[1]
    proc = launch([str(BIN / "bslip-bringup"), "--live", "--live-port", "0", "--ros-args",
                   "--params-file", str(repo / "config" / "walker.yaml"),
                   "-p", "bslip_analyzer:record:=false",
                   "-p", f"bslip_analyzer:output_dir:={tmp_path / 'bags'}",
                   "-p", "bslip_simulator:markers_rate:=0.0"], "bringup")
    url = _wait_url(proc, 120)
    with connect(url, subprotocols=[SUBPROTOCOL], open_timeout=60) as ws:
        channels = {}
        while len(channels) < 7:
            msg = ws.recv(timeout=60)
            if isinstance(msg, str) and json.loads(msg)["op"] == "advertise":
                channels.update({c["topic"]: c["id"] for c in json.loads(msg)["channels"]})
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": 0, "channelId": channels["/walker/state"]}]}))
        while True:
            msg = ws.recv(timeout=120)
            if isinstance(msg, bytes) and msg[0] == 1:
                state = json.loads(msg[13:])
                break
    assert state["version"] == 1 and 0.8 < state["com"][2] < 1.1, state
