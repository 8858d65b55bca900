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
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_helpers import node_output, spin_until, stop
from walker_probe import CTRL, get_parameters, node_args, ns, set_parameters, xyz

from bslip_ros import interfaces as io
from bslip_ros.model import BO, WO, find_periodic, reference_walker, xc_to_state
from bslip_ros.nodes import messages as m
from bslip_ros.nodes.controller import ControllerNode
from bslip_ros.nodes.topic_qos import contract_qos

pytestmark = pytest.mark.ros

#: as the simulator's requests; the answers are read as a recorder reads them: a reader
#: that matched the controller's writer only after its first answers still gets them (the
#: graph's count_publishers does not say that this reader matched; a VOLATILE one lost the
#: first answers once)
REQUESTS = ANSWERS = contract_qos(1000)
#: the simulator's kind of placement reader
VOLATILE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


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


def test_a_late_recorder_still_gets_the_placements_already_sent(ros_node, tmp_path):
    """Placements (and swing requests) are TRANSIENT_LOCAL: a recorder (the analyzer node)
    that matches the controller only after it answered still records every placement with
    its request's stamp. A VOLATILE reader matched as late (the simulator's kind) gets none
    of them: a (re)started simulator is never handed old answers."""
    from rclpy.parameter import Parameter

    from bslip_ros.nodes.recorder_node import RecorderNode

    node = ControllerNode(controller=lambda leg, state: ((0.0, 0.0, -1.0), "heading"),
                          context=ros_node.context)
    ros_node.executor.add_node(node)
    analyzer = None
    try:
        requester = _Requester(ros_node)
        assert spin_until(ros_node.executor, requester.matched, 20.0)
        stamps = requester.exchange(_states()[:3], 6_000_000_000)
        assert node.answers == {1: 3, 2: 3}
        # only now: a VOLATILE reader and a recorder
        late = {leg: [] for leg in io.LEGS}
        subs = [ros_node.node.create_subscription(Vector3Stamped, io.placement_topic(leg),
                                                  late[leg].append, VOLATILE)
                for leg in io.LEGS]
        analyzer = RecorderNode(context=ros_node.context, parameter_overrides=[
            Parameter("output_dir", value=str(tmp_path)), Parameter("bag_name", value="late")])
        ros_node.executor.add_node(analyzer)
        topics = [f"/leg{leg}/{kind}" for leg in io.LEGS for kind in ("placement", "swing")]
        assert spin_until(ros_node.executor, lambda: all(
            analyzer.received[t] >= 3 for t in topics), 20.0), analyzer.received
        assert spin_until(ros_node.executor, lambda: all(
            sub.get_publisher_count() >= 1 for sub in subs), 20.0)
        spin_until(ros_node.executor, lambda: False, 0.3)
        assert late == {1: [], 2: []}
        ok, info = analyzer.stop_recording()
        assert ok, info
    finally:
        for n in (analyzer, node):
            if n is not None:
                ros_node.executor.remove_node(n)
                n.destroy_node()
    assert_recorded_once(tmp_path / "late", topics, stamps)


def assert_recorded_once(bag, topics: list[str], stamps: list[int]) -> None:
    """The bag (checked by both independent readers) holds each of ``topics`` exactly once
    per header stamp in ``stamps``."""
    from bag_checks import check_bag, read_ros2_messages

    counts = check_bag(bag)
    assert all(counts[t] == len(stamps) for t in topics), counts
    recorded: dict[str, list[int]] = {}
    for _schema, channel, _message, decoded in read_ros2_messages(
            str(next(bag.glob("*.mcap")))):
        if channel.topic in topics:
            recorded.setdefault(channel.topic, []).append(ns(decoded.header.stamp))
    assert all(sorted(recorded[t]) == stamps for t in topics), recorded


