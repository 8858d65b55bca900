"""``bslip-controller --controller MODULE:CLASS``: a user's controller in its own process.

Over DDS: ``bslip-simulator`` (config/circle.yaml, lockstep, external placement) and
``bslip-controller --controller examples.heading_controller:HeadingController`` as two
processes. The law must straighten the circling walker (heading change over 50 strides
< 1 deg, read from the simulator's ``stride`` poses) and walk the env's headings exactly
(lockstep = the offline walk). A controller class that raises ends its process with exit
status 3 and the traceback's last line.
"""

from __future__ import annotations

import math
import os
import signal
import sys
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_helpers import node_output, spin_until, stop

from bslip_ros.envs import WalkerEnv

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]
CIRCLE = REPO / "config" / "circle.yaml"
ENV = {"PYTHONPATH": os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")]))}
STRIDES = 50
FAST = ["-p", "bslip_simulator:real_time_factor:=0.0", "-p", "bslip_simulator:publish_rate:=50.0",
        "-p", "bslip_simulator:markers_rate:=0.0"]


def test_heading_controller_in_its_own_process_straightens_the_circle(launch, ros_node):
    poses: list[PoseStamped] = []
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    ros_node.node.create_subscription(PoseStamped, "stride", poses.append, qos)
    ros_node.node.create_subscription(Odometry, "odom", lambda msg: None, qos)  # the wait's
    controller = launch(["bslip-controller", "--controller",
                         "examples.heading_controller:HeadingController", "--ros-args",
                         "--params-file", str(CIRCLE)], "controller", ENV)
    sim = launch(["bslip-simulator", "--ros-args", "--params-file", str(CIRCLE), *FAST,
                  "-p", f"bslip_simulator:max_strides:={STRIDES}",
                  "-p", "bslip_simulator:shutdown_on_done:=true",
                  "-p", "bslip_simulator:wait_for_subscribers:=1"], "simulator")
    assert spin_until(ros_node.executor, lambda: len(poses) >= STRIDES + 1, 120.0), \
        node_output(sim) + node_output(controller)
    assert sim.wait(timeout=60) == 0, node_output(sim)
    assert stop(controller, signal.SIGINT) == 0, node_output(controller)
    out = controller.stderr_path.read_text() + controller.stdout_path.read_text()
    assert "controller ready: examples.heading_controller:HeadingController: " \
           "HeadingController(HeadingFeedback(" in out, out
    yaw = np.unwrap([2.0 * math.atan2(p.pose.orientation.z, p.pose.orientation.w)
                     for p in poses[:STRIDES + 1]])
    assert abs(math.degrees(yaw[-1] - yaw[0])) < 1.0, np.degrees(yaw - yaw[0])
    sys.path.insert(0, str(REPO))
    try:
        from examples.heading_env import run
        from examples.heading_feedback import HeadingFeedback
    finally:
        sys.path.remove(str(REPO))
    env = WalkerEnv(config=CIRCLE, max_steps=2 * STRIDES + 2)
    offline = run(env, STRIDES, HeadingFeedback(env.params))
    assert np.abs((yaw - yaw[0]) - offline.errors).max() < 1e-7


def test_a_raising_controller_ends_its_process_with_the_last_traceback_line(launch, tmp_path):
    (tmp_path / "raising_controller.py").write_text(
        "from bslip_ros.nodes.controller import PlacementController\n\n"
        "class Raising(PlacementController):\n"
        "    def placement(self, leg, state):\n"
        "        self.logger.info(f'asked for leg {leg}')\n"
        "        return 1 / 0\n")
    env = {"PYTHONPATH": os.pathsep.join([str(tmp_path), ENV["PYTHONPATH"]])}
    controller = launch([str(Path(sys.executable).parent / "bslip-controller"), "--controller",
                         "raising_controller:Raising", "--ros-args", "--params-file",
                         str(CIRCLE)], "controller", env)
    launch(["bslip-simulator", "--ros-args", "--params-file", str(CIRCLE), *FAST,
            "-p", "bslip_simulator:max_strides:=3"], "simulator")  # swing: TRANSIENT_LOCAL
    assert controller.wait(timeout=90) == 3, node_output(controller)
    err = controller.stderr_path.read_text()
    assert "asked for leg 2" in err, err  # the class got its node's logger
    line = [x for x in err.splitlines() if x.startswith("bslip-controller: the walk failed")]
    assert len(line) == 1, err
    assert "controller raising_controller:Raising raised for the leg-2 swing request stamped " \
           "0.0000 s: ZeroDivisionError: division by zero (" in line[0], line
    assert "raising_controller.py:6 in placement)" in line[0], line
