"""Two namespaced walkers on one domain (issue 20): own settings, own topics, own clock.

Two ``bslip-bringup`` processes on the same ROS_DOMAIN_ID, ``-r __ns:=/robot1`` with
config/walker.yaml (straight) and ``/robot2`` with config/circle.yaml (dbeta 2 deg), each
walking a few strides at 4x real time and recording its own bag. Checked:

- each runs its own settings: the node blocks (``/**/bslip_simulator:``) applied under the
  namespace (leg placement ``external`` with lockstep: the summary says so), and the bag's
  walker record holds that walker's dbeta;
- each bag holds only its own walker's topics (every name under its namespace) and its own
  clock (``<ns>/clock``: the executables remap ``/clock:=clock``), with published == recorded
  on every simulator topic (the summary) and the clock never jumping back (each recorded
  clock stamp >= the previous) while the other walker ran at the same time;
- the diagnostics of both walkers are on the absolute ``/diagnostics``, ``hardware_id`` the
  walker's namespace (seen by a monitor in the test process).
"""

from __future__ import annotations

import json
import re

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from ros_helpers import node_output, spin_until

from bslip_ros.bags.recorder import WALKER_INFO_TOPIC

pytestmark = pytest.mark.ros

WALKERS = {"/robot1": ("walker.yaml", 0.0), "/robot2": ("circle.yaml", 2.0)}
STRIDES = 4


def _read(bag_dir):
    """topic -> (type, [(log ns, message)]) of a bag (rosbags' AnyReader)."""
    from rosbags.highlevel import AnyReader

    out: dict[str, tuple[str, list]] = {}
    with AnyReader([bag_dir]) as reader:
        for conn in reader.connections:
            out.setdefault(conn.topic, (conn.msgtype, []))
        for conn, t, raw in reader.messages():
            out[conn.topic][1].append((t, reader.deserialize(raw, conn.msgtype)))
    return out


def test_two_namespaced_walkers_keep_to_themselves(launch, ros_node, tmp_path):
    from pathlib import Path

    repo = Path(__file__).resolve().parents[1]
    diagnostics: list = []
    ros_node.node.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, 100)
    procs = {}
    for ns, (config, _) in WALKERS.items():
        procs[ns] = launch([
            "bslip-bringup", "--strides", str(STRIDES), "--ros-args", "-r", f"__ns:={ns}",
            "--params-file", str(repo / "config" / config),
            "-p", "bslip_simulator:real_time_factor:=4.0",
            "-p", "bslip_simulator:markers_rate:=0.0",
            "-p", f"bslip_analyzer:output_dir:={tmp_path / ns.strip('/')}"], ns.strip("/"))
    for proc in procs.values():
        spin_until(ros_node.executor, lambda p=proc: p.poll() is not None, 300)
        assert proc.wait(timeout=60) == 0, node_output(proc)
    for ns, (_config, dbeta) in WALKERS.items():
        proc = procs[ns]
        out = proc.stdout_path.read_text()
        assert "leg placement external (lockstep)" in out, node_output(proc)
        assert re.search(r"published == recorded on all \d+ simulator topics", out), out
        (meta,) = (tmp_path / ns.strip("/")).glob("*/metadata.yaml")
        bag = _read(meta.parent)
        # (/bslip/walker: the recorder's own record of its walker, written into the bag only)
        assert all(t.startswith(ns + "/") or t in ("/diagnostics", WALKER_INFO_TOPIC)
                   for t in bag), sorted(bag)
        assert f"{ns}/clock" in bag and "/clock" not in bag, sorted(bag)
        stamps = [m.clock.sec * 10**9 + m.clock.nanosec for _, m in bag[f"{ns}/clock"][1]]
        steps = [b - a for a, b in zip(stamps[:-1], stamps[1:], strict=True)]
        assert len(stamps) > 100 and min(steps) >= 0, "the clock jumped back"
        info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
        counts = {t["topic_metadata"]["name"]: t["message_count"]
                  for t in info["topics_with_message_count"]}
        published = json.loads(re.search(r"published per topic: (\{.*\})",
                                         proc.stderr_path.read_text()).group(1))
        assert counts[f"{ns}/clock"] == published[f"{ns}/clock"], (counts, published)
        records = [m for _, m in bag[WALKER_INFO_TOPIC][1]]  # (re-announced with walk info)
        assert records and all(json.loads(r.data)["parameters"]["dbeta_deg"] == dbeta
                               for r in records), records  # this walker's settings
        if "/diagnostics" in bag:
            ids = {s.hardware_id for _, m in bag["/diagnostics"][1] for s in m.status}
            assert ids <= {ns}, f"{ns}'s bag recorded another walker's diagnostics: {ids}"
    hardware = {s.hardware_id for msg in diagnostics for s in msg.status}
    assert set(WALKERS) <= hardware, hardware
