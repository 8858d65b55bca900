"""Leg-placement controller node: the template for your own walker controller.

**To write your own controller, copy this file and change** :meth:`ControllerNode.leg_direction`.
Everything else (parameters, topics, stamps) can stay as it is.

What it does: for every ``odom`` message (CoM state, frame ``world``) it publishes, for both
legs, the placement the leg would get if its swing started now: a unit leg direction (CoM ->
foot) on ``leg1/command`` (leg 1 = the right leg) and ``leg2/command``
(geometry_msgs/Vector3Stamped) with ``frame_id`` ``world`` or ``heading`` (relative to the CoM
velocity at touchdown). Each command carries **the stamp of the odometry it answers**: the
simulator in ``lockstep`` mode matches the command to the swing start by that stamp, so copy
it unchanged.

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
from std_msgs.msg import Header

from bslip_ros.model import Frame, Placement
from bslip_ros.nodes import messages as m
from bslip_ros.nodes.runner import run_nodes
from bslip_ros.nodes.walker_params import (
    add_walker_validation,
    policy_from_values,
    walker_from_parameters,
    walker_from_values,
    walker_values,
)


class ControllerNode(Node):
    """Answers every ``odom`` with a leg command per leg (see module docstring)."""

    def __init__(self, node_name: str = "bslip_controller", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.walker_params = walker_from_parameters(self)  # NodeParameterError if invalid
        self.policy = policy_from_values(walker_values(self))
        add_walker_validation(self)
        self.add_post_set_parameters_callback(self._after_set)

        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.pub_command = {leg: self.create_publisher(Vector3Stamped, f"leg{leg}/command", qos)
                            for leg in (1, 2)}
        self.create_subscription(Odometry, "odom", self._on_odom, qos)
        self.get_logger().info(f"controller ready: policy {self.policy!r}")

    # --- change this for your own controller ---------------------------------------------
    def leg_direction(self, leg: int, r: np.ndarray, v: np.ndarray, t: float) -> Placement:
        """Placement (unit direction CoM -> foot, u_z < 0, frame world or heading) for
        ``leg`` (1 = right, 2 = left) whose swing starts at CoM position ``r`` (m), velocity
        ``v`` (m/s), time ``t`` (s, the odometry stamp). Here: the core's BO / WO policy
        with this walker's alpha_i, beta_i."""
        return self.policy(leg, t, np.concatenate([r, v]), self.walker_params)

    # --- plumbing -------------------------------------------------------------------------
    def _on_odom(self, msg: Odometry) -> None:
        y = m.state_of_odometry(msg)
        if not np.all(np.isfinite(y)):
            self.get_logger().warning("odom with a non-finite state ignored",
                                      throttle_duration_sec=5.0)
            return
        t = m.seconds_of(msg.header.stamp)
        for leg in (1, 2):
            placement = self.leg_direction(leg, y[:3], y[3:], t)
            u = np.asarray(placement.direction, dtype=float)
            norm = float(np.linalg.norm(u))
            if not (math.isfinite(norm) and norm > 0.0):
                continue  # never publish garbage
            # unchanged: the simulator normalises, exactly as the core does offline
            header = Header(stamp=msg.header.stamp, frame_id=(
                Frame.HEADING.value if placement.frame is Frame.HEADING
                else msg.header.frame_id))
            command = Vector3Stamped(header=header, vector=m.vector3(u))
            self.pub_command[leg].publish(command)

    def _after_set(self, params: list[Parameter]) -> None:
        values = walker_values(self)
        self.walker_params = walker_from_values(values)
        self.policy = policy_from_values(values)


def main(args: list[str] | None = None) -> int:
    """``bslip-controller`` / ``ros2 run bslip_ros controller``."""
    return run_nodes([ControllerNode], "bslip-controller", args)


if __name__ == "__main__":
    import sys

    sys.exit(main())
