"""Managed simulator and analyzer (``managed: true``): lifecycle transitions from outside.

Both executables start under ``/robot1`` as lifecycle nodes and are driven by a client in the
test process through the standard ``lifecycle_msgs`` services, as a lab's orchestration
would: unconfigured (nothing published, no bag) -> configure (the simulator solves its
walker) -> activate (the analyzer opens a bag, the simulator walks) -> deactivate (the
simulator pauses: no more odometry; the analyzer closes its bag) -> cleanup (unconfigured,
the simulator's topics gone) -> configure + activate again (walks afresh from its start).
"""

from __future__ import annotations

import time

import pytest
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from nav_msgs.msg import Odometry
from ros_helpers import call_service, node_output, spin_until

pytestmark = pytest.mark.ros

NS = "/robot1"
SIM, ANA = f"{NS}/bslip_simulator", f"{NS}/bslip_analyzer"


def _state(ros_node, node: str) -> int:
    return call_service(ros_node, GetState, f"{node}/get_state", GetState.Request(),
                        timeout=90, idempotent=True).current_state.id


def _change(ros_node, node: str, transition: int) -> bool:
    request = ChangeState.Request(transition=Transition(id=transition))
    return call_service(ros_node, ChangeState, f"{node}/change_state", request,
                        timeout=120, reuse=True).success


def _ns(stamp) -> int:  # noqa: ANN001
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _quiet(spin, msgs: list, quiet: float, timeout: float) -> bool:  # noqa: ANN001
    """Spin until no message arrived for ``quiet`` s (at most ``timeout`` s)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        n = len(msgs)
        spin_until(spin, lambda n=n: len(msgs) > n, quiet)
        if len(msgs) == n:
            return True
    return False


def test_lifecycle_transitions_of_both_managed_nodes(launch, ros_node, tmp_path):
    sim = launch(["bslip-simulator", "--ros-args", "-r", f"__ns:={NS}", "-p", "managed:=true",
                  "-p", "leg_placement:=bo", "-p", "markers_rate:=0.0",
                  "-p", "real_time_factor:=2.0"], "sim")
    ana = launch(["bslip-analyzer", "--ros-args", "-r", f"__ns:={NS}", "-p", "managed:=true",
                  "-p", f"output_dir:={tmp_path / 'bags'}"], "ana")
    odom: list[Odometry] = []
    ros_node.node.create_subscription(Odometry, f"{NS}/odom", odom.append, 1000)
    spin = ros_node.executor

    for node in (SIM, ANA):
        assert _state(ros_node, node) == State.PRIMARY_STATE_UNCONFIGURED, node_output(sim)
    assert not list(tmp_path.glob("bags/*")) and not odom

    for node in (SIM, ANA):
        assert _change(ros_node, node, Transition.TRANSITION_CONFIGURE), node
        assert _state(ros_node, node) == State.PRIMARY_STATE_INACTIVE
    spin_until(spin, lambda: False, 1.0)
    assert not odom, "an inactive simulator published"
    assert "periodic solution" in node_output(sim)  # configure solved the walker

    assert _change(ros_node, ANA, Transition.TRANSITION_ACTIVATE)
    assert len(list(tmp_path.glob("bags/*"))) == 1  # activate opened the bag
    assert _change(ros_node, SIM, Transition.TRANSITION_ACTIVATE)
    assert _state(ros_node, SIM) == State.PRIMARY_STATE_ACTIVE
    assert spin_until(spin, lambda: len(odom) > 200, 120), node_output(sim)

    assert _change(ros_node, SIM, Transition.TRANSITION_DEACTIVATE)
    assert _quiet(spin, odom, 1.5, 60), "a deactivated simulator kept walking"
    paused, n = odom[-1].header.stamp, len(odom)
    assert _change(ros_node, ANA, Transition.TRANSITION_DEACTIVATE)
    assert list(tmp_path.glob("bags/*/metadata.yaml")), node_output(ana)  # bag closed

    assert _change(ros_node, SIM, Transition.TRANSITION_ACTIVATE)  # resumes where it paused
    assert spin_until(spin, lambda: len(odom) > n + 50, 60), node_output(sim)
    # model time stood still while paused: the walk goes on from the paused stamp
    gap = _ns(odom[n].header.stamp) - _ns(paused)
    assert 0 < gap <= 10_000_000, f"resumed {gap} ns after the pause"
    assert _change(ros_node, SIM, Transition.TRANSITION_DEACTIVATE)

    for node in (SIM, ANA):
        assert _change(ros_node, node, Transition.TRANSITION_CLEANUP), node
        assert _state(ros_node, node) == State.PRIMARY_STATE_UNCONFIGURED
    deadline = time.monotonic() + 30
    while ros_node.node.count_publishers(f"{NS}/odom") and time.monotonic() < deadline:
        spin_until(spin, lambda: False, 0.2)
    assert ros_node.node.count_publishers(f"{NS}/odom") == 0, "cleanup left the topics"

    # configure + activate again: a fresh walk from the start state (model time 0)
    n = len(odom)
    assert _change(ros_node, SIM, Transition.TRANSITION_CONFIGURE)
    assert _change(ros_node, SIM, Transition.TRANSITION_ACTIVATE)
    assert spin_until(spin, lambda: len(odom) > n + 10, 120), node_output(sim)
    assert odom[n].header.stamp.sec == 0
    assert "Traceback" not in node_output(sim) + node_output(ana)
