"""Heartbeat node: publishes ``std_msgs/Header`` on ``heartbeat`` at a fixed rate.

The smallest real node of the package. It proves that the package's executables start, take
``--ros-args`` and talk over DDS (test/test_ros_smoke.py), and it shows the shutdown pattern
every node here follows.

Parameters:
    rate (double, Hz, 0.1 .. 1000, default 10.0): publishing rate; changeable at run time.
    frame_id (string, default "world"): ``header.frame_id`` of every message.

Each message carries the node clock's time in ``header.stamp``.
"""

from __future__ import annotations

import sys

import rclpy
from rcl_interfaces.msg import (
    FloatingPointRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Header

RATE_MIN_HZ = 0.1
RATE_MAX_HZ = 1000.0


class HeartbeatNode(Node):
    """Publishes ``std_msgs/Header`` on ``heartbeat`` every ``1 / rate`` seconds."""

    def __init__(self) -> None:
        super().__init__("bslip_heartbeat")
        self.declare_parameter(
            "rate",
            10.0,
            ParameterDescriptor(
                description="publishing rate in Hz",
                floating_point_range=[
                    FloatingPointRange(from_value=RATE_MIN_HZ, to_value=RATE_MAX_HZ, step=0.0)
                ],
            ),
        )
        self.declare_parameter(
            "frame_id", "world", ParameterDescriptor(description="header.frame_id")
        )
        self.count = 0
        self.publisher = self.create_publisher(Header, "heartbeat", 10)
        self.timer = self.create_timer(1.0 / self._rate(), self._tick)
        self.add_on_set_parameters_callback(self._on_set_parameters)

    def _rate(self) -> float:
        return float(self.get_parameter("rate").value)

    def _tick(self) -> None:
        msg = Header()
        msg.stamp = self.get_clock().now().to_msg()
        msg.frame_id = str(self.get_parameter("frame_id").value)
        self.publisher.publish(msg)
        self.count += 1

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Accept a new ``rate`` (range enforced by the descriptor) by restarting the timer."""
        for param in params:
            if param.name == "rate":
                self.timer.cancel()
                self.destroy_timer(self.timer)
                self.timer = self.create_timer(1.0 / float(param.value), self._tick)
        return SetParametersResult(successful=True)


def main(args: list[str] | None = None) -> int:
    """Run the heartbeat node until SIGINT / SIGTERM / external shutdown; returns exit status.

    Status 0 after a signal or external shutdown; 2 (one line on stderr) when rclpy rejects the
    command line, the params file or a parameter value.
    """
    argv = sys.argv if args is None else args
    try:
        rclpy.init(args=argv)
    except RuntimeError as exc:  # rclpy's RCLError, e.g. an unreadable --params-file
        print(f"bslip-heartbeat: error: {exc}", file=sys.stderr)
        return 2
    node = None
    try:
        node = HeartbeatNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
        print(f"bslip-heartbeat: error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError:
        # A signal shuts the context down; if that lands while the executor builds its next
        # wait set, rclpy raises RCLError ("context is not valid") instead of
        # ExternalShutdownException. That is a normal shutdown, anything else is not.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
