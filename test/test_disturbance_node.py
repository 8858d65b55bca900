"""Disturbances in the simulator node over DDS (docs/robustness.md): a schedule given as the
``disturbances`` parameter and a push published on ``push`` at run time are applied and
published on ``disturbance/push`` / ``disturbance/ground_step``; what the node applies is
what the ROS-free session applies (same instants, same Δv). Assertions in model time."""

from __future__ import annotations

import json

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped, Vector3Stamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_helpers import node_output, published_per_topic
from walker_probe import SIM, WalkerProbe, node_args, ns, xyz

from bslip_ros import interfaces as io
from bslip_ros.model import BO, Walker, find_periodic, reference_walker
from bslip_ros.model.disturbance import schedule_from_dict
from bslip_ros.nodes import messages as m
from bslip_ros.session import DisturbanceRecord, WalkSession

pytestmark = pytest.mark.ros

FREE = dict(real_time_factor=0.0, publish_clock=False, free_run_batch=50)
SCHEDULE = {"schema": "bslip_disturbances/1",
            "pushes": [{"dv": [0.0, 0.05, 0.0], "frame": "heading", "t": 0.3},
                       {"dv": [0.0, -0.05, 0.0], "frame": "heading", "leg": 2, "phase": 0.5,
                        "stride": 1}],
            "ground": {"steps": [[-0.004, 3]]}}


def _listen(ros_node) -> tuple[list, list]:
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    pushes: list[Vector3Stamped] = []
    steps: list[PointStamped] = []
    ros_node.node.create_subscription(Vector3Stamped, io.PUSH_APPLIED, pushes.append, qos)
    ros_node.node.create_subscription(PointStamped, io.GROUND_STEP_APPLIED, steps.append, qos)
    return pushes, steps


def test_scheduled_disturbances_are_applied_published_and_match_the_session(launch,
                                                                              ros_node):
    probe = WalkerProbe(ros_node)
    pushes, steps = _listen(ros_node)
    proc = launch(node_args("bslip-simulator", SIM, "walker.yaml", leg_placement="bo",
                            max_strides=3, shutdown_on_done=True, wait_for_subscribers=1,
                            disturbances="'" + json.dumps(SCHEDULE) + "'", **FREE), "sim")
    probe.spin_until(lambda: proc.poll() is not None, 60.0)
    assert proc.poll() == 0, node_output(proc)
    published = published_per_topic(proc)
    assert published[f"/{io.PUSH_APPLIED}"] == 2 and published[f"/{io.GROUND_STEP_APPLIED}"] == 1
    probe.spin_until(lambda: len(pushes) == 2 and len(steps) == 1, 30.0)
    # the same walk, offline
    params = reference_walker("A", 0.05)
    session = WalkSession(Walker.from_xc(params, find_periodic(params).xc), policy=BO(),
                          max_strides=3, disturbances=schedule_from_dict(SCHEDULE))
    applied = [r for r in session.run(3) if isinstance(r, DisturbanceRecord)]
    want_pushes = [r for r in applied if r.kind.value == "push"]
    want_step = next(r for r in applied if r.kind.value == "ground_step")
    assert [ns(p.header.stamp) for p in pushes] == [m.stamp_ns(r.t) for r in want_pushes]
    for got, want in zip(pushes, want_pushes, strict=True):
        assert got.header.frame_id == "world"
        assert np.allclose(xyz(got.vector), want.dv, atol=1e-12)
    assert ns(steps[0].header.stamp) == m.stamp_ns(want_step.t)
    assert np.allclose(xyz(steps[0].point), want_step.point, atol=1e-9)
    assert xyz(steps[0].point)[2] == pytest.approx(-0.004, abs=1e-12)


def test_a_live_push_is_applied_and_a_bad_one_refused(launch, ros_node):
    probe = WalkerProbe(ros_node)
    pushes, _steps = _listen(ros_node)
    pub = ros_node.node.create_publisher(Vector3Stamped, io.PUSH, 10)
    proc = launch(node_args("bslip-simulator", SIM, "walker.yaml", leg_placement="bo",
                            max_strides=4, shutdown_on_done=True, wait_for_subscribers=1,
                            real_time_factor=1.0, publish_clock=False), "sim")
    assert probe.spin_until(lambda: len(probe.odom) > 10 and pub.get_subscription_count(),
                            60.0), node_output(proc)
    bad = Vector3Stamped(header=m.header(0, "base_link"), vector=m.vector3([0.1, 0, 0]))
    pub.publish(bad)
    good = Vector3Stamped(header=m.header(0, "world"), vector=m.vector3([0.0, 0.03, 0.0]))
    pub.publish(good)
    assert probe.spin_until(lambda: len(pushes) == 1, 60.0), node_output(proc)
    probe.spin_until(lambda: proc.poll() is not None, 60.0)
    assert proc.poll() == 0, node_output(proc)
    assert np.allclose(xyz(pushes[0].vector), [0.0, 0.03, 0.0])
    err = proc.stderr_path.read_text()
    assert "push refused" in err and "frame = 'base_link' is unknown" in err, err
    probe.receive_all(published_per_topic(proc))
    # applied at the walker's model time when it arrived: after the first odom, and the walk
    # went on from there (4 strides, no failure)
    assert ns(pushes[0].header.stamp) > ns(probe.odom[0].header.stamp)
    assert len(probe.strides) == 5
