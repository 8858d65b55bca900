"""Leg-placement controller node: the template for your own walker controller.

**Your controller is one method**: subclass :class:`PlacementController` and write
``placement(leg, state) -> (direction, frame)``; everything else (parameters, topics, stamps,
QoS) is this node's. Run it in its own process with
``bslip-controller --controller my_pkg.my_module:MyController``, in one process with the
simulator with ``bslip-bringup --controller my_pkg.my_module:MyController``, or build
``ControllerNode(controller=MyController())`` (a plain function of ``(leg, state)`` works
too). The controller gets its node as :attr:`PlacementController.node` before its first
``configure``: its logger (:attr:`PlacementController.logger`), parameters
(``self.node.declare_parameter``) and publishers for the controller's own debug topics
(``self.node.create_publisher``).

A controller that raises ends the walk: the node logs the traceback, sets ``failed`` with
the exception's last traceback line (where and what) as the reason, and the process exits
with status 3 (:func:`bslip_ros.nodes.runner.walk_status`); no placement is sent for that
request.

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

import contextlib
import math
import sys
import traceback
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
from bslip_ros.nodes.topic_qos import contract_qos, overridable
from bslip_ros.nodes.walker_params import policy_from_values, walker_from_values, walker_values
from bslip_ros.nodes.who_walked import CONTROLLER_INFO_TOPIC, InfoPublisher, controller_info
from bslip_ros.session import SwingRequest, frame_name

#: what a controller returns: a direction (3 numbers) and its frame ("world" | "heading")
PlacementAnswer = tuple[Sequence[float], str]


class PlacementController:
    """Base class of a controller: override :meth:`placement`.

    ``params`` holds the walker (:class:`bslip_ros.model.WalkerParams`: k, l0, alpha, beta of
    both legs, SI / rad) from the node's parameters; :meth:`configure` is called with it at
    start-up and after every accepted parameter update."""

    params: WalkerParams | None = None
    #: the node running this controller (set before the first :meth:`configure`)
    node: Node | None = None

    @property
    def logger(self):
        """The node's logger (``self.logger.info(...)``); None before the node is set."""
        return None if self.node is None else self.node.get_logger()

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
                 source: str | None = None, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        #: who places (bslip/controller_info, latched): for the recorder's provenance
        self._info = InfoPublisher(self, CONTROLLER_INFO_TOPIC)
        if controller is None:
            controller = PolicyController()
        elif not isinstance(controller, PlacementController):
            controller = _FunctionController(controller)
        self.controller = controller
        #: what runs the placements: "module:Class" (set by the loader) or the class name
        self.source = source or _describe(controller)
        #: set when the controller raised: the walk ends (runner: exit status 3)
        self.finished = False
        self.failed = False
        self.reason = ""
        for holder in (controller, getattr(getattr(controller, "function", None), "__self__",
                                           None)):
            with contextlib.suppress(AttributeError):  # e.g. __slots__: it gets no node
                if holder is not None:
                    holder.node = self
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
        # (a fresh profile per publisher: an override changes the profile it is given)
        self.pub_placement = {leg: self.create_publisher(
            Vector3Stamped, io.placement_topic(leg), contract_qos(int(self.cfg["qos_depth"])),
            qos_overriding_options=overridable()) for leg in io.LEGS}
        for leg in io.LEGS:
            self.create_subscription(Odometry, io.swing_topic(leg),
                                     lambda msg, leg=leg: self._on_request(leg, msg), qos)
        self._info.publish(controller_info(self, self.source))
        self.get_logger().info(f"controller ready: {self.source}: {self.controller!r}")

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
        except Exception as exc:  # noqa: BLE001 - a user's controller ends the walk, cleanly
            self._controller_raised(leg, state, exc)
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

    def _controller_raised(self, leg: int, state: SwingRequest, exc: Exception) -> None:
        """The controller raised: log the traceback, end the walk with its last line."""
        text = "".join(traceback.format_exception(exc))
        self.reason = (f"controller {self.source} raised for the leg-{leg} swing request "
                       f"stamped {state.t:.4f} s: {last_traceback_line(exc)}")
        self.get_logger().error(f"{self.reason}; the walk ends\n{text}")
        self.failed = self.finished = True

    def _after_set(self, params: list[Parameter]) -> None:
        if not hasattr(self, "_info"):  # still building (a publisher's qos_overrides declared)
            return
        values = walker_values(self)
        self.walker_params = walker_from_values(values)
        self.controller.configure(self.walker_params, values)
        self._info.publish(controller_info(self, self.source))


def last_traceback_line(exc: BaseException) -> str:
    """``"ZeroDivisionError: division by zero (my_controller.py:12 in placement)"``: the
    exception and the innermost frame it was raised in."""
    what = traceback.format_exception_only(exc)[-1].strip()
    frames = traceback.extract_tb(exc.__traceback__)
    if not frames:
        return what
    last = frames[-1]
    return f"{what} ({last.filename}:{last.lineno} in {last.name})"


def _describe(controller: object) -> str:
    inner = getattr(controller, "function", None)
    target = getattr(inner, "__self__", None) or inner or controller
    cls = target if isinstance(target, type) else type(target)
    if isinstance(controller, PolicyController):
        return "built-in PolicyController"
    return f"{cls.__module__}:{cls.__qualname__}"


def main(args: list[str] | None = None) -> int:
    """``bslip-controller [--controller MODULE:CLASS]`` / ``ros2 run bslip_ros controller``."""
    from rclpy.utilities import remove_ros_args

    from bslip_ros.nodes.controller_loader import ControllerLoadError, controller_factory
    from bslip_ros.nodes.runner import preflight
    from bslip_ros.parameters.entry import controller_parser, options_text

    prog = "bslip-controller"
    argv = list(sys.argv if args is None else args)
    description = __doc__.split("\n\n")[0]
    options = options_text(prog)
    early = preflight(prog, argv, description, options)
    if early is not None:
        return early
    try:
        own = remove_ros_args(args=argv)[1:]
    except RuntimeError as exc:  # unreadable --params-file, ...
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    opts = controller_parser().parse_args(own)  # exits 2 with usage on a bad option
    factory: Callable[[], Node] = ControllerNode
    if opts.controller:
        try:
            factory = controller_factory(opts.controller)
        except ControllerLoadError as exc:
            print(f"{prog}: error: {exc}", file=sys.stderr)
            return 2
    return run_nodes([factory], prog, argv, description=description, options=options)


if __name__ == "__main__":
    import sys

    sys.exit(main())
