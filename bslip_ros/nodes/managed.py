"""Managed (lifecycle) simulator and recorder: ``managed: true`` (rclpy.lifecycle).

A lab's launch orchestration (configure / activate, as nav2's lifecycle manager does) drives
the nodes through the standard ``lifecycle_msgs`` services (``~/change_state``,
``~/get_state``, ``~/get_available_transitions``, ...; ``~/transition_event``):

===============  ==================================================  =========================
transition       simulator (``bslip_simulator``)                     recorder (``bslip_analyzer``)
===============  ==================================================  =========================
(start-up)       unconfigured: parameters declared, nothing else     the same
configure        builds and checks the walker, solves its start      subscribes to the topics,
                 (the periodic gait), creates topics and services;   its services; no bag yet
                 FAILURE (back to unconfigured) with the reason
                 when the walker has no start
activate         walks (from where it was: stamps continue)          opens a bag and records
deactivate       pauses (nothing published but diagnostics           closes the bag
                 "inactive"; model time stands still)
cleanup          back to unconfigured (topics, services, timers      the same
                 destroyed; the next configure starts afresh)
shutdown         the same as cleanup (then the node ends)            the same
===============  ==================================================  =========================

Unmanaged (the default) stays as it was: the node walks / records from start-up. The class is
chosen before the node exists, from the command line (:func:`managed_requested`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from rclpy.lifecycle import LifecycleNodeMixin, LifecycleState, TransitionCallbackReturn
from rclpy.node import Node

from bslip_ros.nodes.recorder_node import RecorderNode
from bslip_ros.nodes.runner import CONFIG_ERRORS, StartupError
from bslip_ros.nodes.simulator import SimulatorNode
from bslip_ros.parameters.ros_args import RosArgsError, param_value

SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE


def managed_requested(argv: Sequence[str], node: str) -> bool:
    """Whether ``argv`` sets ``managed: true`` for our node ``node`` (params file or -p).

    Read before the start-up check: an unreadable or invalid params file counts as
    unmanaged here, and the check (``run_nodes``) then refuses it with exit status 2."""
    try:
        return param_value(argv, node, "managed", False) is True
    except (RosArgsError, OSError, ValueError):
        return False


class _Entities:
    """The publishers, subscriptions, services, timers and clients a node created since
    :meth:`mark`; :meth:`destroy` removes them (a cleanup)."""

    KINDS = (("publishers", "destroy_publisher"), ("subscriptions", "destroy_subscription"),
             ("services", "destroy_service"), ("timers", "destroy_timer"),
             ("clients", "destroy_client"))

    def __init__(self, node: Node) -> None:
        self._node = node
        self._before: dict[str, set[int]] = {}

    def mark(self) -> None:
        self._before = {kind: {id(e) for e in getattr(self._node, kind)}
                        for kind, _ in self.KINDS}

    def destroy(self) -> None:
        node = self._node
        for kind, destroy in self.KINDS:
            for entity in [e for e in getattr(node, kind) if id(e) not in self._before[kind]]:
                getattr(node, destroy)(entity)


class ManagedSimulatorNode(LifecycleNodeMixin, SimulatorNode):
    """The simulator as a lifecycle node (module docstring)."""

    active = False

    def __init__(self, node_name: str = "bslip_simulator", **kwargs: Any) -> None:
        Node.__init__(self, node_name, **kwargs)
        LifecycleNodeMixin.__init__(self, enable_communication_interface=True)
        self._entities = _Entities(self)
        self._declare()

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._entities.mark()
        try:
            self._setup()
        except CONFIG_ERRORS + (StartupError, ValueError) as exc:
            self.get_logger().error(f"configure failed: {exc}")
            self._teardown()
            return FAILURE
        self.get_logger().info("configured: the walker is built and its start solved; "
                               "activate to walk")
        return SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.walk.reanchor()  # pace from now: the paused wall time is not caught up
        self.active = True
        self.get_logger().info("active: walking")
        self._publish_diagnostics()
        return SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = False
        self.get_logger().info(f"inactive: paused at model time t = {self.walk.last_t:.4f} s")
        self._publish_diagnostics()
        return SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._teardown()
        self.get_logger().info("cleaned up: unconfigured")
        return SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._teardown()
        return SUCCESS

    def _teardown(self) -> None:
        self.active = False
        if self.out is not None:
            self.updates.shutdown()
        callbacks = self._post_set_parameters_callbacks  # (_setup adds it again)
        while self._after_set in callbacks:
            callbacks.remove(self._after_set)
        self._entities.destroy()
        self.walk, self.out = None, None


class ManagedRecorderNode(LifecycleNodeMixin, RecorderNode):
    """The recorder as a lifecycle node (module docstring)."""

    def __init__(self, node_name: str = "bslip_analyzer", **kwargs: Any) -> None:
        Node.__init__(self, node_name, **kwargs)
        LifecycleNodeMixin.__init__(self, enable_communication_interface=True)
        self._entities = _Entities(self)
        self._declare()
        self._configured = False

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._entities.mark()
        try:
            self._setup(record=False)
        except CONFIG_ERRORS + (ValueError,) as exc:
            self.get_logger().error(f"configure failed: {exc}")
            self._entities.destroy()
            return FAILURE
        self._configured = True
        return SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        ok, msg = self.start_recording()
        if not ok:
            self.get_logger().error(f"activate failed: {msg}")
            return FAILURE
        return SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        ok, msg = self.stop_recording()
        if not ok:
            self.get_logger().warning(f"deactivate: {msg}")
        return SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._teardown()
        return SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self.recorder is not None:
            self.stop_recording(log=False)
        self._teardown()
        return SUCCESS

    def _teardown(self) -> None:
        if self._configured:
            self._entities.destroy()
            self.subs, self._takers = [], []
        self._configured = False


def simulator_factory(argv: Sequence[str]) -> type[SimulatorNode]:
    """The simulator class ``argv`` asks for (``managed``)."""
    return ManagedSimulatorNode if managed_requested(argv, "bslip_simulator") else SimulatorNode


def recorder_class(argv: Sequence[str]) -> type[RecorderNode]:
    """The recorder class ``argv`` asks for (``managed``)."""
    return ManagedRecorderNode if managed_requested(argv, "bslip_analyzer") else RecorderNode
