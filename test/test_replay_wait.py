"""``bslip replay --wait-subscribers N`` counts subscribers of the walker topics only.

A controller or monitor that subscribes to the walker's topics need not subscribe /clock
(it is no use_sim_time node): the replay must start once every replayed topic has N
subscribers, with no /clock subscriber anywhere, and lose nothing. ``--wait-clock-
subscribers M`` still adds /clock to the wait (checked by test_replay.py).
"""

from __future__ import annotations

import pytest
from bag_checks import BIN, write_circle_bag
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_helpers import node_output, spin_until

pytestmark = pytest.mark.ros


def test_wait_subscribers_does_not_wait_for_clock(launch, ros_node, tmp_path):
    bag = tmp_path / "circle"
    write_circle_bag(bag, n=300)
    got: list[Odometry] = []
    ros_node.node.create_subscription(Odometry, "/odom", got.append,
                                      QoSProfile(depth=1000,
                                                 reliability=ReliabilityPolicy.RELIABLE))
    replay = launch([str(BIN / "bslip"), "replay", str(bag), "--topics", "odom",
                     "--wait-subscribers", "1", "--delay", "0", "--rate", "10"], "replay")
    assert spin_until(ros_node.executor, lambda: replay.poll() is not None, 60.0), \
        node_output(replay)
    assert replay.returncode == 0, node_output(replay)
    err = replay.stderr_path.read_text()
    assert "warning" not in err, err  # it did not wait out the 30 s for a /clock subscriber
    assert spin_until(ros_node.executor, lambda: len(got) >= 300, 30.0)
    assert len(got) == 300
