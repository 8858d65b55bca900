"""Leg-placement controller node: the template for your own walker controller.

**To write your own controller, copy this file and change** :meth:`ControllerNode.leg_direction`.
Everything else (parameters, topics, stamps) can stay as it is.

What it does: for every ``odom`` message (CoM state, frame ``world``) it publishes, for both
legs, the unit leg direction (CoM -> foot, frame ``world``) the leg should have if it touched
down now, on ``leg1/command`` and ``leg2/command`` (geometry_msgs/Vector3Stamped). Each
command carries **the stamp of the odometry it answers**: the simulator in ``lockstep`` mode
matches the command to its touchdown instant by that stamp, so copy it unchanged.

The built-in rule is the core's policy object, so the node reproduces the offline stride map
exactly:

- ``policy: bo`` (body-oriented): ``BO()``; leg i at elevation alpha_i below the horizontal
  and azimuth beta_i relative to the heading of the CoM velocity;
- ``policy: wo`` (world-oriented): ``WO(psi0)``; azimuth beta_i relative to the fixed world
  heading ``psi0_deg``.

Parameters: the shared walker parameters of :mod:`bslip_ros.nodes.walker_params` (config,
beta0, the differences or per-leg alpha/beta overrides, policy, psi0_deg; same file as the
simulator). Updates are validated (refused with a reason) and take effect at once.

Run: ``bslip-controller --ros-args --params-file config/walker.yaml`` (or
``ros2 run bslip_ros controller ...``) next to ``bslip-simulator`` with
``leg_placement: external``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from bslip_ros.nodes import messages as m
from bslip_ros.nodes.parameters import declare_node_parameters
from bslip_ros.nodes.runner import run_nodes
from bslip_ros.nodes.walker_params import policy_from_values, walker_from_values, walker_values


class ControllerNode(Node):
    """Answers every ``odom`` with a leg command per leg (see module docstring)."""

    def __init__(self, node_name: str = "bslip_controller", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        values = declare_node_parameters(self, "bslip_controller")  # NodeParameterError
        self.walker_params = walker_from_values(values)
        self.policy = policy_from_values(values)
        self.add_post_set_parameters_callback(self._after_set)

        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.pub_command = {leg: self.create_publisher(Vector3Stamped, f"leg{leg}/command", qos)
                            for leg in (1, 2)}
        self.create_subscription(Odometry, "odom", self._on_odom, qos)
        self.get_logger().info(f"controller ready: policy {self.policy!r}")

    # --- change this for your own controller ---------------------------------------------
    def leg_direction(self, leg: int, r: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """Unit leg direction (CoM -> foot, world, u_z < 0) for ``leg`` (1 = left,
        2 = right) touching down at CoM position ``r`` (m), velocity ``v`` (m/s), time ``t``
        (s, the odometry stamp). Here: the core's BO / WO policy with this walker's
        alpha_i, beta_i."""
        return self.policy(leg, r, v, t, self.walker_params)

    # --- plumbing -------------------------------------------------------------------------
    def _on_odom(self, msg: Odometry) -> None:
        y = m.state_of_odometry(msg)
        if not np.all(np.isfinite(y)):
            self.get_logger().warning("odom with a non-finite state ignored",
                                      throttle_duration_sec=5.0)
            return
        t = m.seconds_of(msg.header.stamp)
        for leg in (1, 2):
            u = np.asarray(self.leg_direction(leg, y[:3], y[3:], t), dtype=float)
            norm = float(np.linalg.norm(u))
            if not (math.isfinite(norm) and norm > 0.0):
                continue  # never publish garbage
            # unchanged: the simulator normalises, exactly as the core does offline
            command = Vector3Stamped(header=msg.header, vector=m.vector3(u))
            self.pub_command[leg].publish(command)

    def _after_set(self, params: list[Parameter]) -> None:
        values = walker_values(self)
        self.walker_params = walker_from_values(values)
        self.policy = policy_from_values(values)


def main(args: list[str] | None = None) -> int:
    """``bslip-controller`` / ``ros2 run bslip_ros controller``."""
    return run_nodes([ControllerNode], "bslip-controller", args,
                     description=__doc__.split("\n\n")[0])


if __name__ == "__main__":
    import sys

    sys.exit(main())
