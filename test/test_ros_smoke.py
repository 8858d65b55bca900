"""ROS smoke test: this package's heartbeat node, in its own process, reaches an rclpy node here.

Real rclpy over real DDS (FastDDS, localhost, this session's ROS_DOMAIN_ID from conftest.py).
"""

from __future__ import annotations

import os
import signal

import pytest
from ros_helpers import call_service, node_output, spin_until, stop
from std_msgs.msg import Header

pytestmark = pytest.mark.ros


def test_heartbeat_process_publishes_to_test_node(launch, ros_node):
    proc = launch(
        ["bslip-heartbeat", "--ros-args", "-p", "rate:=20.0", "-p", "frame_id:=smoke"],
        "heartbeat",
    )
    received: list[Header] = []
    ros_node.node.create_subscription(Header, "heartbeat", received.append, 10)

    got_three = spin_until(ros_node.executor, lambda: len(received) >= 3, timeout=20.0)
    assert proc.poll() is None, node_output(proc)
    assert got_three, f"received {len(received)} heartbeats in 20 s\n{node_output(proc)}"

    assert all(msg.frame_id == "smoke" for msg in received)
    stamps = [msg.stamp.sec + 1e-9 * msg.stamp.nanosec for msg in received]
    assert stamps == sorted(stamps) and stamps[-1] > 0.0
    # The publisher is the separate process, found through discovery on this session's domain.
    infos = ros_node.node.get_publishers_info_by_topic("/heartbeat")
    assert [info.node_name for info in infos] == ["bslip_heartbeat"]

    assert stop(proc, signal.SIGINT) == 0, node_output(proc)


def test_heartbeat_exits_cleanly_on_sigterm(launch, ros_node):
    proc = launch(["bslip-heartbeat"], "heartbeat")
    received: list[Header] = []
    ros_node.node.create_subscription(Header, "heartbeat", received.append, 10)
    assert spin_until(ros_node.executor, lambda: received, timeout=20.0), node_output(proc)
    assert stop(proc, signal.SIGTERM) == 0, node_output(proc)


def test_session_environment_is_isolated():
    assert 1 <= int(os.environ["ROS_DOMAIN_ID"]) <= 200
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert os.path.isdir(os.environ["ROS_LOG_DIR"])
    assert os.environ["MPLBACKEND"] == "Agg"


def test_session_domain_id_is_locked_for_this_session():
    """Another session trying the same id cannot take its lock (conftest's exclusive flock)."""
    import fcntl

    path = f"/tmp/bslip_ros_domain_{os.environ['ROS_DOMAIN_ID']}.lock"
    with open(path, "a+") as other, pytest.raises(BlockingIOError):
        fcntl.flock(other, fcntl.LOCK_EX | fcntl.LOCK_NB)


def test_heartbeat_rejects_out_of_range_rate_and_keeps_running(launch, ros_node):
    """A bad parameter update over the real parameter service is refused; the node survives."""
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    proc = launch(["bslip-heartbeat", "--ros-args", "-p", "rate:=50.0"], "heartbeat")

    def set_rate(value: float):
        request = SetParameters.Request(
            parameters=[
                ParameterMsg(
                    name="rate",
                    value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value),
                )
            ]
        )
        response = call_service(ros_node, SetParameters, "/bslip_heartbeat/set_parameters",
                                request, timeout=20.0, idempotent=True)
        return response.results[0]

    refused = set_rate(0.0)
    assert not refused.successful and "rate" in refused.reason
    assert set_rate(5.0).successful

    received: list[Header] = []
    ros_node.node.create_subscription(Header, "heartbeat", received.append, 10)
    assert spin_until(ros_node.executor, lambda: len(received) >= 2, timeout=10.0)
    assert proc.poll() is None, node_output(proc)
    assert stop(proc) == 0, node_output(proc)