def test_a_users_volatile_placement_writer_is_recorded_once(ros_node, tmp_path):
    """A user's own controller that publishes placements VOLATILE (rclpy's default) is still
    recorded: the analyzer reads the contract topics VOLATILE too, next to TRANSIENT_LOCAL,
    and keeps each message once (a TRANSIENT_LOCAL writer reaches both readers)."""
    from rclpy.parameter import Parameter

    from bslip_ros.nodes.recorder_node import RecorderNode

    analyzer = RecorderNode(context=ros_node.context, parameter_overrides=[
        Parameter("output_dir", value=str(tmp_path)), Parameter("bag_name", value="user")])
    ros_node.executor.add_node(analyzer)
    topics = {io.placement_topic(1): VOLATILE, io.placement_topic(2): contract_qos(100)}
    pubs = {t: ros_node.node.create_publisher(Vector3Stamped, t, q) for t, q in topics.items()}
    try:
        assert spin_until(ros_node.executor, lambda: all(
            p.get_subscription_count() >= 1 for p in pubs.values()), 20.0)
        spin_until(ros_node.executor, lambda: False, 0.5)  # both readers of each topic
        stamps = [1_000_000_000 * (i + 1) for i in range(4)]
        for stamp in stamps:
            for pub in pubs.values():
                msg = Vector3Stamped()
                msg.header.stamp.sec = stamp // 1_000_000_000
                msg.header.frame_id = "heading"
                msg.vector.z = -1.0
                pub.publish(msg)
        names = [f"/{t}" for t in topics]
        assert spin_until(ros_node.executor, lambda: all(
            analyzer.received[t] >= len(stamps) for t in names), 20.0), analyzer.received
        spin_until(ros_node.executor, lambda: False, 0.5)  # a late duplicate would show now
        assert all(analyzer.received[t] == len(stamps) for t in names), analyzer.received
        ok, info = analyzer.stop_recording()
        assert ok, info
    finally:
        for pub in pubs.values():
            ros_node.node.destroy_publisher(pub)
        ros_node.executor.remove_node(analyzer)
        analyzer.destroy_node()
    assert_recorded_once(tmp_path / "user", names, stamps)


def test_placements_are_recorded_without_loss_through_a_recorder_stall(launch, tmp_path):
    """Issue 14: the controller's topics meet the simulator's zero-loss rule. Simulator
    (1 kHz, real time, lockstep) + controller + analyzer; the analyzer is stopped (SIGSTOP)
    for 4 s mid-walk: the bag still holds every swing request, every placement (one per
    request) and every simulator message."""
    import time

    import yaml
    from bag_checks import check_bag
    from ros_helpers import published_per_topic
    from walker_probe import CONFIG

    out = tmp_path / "bags"
    analyzer = launch(["bslip-analyzer", "--ros-args", "--params-file",
                       str(CONFIG / "walker.yaml"), "-p", f"output_dir:={out}",
                       "-p", "bag_name:=stall"], "analyzer")
    controller = launch(node_args("bslip-controller", CTRL, "walker.yaml"), "controller")
    cfg = yaml.safe_load((CONFIG / "walker.yaml").read_text())
    strides = 6
    cfg["/**/bslip_simulator"]["ros__parameters"].update(
        max_strides=strides, shutdown_on_done=True, real_time_factor=1.0,
        publish_rate=1000.0, wait_for_subscribers=1, wait_for_all_topics=True)
    run_yaml = tmp_path / "run.yaml"
    run_yaml.write_text(yaml.safe_dump(cfg))
    sim = launch(["bslip-simulator", "--ros-args", "--params-file", str(run_yaml)], "sim")
    deadline = time.monotonic() + 60.0
    while "subscribers matched" not in sim.stderr_path.read_text():
        assert time.monotonic() < deadline and sim.poll() is None, node_output(sim)
        time.sleep(0.05)
    time.sleep(1.0)
    analyzer.send_signal(signal.SIGSTOP)
    time.sleep(4.0)
    analyzer.send_signal(signal.SIGCONT)
    assert sim.wait(timeout=120) == 0, node_output(sim)
    published = published_per_topic(sim)
    assert "all acknowledged: true" in sim.stderr_path.read_text(), node_output(sim)
    # the controller first: the simulator's exit waited only for its own topics' acks; the
    # controller's placements sent during the stall may still be under repair, and its exit
    # (SIGINT) waits until the recorder acknowledged them (runner.linger). Closing the bag
    # first lost 5 of 6 placements once (1 in ~12 runs).
    assert stop(controller) == 0, node_output(controller)
    assert stop(analyzer, signal.SIGINT) == 0, node_output(analyzer)

    counts = check_bag(out / "stall")
    for leg in io.LEGS:
        assert published[f"/leg{leg}/swing"] == strides
        assert counts[f"/leg{leg}/placement"] == counts[f"/leg{leg}/swing"] == strides, counts
    lost = {t: (n, counts[t]) for t, n in published.items()
            if t != "/diagnostics" and counts[t] != n}
    assert not lost, f"published != recorded: {lost}"
