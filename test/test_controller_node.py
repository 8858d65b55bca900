"""The controller node in its own process: answers odometry with the core's BO / WO leg
directions, stamped with the odometry it answers; refuses bad parameter updates."""

from __future__ import annotations

import math
import signal

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_helpers import node_output, spin_until, stop
from walker_probe import CTRL, get_parameters, node_args, ns, set_parameters, xyz

from bslip_ros.model import BO, WO, find_periodic, reference_walker, xc_to_state
from bslip_ros.nodes import messages as m

pytestmark = pytest.mark.ros


def _states() -> list[np.ndarray]:
    """Touchdown-like CoM states: the periodic section state, turned and perturbed."""
    solution = find_periodic(reference_walker("A", 0.05))
    out = []
    for heading in (0.0, 0.7, -2.5):
        y, _foot = xc_to_state(solution.xc, heading=heading)
        out.append(y)
    rng = np.random.default_rng(5)
    out.append(out[0] + rng.normal(scale=0.05, size=6))
    return out


def _exchange(handle, pub, got, states, t0_ns: int) -> list[int]:
    """Publish one odom per state (stamps t0 + k ms); wait for both legs' answers."""
    stamps = []
    for k, y in enumerate(states):
        stamp = t0_ns + k * 1_000_000
        pub.publish(m.odometry(stamp, y))
        stamps.append(stamp)
    spin_until(handle.executor, lambda: all(
        {ns(c.header.stamp) for c in got[leg]} >= set(stamps) for leg in (1, 2)), 10.0)
    return stamps


def test_controller_answers_with_the_core_policy_and_refuses_bad_updates(launch, ros_node):
    node = ros_node.node
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    got: dict[int, list[Vector3Stamped]] = {1: [], 2: []}
    for leg in (1, 2):
        node.create_subscription(Vector3Stamped, f"leg{leg}/command", got[leg].append, qos)
    pub = node.create_publisher(Odometry, "odom", qos)
    proc = launch(node_args("bslip-controller", CTRL, "walker.yaml"), "controller")
    assert spin_until(ros_node.executor, lambda: pub.get_subscription_count() >= 1
                      and node.count_publishers("leg2/command") >= 1, 30.0), node_output(proc)

    params = reference_walker("A", 0.05)
    states = _states()
    # warm-up until both directions are matched (answers to earlier odoms may be lost)
    for k in range(300):
        pub.publish(m.odometry(k, states[0]))
        if spin_until(ros_node.executor, lambda: got[1] and got[2], 0.1):
            break
    assert got[1] and got[2], node_output(proc)

    def check(policy, stamps) -> None:
        for leg in (1, 2):
            answers = {ns(c.header.stamp): c for c in got[leg]}
            for stamp, y in zip(stamps, states, strict=True):
                assert stamp in answers, f"no answer for leg {leg} at {stamp}"
                cmd = answers[stamp]
                placement = policy(leg, stamp * 1e-9, np.asarray(y, dtype=float), params)
                assert cmd.header.frame_id == placement.frame.value  # "heading" for BO
                expected = placement.direction
                assert np.array_equal(xyz(cmd.vector), expected)  # bit for bit
                assert math.isclose(np.linalg.norm(expected), 1.0) and expected[2] < 0.0

    check(BO(), _exchange(ros_node, pub, got, states, 1_000_000_000))

    (ok,) = set_parameters(ros_node, CTRL, policy="wo")
    (ok2,) = set_parameters(ros_node, CTRL, psi0_deg=10.0)
    assert ok.successful and ok2.successful, (ok.reason, ok2.reason)
    check(WO(math.radians(10.0)), _exchange(ros_node, pub, got, states, 2_000_000_000))

    for name, value in {"policy": "xx", "alpha1_deg": 95.0, "dk": "abc", "k2": -1.0,
                        "beta1_deg": math.inf, "config": "Z"}.items():
        (result,) = set_parameters(ros_node, CTRL, **{name: value})
        assert not result.successful and name in result.reason, (name, result.reason)
    values = get_parameters(ros_node, CTRL, "policy", "alpha1_deg", "k2")
    assert values[0].string_value == "wo"
    assert math.isnan(values[1].double_value) and math.isnan(values[2].double_value)

    # a non-finite state gets no command (never garbage); the node keeps answering
    n = len(got[1])
    pub.publish(m.odometry(3_000_000_000, [math.nan] * 6))
    check(WO(math.radians(10.0)), _exchange(ros_node, pub, got, states, 4_000_000_000))
    assert all(ns(c.header.stamp) != 3_000_000_000 for c in got[1][n:])
    assert stop(proc, signal.SIGTERM) == 0, node_output(proc)
