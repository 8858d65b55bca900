"""Leg-placement controller node: the template for your own walker controller.

**Your controller is one method**: subclass :class:`PlacementController` and write
``placement(leg, state) -> (direction, frame)``; everything else (parameters, topics, stamps,
QoS) is this node's. Run it with ``bslip-bringup --controller my_pkg.my_module:MyController``
or ``ControllerNode(controller=MyController())`` (a plain function of ``(leg, state)`` works
too).

The placement contract (docs/placement.md): when leg N takes off, the simulator publishes a
swing request on ``leg{N}/swing`` (nav_msgs/Odometry: the CoM state at takeoff, stamped at that
model time). This node calls ``placement(N, state)`` and answers on ``leg{N}/placement``
(geometry_msgs/Vector3Stamped) with **the request's stamp** (the simulator matches answers to
requests by it, in lockstep exactly) and ``header.frame_id`` = the frame of the direction:

- ``world``: the unit leg direction CoM -> foot in the world frame (WO-like);
- ``heading``: the same in the frame whose x axis is the horizontal CoM velocity *at
  touchdown*, y left, z up (BO-like: the simulator rotates it at touchdown).

The leg touches down when its foot point r + l0 u reaches the ground, so any direction
pointing down (u_z < 0) from high enough is a physical step; one that cannot touch down is
refused by the simulator with the reason (log, diagnostics) and the walk goes on.

The built-in controller (:class:`PolicyController`) is the kernel's policy, so a lockstep run
is the offline stride map exactly: ``policy: bo`` answers in the ``heading`` frame with the
leg's alpha_i, beta_i; ``policy: wo`` in the ``world`` frame relative to ``psi0_deg``.

Parameters: the shared walker parameters (:mod:`bslip_ros.nodes.walker_params`: config,
beta0, the differences or per-leg overrides, policy, psi0_deg; the simulator's file) and
``qos_depth``. Updates are validated (refused with a reason) and take effect at once. Every
topic is reliable KEEP_LAST ``qos_depth`` and TRANSIENT_LOCAL
(:func:`bslip_ros.nodes.topic_qos.contract_qos`): a controller (re)started while the
simulator holds gets the open request, and a recorder that matches late still gets the
placements already sent (the last ``qos_depth`` per leg).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter

from bslip_ros import interfaces as io
from bslip_ros.model import WalkerParams
from bslip_ros.nodes import messages as m
from bslip_ros.nodes.parameters import Value, declare_node_parameters
from bslip_ros.nodes.runner import run_nodes
from bslip_ros.nodes.topic_qos import contract_qos
from bslip_ros.nodes.walker_params import policy_from_values, walker_from_values, walker_values
from bslip_ros.session import SwingRequest, frame_name

#: what a controller returns: a direction (3 numbers) and its frame ("world" | "heading")
PlacementAnswer = tuple[Sequence[float], str]


class PlacementController:
    """Base class of a controller: override :meth:`placement`.

    ``params`` holds the walker (:class:`bslip_ros.model.WalkerParams`: k, l0, alpha, beta of
    both legs, SI / rad) from the node's parameters; :meth:`configure` is called with it at
    start-up and after every accepted parameter update."""

    params: WalkerParams | None = None

    def configure(self, params: WalkerParams, values: Mapping[str, Value]) -> None:
        """New walker parameters ``params`` (and the flat parameter ``values``)."""
        self.params = params

    def placement(self, leg: int, state: SwingRequest) -> PlacementAnswer:
        """Where should ``leg`` (1 = right, 2 = left) land? ``state`` is the swing request:
        ``state.t`` (s, the request's stamp), ``state.position`` (m), ``state.velocity`` (m/s,
        world), ``state.heading`` (rad). Return ``(direction, frame)``: a unit vector CoM ->
        foot (u_z < 0) in ``"world"`` or ``"heading"`` (x along the horizontal velocity at
        touchdown, y left, z up)."""
        raise NotImplementedError


class PolicyController(PlacementController):
    """The built-in controller: the kernel's BO (``heading`` frame) or WO (``world``) policy,
    chosen by the ``policy`` and ``psi0_deg`` parameters."""

    def __init__(self) -> None:
        self.policy = None

    def configure(self, params: WalkerParams, values: Mapping[str, Value]) -> None:
        self.params = params
        self.policy = policy_from_values(values)

    def placement(self, leg: int, state: SwingRequest) -> PlacementAnswer:
        placement = self.policy(leg, state.t, state.y.copy(), self.params)
        return np.asarray(placement.direction, dtype=float), frame_name(placement.frame)

    def __repr__(self) -> str:
        return f"PolicyController({self.policy!r})"


class _FunctionController(PlacementController):
    """A plain function ``placement(leg, state) -> (direction, frame)`` as a controller."""

    def __init__(self, function: Callable[[int, SwingRequest], PlacementAnswer]) -> None:
        self.function = function

    def placement(self, leg: int, state: SwingRequest) -> PlacementAnswer:
        return self.function(leg, state)

    def __repr__(self) -> str:
        return f"function {getattr(self.function, '__qualname__', self.function)!r}"


class ControllerNode(Node):
    """Answers every swing request with its controller's placement (module docstring)."""

    def __init__(self, node_name: str = "bslip_controller",
                 controller: PlacementController | Callable | None = None,
                 **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        if controller is None:
            controller = PolicyController()
        elif not isinstance(controller, PlacementController):
            controller = _FunctionController(controller)
        self.controller = controller
        values = declare_node_parameters(self, "bslip_controller")  # NodeParameterError
        self.walker_params = walker_from_values(values)
        self.cfg = values
        self.controller.configure(self.walker_params, values)
        self.add_post_set_parameters_callback(self._after_set)
        #: swing requests received and answers published, per leg
        self.requests = {1: 0, 2: 0}
        self.answers = {1: 0, 2: 0}

        # requests and answers alike: reliable, KEEP_LAST qos_depth, TRANSIENT_LOCAL
        qos = contract_qos(int(self.cfg["qos_depth"]))
        self.pub_placement = {leg: self.create_publisher(Vector3Stamped,
                                                         io.placement_topic(leg), qos)
                              for leg in io.LEGS}
        for leg in io.LEGS:
            self.create_subscription(Odometry, io.swing_topic(leg),
                                     lambda msg, leg=leg: self._on_request(leg, msg), qos)
        self.get_logger().info(f"controller ready: {self.controller!r}")

    def _on_request(self, leg: int, msg: Odometry) -> None:
        self.requests[leg] += 1
        y = m.state_of_odometry(msg)
        if not np.all(np.isfinite(y)):
            self.get_logger().warning(f"swing request of leg {leg} with a non-finite state "
                                      "ignored", throttle_duration_sec=5.0)
            return
        state = SwingRequest(leg, m.seconds_of(msg.header.stamp), y)
        try:
            direction, frame = self.controller.placement(leg, state)
            u = [float(c) for c in direction]
        except Exception as exc:  # noqa: BLE001 - a user's controller must not kill the node
            self.get_logger().error(f"controller failed for leg {leg} at t = {state.t:.4f} s: "
                                    f"{type(exc).__name__}: {exc}; no placement sent")
            return
        if len(u) != 3 or not all(math.isfinite(c) for c in u):
            self.get_logger().warning(f"controller placement for leg {leg} is not 3 finite "
                                      f"numbers ({u}): sent as NaN, the simulator refuses it",
                                      throttle_duration_sec=5.0)
            u = u if len(u) == 3 else [math.nan] * 3
        answer = Vector3Stamped(header=msg.header, vector=m.vector3(u))
        answer.header.frame_id = frame_name(frame)
        self.pub_placement[leg].publish(answer)
        self.answers[leg] += 1

    def _after_set(self, params: list[Parameter]) -> None:
        values = walker_values(self)
        self.walker_params = walker_from_values(values)
        self.controller.configure(self.walker_params, values)


def main(args: list[str] | None = None) -> int:
    """``bslip-controller`` / ``ros2 run bslip_ros controller``."""
    return run_nodes([ControllerNode], "bslip-controller", args,
                     description=__doc__.split("\n\n")[0])


if __name__ == "__main__":
    import sys

    sys.exit(main())
