"""QoS as the user chooses (issue 20): qos_overrides applied, recorded, offered again on replay.

A namespaced walker (``bslip-bringup -r __ns:=/robot1``) whose params file offers the 500 Hz
``odom`` best-effort (``qos_overrides./robot1/odom.publisher.reliability: best_effort``, the
recorder's subscription likewise): the bag's ``offered_qos_profiles`` say what each topic's
publishers offered (odom best-effort, stride reliable, the swing requests transient-local),
and ``bslip replay`` offers the same again (a graph query of its publishers), with the
walker's own ``/robot1/clock`` regenerated under that name. Plus the conversion, ROS-free.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_helpers import node_output, spin_until

from bslip_ros.nodes.bag_qos import replay_qos, to_bag_qos

REPO = Path(__file__).resolve().parents[1]
NS = "/robot1"
OVERRIDES = f"""\
/**:
  ros__parameters:
    qos_overrides:
      {NS}/odom:
        publisher:
          reliability: best_effort
        subscription:
          reliability: best_effort
"""


def test_replay_qos_follows_the_recorded_publishers():
    reliable = to_bag_qos(QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE,
                                     durability=DurabilityPolicy.TRANSIENT_LOCAL))
    best = to_bag_qos(QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT))
    fallback = QoSProfile(depth=3)
    assert replay_qos([], 7, fallback) is fallback
    q = replay_qos([reliable], 7, fallback)
    assert (q.reliability, q.durability, q.depth) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL, 7)
    q = replay_qos([reliable, best], 7, fallback)
    assert (q.reliability, q.durability) == (ReliabilityPolicy.BEST_EFFORT,
                                             DurabilityPolicy.VOLATILE)


@pytest.mark.ros
def test_overridden_qos_is_recorded_and_replayed(launch, ros_node, tmp_path):
    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import QosDurability, QosReliability

    overrides = tmp_path / "qos.yaml"
    overrides.write_text(OVERRIDES)
    proc = launch(["bslip-bringup", "--strides", "3", "--ros-args", "-r", f"__ns:={NS}",
                   "--params-file", str(REPO / "config" / "walker.yaml"),
                   "--params-file", str(overrides),
                   "-p", "bslip_simulator:real_time_factor:=4.0",
                   "-p", "bslip_simulator:markers_rate:=0.0",
                   "-p", f"bslip_analyzer:output_dir:={tmp_path / 'bags'}"], "bringup")
    assert proc.wait(timeout=300) == 0, node_output(proc)
    (meta,) = (tmp_path / "bags").glob("*/metadata.yaml")
    with AnyReader([meta.parent]) as reader:
        offered = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts[f"{NS}/odom"] > 100, node_output(proc)
    (odom,) = offered[f"{NS}/odom"]
    assert odom.reliability == QosReliability.BEST_EFFORT
    assert all(q.reliability == QosReliability.RELIABLE for q in offered[f"{NS}/stride"])
    assert offered[f"{NS}/stride"], "no offered QoS recorded for stride"
    assert all(q.durability == QosDurability.TRANSIENT_LOCAL
               for q in offered[f"{NS}/leg1/swing"]) and offered[f"{NS}/leg1/swing"]

    replay = launch(["bslip", "replay", str(meta.parent), "--delay", "30"], "replay")
    node = ros_node.node

    def publishers_up() -> bool:
        return all(node.get_publishers_info_by_topic(t) for t in (
            f"{NS}/odom", f"{NS}/stride", f"{NS}/clock"))

    deadline = time.monotonic() + 90
    while not publishers_up() and time.monotonic() < deadline:
        spin_until(ros_node.executor, lambda: False, 0.2)
    assert publishers_up(), node_output(replay)
    (pub,) = node.get_publishers_info_by_topic(f"{NS}/odom")
    assert pub.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
    (pub,) = node.get_publishers_info_by_topic(f"{NS}/stride")
    assert pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE
    assert not node.get_publishers_info_by_topic("/clock")  # the walker's clock, by its name
