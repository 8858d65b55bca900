"""The controller node over the placement contract: answers each swing request
(``leg{N}/swing``) on ``leg{N}/placement`` with the kernel's BO (heading frame) / WO (world
frame) placement, stamped with the request; refuses bad parameter updates; a user's
controller is one function."""

from __future__ import annotations

import math
import signal

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_helpers import node_output, spin_until, stop
from walker_probe import CTRL, get_parameters, node_args, ns, set_parameters, xyz

from bslip_ros import interfaces as io
from bslip_ros.model import BO, WO, find_periodic, reference_walker, xc_to_state
from bslip_ros.nodes import messages as m
from bslip_ros.nodes.controller import ControllerNode

pytestmark = pytest.mark.ros

REQUESTS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
ANSWERS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def _states() -> list[np.ndarray]:
    """Takeoff-like CoM states: the periodic section state, turned and perturbed."""
    solution = find_periodic(reference_walker("A", 0.05))
    out = []
    for heading in (0.0, 0.7, -2.5):
        y, _foot = xc_to_state(solution.xc, heading=heading)
        out.append(y)
    rng = np.random.default_rng(5)
    out.append(out[0] + rng.normal(scale=0.05, size=6))
    return out


class _Requester:
    """The simulator's side of the contract, in the test node."""

    def __init__(self, handle) -> None:
        self.handle = handle
        node = handle.node
        self.got: dict[int, list[Vector3Stamped]] = {1: [], 2: []}
        self.pub = {leg: node.create_publisher(Odometry, io.swing_topic(leg), REQUESTS)
                    for leg in io.LEGS}
        for leg in io.LEGS:
            node.create_subscription(Vector3Stamped, io.placement_topic(leg),
                                     self.got[leg].append, ANSWERS)

    def matched(self) -> bool:
        return all(self.pub[leg].get_subscription_count() >= 1
                   and self.handle.node.count_publishers(io.placement_topic(leg)) >= 1
                   for leg in io.LEGS)

    def exchange(self, states, t0_ns: int) -> list[int]:
        """One request per state and leg (stamps t0 + k ms); wait for the answers."""
        stamps = []
        for k, y in enumerate(states):
            stamp = t0_ns + k * 1_000_000
            for leg in io.LEGS:
                self.pub[leg].publish(m.odometry(stamp, y))
            stamps.append(stamp)
        spin_until(self.handle.executor, lambda: all(
            {ns(c.header.stamp) for c in self.got[leg]} >= set(stamps) for leg in io.LEGS), 20.0)
        return stamps

    def answers(self, leg: int) -> dict[int, Vector3Stamped]:
        return {ns(c.header.stamp): c for c in self.got[leg]}


def test_controller_answers_with_the_kernel_policy_and_refuses_bad_updates(launch, ros_node):
    requester = _Requester(ros_node)
    proc = launch(node_args("bslip-controller", CTRL, "walker.yaml"), "controller")
    assert spin_until(ros_node.executor, requester.matched, 30.0), node_output(proc)

    params = reference_walker("A", 0.05)
    states = _states()

    def check(policy, frame: str, stamps) -> None:
        for leg in io.LEGS:
            answers = requester.answers(leg)
            for stamp, y in zip(stamps, states, strict=True):
                assert stamp in answers, f"no answer for leg {leg} at {stamp}"
                answer = answers[stamp]
                assert answer.header.frame_id == frame
                expected = policy(leg, stamp * 1e-9, y, params)
                assert np.array_equal(xyz(answer.vector), expected.direction)  # bit for bit
                assert math.isclose(np.linalg.norm(expected.direction), 1.0)

    check(BO(), io.HEADING, requester.exchange(states, 1_000_000_000))

    (ok,) = set_parameters(ros_node, CTRL, policy="wo")
    (ok2,) = set_parameters(ros_node, CTRL, psi0_deg=10.0)
    assert ok.successful and ok2.successful, (ok.reason, ok2.reason)
    check(WO(math.radians(10.0)), io.WORLD, requester.exchange(states, 2_000_000_000))

    for name, value in {"policy": "xx", "alpha1_deg": 95.0, "dk": "abc", "k2": -1.0,
                        "beta1_deg": math.inf, "config": "Z", "qos_depth": 10}.items():
        (result,) = set_parameters(ros_node, CTRL, **{name: value})
        assert not result.successful and name in result.reason, (name, result.reason)
    values = get_parameters(ros_node, CTRL, "policy", "alpha1_deg", "k2", "qos_depth")
    assert values[0].string_value == "wo"
    assert math.isnan(values[1].double_value) and math.isnan(values[2].double_value)
    assert values[3].integer_value == 5000

    # a non-finite state gets no answer (never garbage); the node keeps answering
    n = len(requester.got[1])
    requester.pub[1].publish(m.odometry(3_000_000_000, [math.nan] * 6))
    check(WO(math.radians(10.0)), io.WORLD, requester.exchange(states, 4_000_000_000))
    assert all(ns(c.header.stamp) != 3_000_000_000 for c in requester.got[1][n:])
    # exactly one answer per request
    assert len(requester.got[1]) == len(requester.got[2]) == 3 * len(states)
    assert stop(proc, signal.SIGTERM) == 0, node_output(proc)


def test_a_users_controller_is_one_function(ros_node):
    """The template: ``placement(leg, state) -> (direction, frame)``, here a plain function
    run by ControllerNode in this process; its answers carry the request's stamp."""
    seen = []

    def placement(leg, state):
        seen.append((leg, state.t, state.heading))
        return (0.0, 0.3 if leg == 2 else -0.3, -math.sqrt(1.0 - 0.09)), "heading"

    node = ControllerNode(controller=placement, context=ros_node.context)
    ros_node.executor.add_node(node)
    try:
        requester = _Requester(ros_node)
        assert spin_until(ros_node.executor, requester.matched, 20.0)
        states = _states()[:2]
        stamps = requester.exchange(states, 5_000_000_000)
        for leg in io.LEGS:
            answers = requester.answers(leg)
            for stamp in stamps:
                answer = answers[stamp]
                assert answer.header.frame_id == "heading"
                assert xyz(answer.vector)[1] == (0.3 if leg == 2 else -0.3)
        assert sorted(seen) == sorted(
            (leg, m.seconds_of(m.time_msg(stamp)), math.atan2(y[4], y[3]))
            for leg in io.LEGS for stamp, y in zip(stamps, states, strict=True))
        assert node.requests == node.answers == {1: 2, 2: 2}
    finally:
        ros_node.executor.remove_node(node)
        node.destroy_node()
