"""The examples/ programs, run as a user runs them, and ``bslip-bringup --controller``.

The heading-feedback law (examples/heading_feedback.py) must hold config/circle.yaml's
heading (a walker that circles with r ~ 11.6 m, ~5 deg per stride) within 1 deg after 50
strides: through the Gymnasium env in-process and as ``python -m examples.heading_env``, and
as a controller node in ``bslip-bringup --controller ...`` over DDS (headings read from the
simulator's ``stride`` poses). The law is not told the walker's asymmetry; at the end its
azimuth correction must cancel it (-dbeta/2). ``examples/client_demo.py`` runs against a
live walker. A bad ``--controller`` gives one line naming the option and exit status 2.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_helpers import node_output, spin_until

from bslip_ros.envs import WalkerEnv

REPO = Path(__file__).resolve().parents[1]
CIRCLE = REPO / "config" / "circle.yaml"
BIN = Path(sys.executable).parent
#: the examples are imported as ``examples.*`` from the repository root
EXAMPLES_ENV = {"PYTHONPATH": os.pathsep.join(filter(None, [str(REPO),
                                                            os.environ.get("PYTHONPATH")]))}
STRIDES = 50
TOLERANCE_DEG = 1.0


def _run(argv: list[str], cwd: Path = REPO, timeout: float = 120.0,
         ) -> subprocess.CompletedProcess:
    return subprocess.run(argv, cwd=cwd, capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **EXAMPLES_ENV}, stdin=subprocess.DEVNULL)


def test_the_law_through_the_env_holds_the_heading_and_learns_the_asymmetry():
    sys.path.insert(0, str(REPO))
    try:
        from examples.heading_env import run
        from examples.heading_feedback import HeadingFeedback
    finally:
        sys.path.remove(str(REPO))
    env = WalkerEnv(config=CIRCLE, max_steps=2 * STRIDES + 2)
    free = run(env, STRIDES, None)
    assert not free.failure
    # the uncorrected walker turns by the core's heading change per stride
    assert np.allclose(np.diff(free.headings), env.periodic.metrics.heading_change, atol=1e-8)
    assert abs(math.degrees(free.errors[-1])) > 90.0
    law = HeadingFeedback(env.params)
    held = run(env, STRIDES, law)
    assert not held.failure and len(held.headings) == STRIDES + 1
    assert abs(math.degrees(held.errors[-1])) < TOLERANCE_DEG
    asymmetry = 0.5 * (env.params.beta1 + env.params.beta2)  # dbeta/2, unknown to the law
    assert law.correction == pytest.approx(-asymmetry, rel=1e-3)
    assert law.rho < 1.0  # the loop model's closed loop is stable


def test_heading_env_script():
    proc = _run([sys.executable, "-m", "examples.heading_env", "--strides", str(STRIDES)])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    line = next(x for x in proc.stdout.splitlines() if x.startswith("with the law"))
    error = float(re.search(r"after 50 strides = ([-+]\d+\.\d+) deg", line).group(1))
    assert abs(error) < TOLERANCE_DEG, proc.stdout


@pytest.mark.ros
def test_the_law_as_a_controller_node_over_dds(launch, ros_node):
    """``bslip-bringup --controller examples.heading_controller:HeadingController``."""
    poses: list[PoseStamped] = []
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    ros_node.node.create_subscription(PoseStamped, "stride", poses.append, qos)
    ros_node.node.create_subscription(Odometry, "odom", lambda msg: None, qos)
    proc = launch(["bslip-bringup", "--controller",
                   "examples.heading_controller:HeadingController", "--strides", str(STRIDES),
                   "--no-analyzer", "--ros-args", "--params-file", str(CIRCLE),
                   "-p", "bslip_simulator:real_time_factor:=0.0",
                   "-p", "bslip_simulator:publish_rate:=50.0",
                   "-p", "bslip_simulator:markers_rate:=0.0",
                   "-p", "bslip_simulator:wait_for_subscribers:=1"], "bringup", EXAMPLES_ENV)
    assert spin_until(ros_node.executor, lambda: len(poses) >= STRIDES + 1, 90.0), \
        node_output(proc)
    assert proc.wait(timeout=60) == 0, node_output(proc)
    out = proc.stdout_path.read_text() + proc.stderr_path.read_text()
    assert "HeadingController(HeadingFeedback(" in out, out  # ours, not the built-in one
    yaw = np.unwrap([2.0 * math.atan2(p.pose.orientation.z, p.pose.orientation.w)
                     for p in poses])
    assert len(yaw) == STRIDES + 1
    assert abs(math.degrees(yaw[-1] - yaw[0])) < TOLERANCE_DEG, np.degrees(yaw - yaw[0])
    # lockstep over DDS is the offline walk: the same headings as the law through the env
    sys.path.insert(0, str(REPO))
    try:
        from examples.heading_env import run
        from examples.heading_feedback import HeadingFeedback
    finally:
        sys.path.remove(str(REPO))
    env = WalkerEnv(config=CIRCLE, max_steps=2 * STRIDES + 2)
    offline = run(env, STRIDES, HeadingFeedback(env.params))
    assert np.abs((yaw - yaw[0]) - offline.errors).max() < 1e-7


@pytest.mark.ros
def test_client_demo_against_a_live_walker(launch, tmp_path):
    proc = launch(["bslip-bringup", "--ros-args", "--params-file", str(CIRCLE),
                   "-p", "bslip_simulator:real_time_factor:=4.0",
                   "-p", "bslip_simulator:markers_rate:=0.0",
                   "-p", "bslip_analyzer:record:=false",
                   "-p", f"bslip_analyzer:output_dir:={tmp_path / 'bags'}"], "bringup")
    demo = _run([sys.executable, "-m", "examples.client_demo", "--record", "1.0"])
    assert demo.returncode == 0, demo.stdout + demo.stderr + node_output(proc)
    out = demo.stdout
    assert "periodic solution: x_c = [0.933849" in out, out
    assert re.search(r"walking radius measured over \d+ strides: 11\.6\d* m", out), out
    assert "stop_recording: succeeded" in out and str(tmp_path / "bags") in out, out
    assert "set dbeta_deg = 0: succeeded (bslip_simulator: succeeded, bslip_controller: " \
           "succeeded, bslip_analyzer: succeeded)" in out, out
    assert "reset: succeeded" in out and "new periodic solution: radius infinite" in out, out


def test_bad_controller_options_name_the_option(tmp_path):
    (tmp_path / "bad_controller.py").write_text(
        "from bslip_ros.nodes.controller import PlacementController\n\n"
        "class Boom(PlacementController):\n"
        "    def __init__(self):\n"
        "        raise RuntimeError('boom')\n")
    cases = {
        "no_colon": "expected 'module.path:ClassName'",
        "examples.no_such_module:X": "cannot import module 'examples.no_such_module'",
        "examples.heading_feedback:NoSuchClass": "has no attribute 'NoSuchClass'",
        "examples.heading_feedback:heading_response": "is a function, not a class",
        "examples.heading_feedback:HeadingFeedback": "neither a controller",
        "bad_controller:Boom": "Boom() failed: RuntimeError: boom",
    }
    for spec, expected in cases.items():
        proc = _run([str(BIN / "bslip-bringup"), "--controller", spec, "--strides", "1",
                     "--no-analyzer", "--ros-args", "--params-file", str(CIRCLE)],
                    cwd=tmp_path, timeout=60.0)
        assert proc.returncode == 2, (spec, proc.stdout, proc.stderr)
        lines = [x for x in proc.stderr.splitlines() if "error:" in x]
        assert len(lines) == 1 and f"--controller {spec!r}" in lines[0] \
            and expected in lines[0], (spec, proc.stderr)
        assert "Traceback" not in proc.stderr, proc.stderr


@pytest.mark.ros
@pytest.mark.parametrize("source", [
    # a Node subclass runs as it is
    "from bslip_ros.nodes.controller import ControllerNode\n\n"
    "class Mine(ControllerNode):\n"
    "    def __init__(self):\n"
    "        super().__init__()\n"
    "        self.get_logger().info('user controller class Mine is running')\n",
    # any class with placement(leg, state): run by the built-in node as that function
    "from bslip_ros.model import BO, reference_walker\n\n"
    "class Mine:\n"
    "    def __init__(self):\n"
    "        print('user controller class Mine is running', flush=True)\n"
    "        self.walker, self.bo = reference_walker(), BO()\n\n"
    "    def placement(self, leg, state):\n"
    "        p = self.bo(leg, state.t, state.y, self.walker)\n"
    "        return p.direction, p.frame\n",
], ids=["node-subclass", "plain-class"])
def test_user_controller_classes_run_in_place_of_ours(tmp_path, source):
    (tmp_path / "my_controller.py").write_text(source)
    proc = _run([str(BIN / "bslip-bringup"), "--controller", "my_controller:Mine",
                 "--strides", "2", "--no-analyzer", "--ros-args",
                 "--params-file", str(REPO / "config" / "walker.yaml"),
                 "-p", "bslip_simulator:real_time_factor:=0.0"], cwd=tmp_path)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    assert "user controller class Mine is running" in out and "done: max_strides = 2" in out
