"""Heartbeat node: publishes ``std_msgs/Header`` on ``heartbeat`` at a fixed rate.

The smallest real node of the package. It proves that the package's executables start, take
``--ros-args`` and talk over DDS (test/test_ros_smoke.py), and it shows the pattern every node
here follows: parameters from the spec (``rate``, ``frame_id``: :mod:`bslip_ros.parameters.nodes`),
validated at start-up and at run time by one callback, the process run by
:func:`bslip_ros.nodes.runner.run_nodes`.

Each message carries the node clock's time in ``header.stamp``.
"""

from __future__ import annotations

import sys

from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Header

from bslip_ros.nodes.parameters import declare_node_parameters
from bslip_ros.nodes.runner import run_nodes


class HeartbeatNode(Node):
    """Publishes ``std_msgs/Header`` on ``heartbeat`` every ``1 / rate`` seconds."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("bslip_heartbeat", **kwargs)
        self.values = declare_node_parameters(self, "bslip_heartbeat")
        self.count = 0
        self.publisher = self.create_publisher(Header, "heartbeat", 10)
        self.timer = self.create_timer(1.0 / float(self.values["rate"]), self._tick)
        self.add_post_set_parameters_callback(self._after_set)

    def _tick(self) -> None:
        msg = Header()
        msg.stamp = self.get_clock().now().to_msg()
        msg.frame_id = str(self.values["frame_id"])
        self.publisher.publish(msg)
        self.count += 1

    def _after_set(self, params: list[Parameter]) -> None:
        """Take the accepted values; a new ``rate`` restarts the timer."""
        for param in params:
            if param.name in self.values:
                self.values[param.name] = param.value
            if param.name == "rate":
                self.timer.cancel()
                self.destroy_timer(self.timer)
                self.timer = self.create_timer(1.0 / float(param.value), self._tick)


def main(args: list[str] | None = None) -> int:
    """Run the heartbeat node until SIGINT / SIGTERM / external shutdown; returns exit status
    (0 after a signal, 2 with one line on stderr for a bad command line or parameter)."""
    return run_nodes([HeartbeatNode], "bslip-heartbeat", args,
                     description=__doc__.split("\n\n")[0])


if __name__ == "__main__":
    sys.exit(main())
