"""``WalkerClient``: the bslip nodes' services and parameters as typed Python calls.

In the spirit of nav2_simple_commander's ``BasicNavigator``: one object that owns a small
rclpy node in a **private Context** (it never touches the process's default context, so it
can live next to other rclpy code, in a test or a notebook) and turns each service of the
walker into a method with a timeout and a typed result (:mod:`bslip_ros.client.results`)::

    from bslip_ros.client import WalkerClient

    with WalkerClient() as client:              # namespace="" : /bslip_analyzer, ...
        sol = client.find_periodic_solution()
        print(sol.outcome, sol.x_c, sol.radius)
        client.set_walker_parameters({"dbeta_deg": 1.0})
        client.reset()

Every call waits at most ``timeout`` seconds (wall): for the service to appear
(``Outcome.UNAVAILABLE`` otherwise) and for the answer (``Outcome.TIMEOUT``); a node that
says ``success: false`` gives ``Outcome.FAILED`` with its reason (``BUSY`` for a "busy"
answer). Nothing here raises for a missing or failing node.

Services used (node names as started by ``bslip-bringup``; all under ``namespace``):
``bslip_analyzer/{find_periodic_solution, walking_radius, start_recording, stop_recording}``,
``bslip_simulator/reset`` (std_srvs/Trigger) and every node's
``<node>/{get_parameter_types, get_parameters, set_parameters_atomically}``
(rcl_interfaces). Query calls (solution, radius, parameters) are re-sent once per
``resend`` seconds without an answer; state-changing ones (recording, reset) are sent once.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import rclpy
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters, GetParameterTypes, SetParametersAtomically
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.signals import SignalHandlerOptions
from std_srvs.srv import Trigger

from bslip_ros.client.results import (
    CallResult,
    GetParametersResult,
    Outcome,
    ParameterOutcome,
    ParametersResult,
    PeriodicSolutionResult,
    RecordingResult,
    ResetResult,
    WalkingRadiusResult,
    failure,
    parse_periodic_solution,
    parse_recording,
    parse_reset,
    parse_walking_radius,
    refused,
)
from bslip_ros.nodes.service_qos import service_qos

ANALYZER = "bslip_analyzer"
SIMULATOR = "bslip_simulator"
CONTROLLER = "bslip_controller"
#: the nodes that hold the shared walker parameters (``bslip_ros.nodes.walker_params``)
WALKER_NODES = (SIMULATOR, CONTROLLER, ANALYZER)

#: default wall-time limit of one call (s)
DEFAULT_TIMEOUT = 10.0
#: after a service first reports ready, its server may not have matched our response reader
#: yet (rmw_fastrtps loses an answer sent in that window): wait this long before the first
#: request to it (s)
SERVICE_SETTLE = 0.5
#: a query answered "busy" is asked again after this long (s), until its timeout
BUSY_RETRY = 0.2
#: longest wait for the walker nodes to be discovered by :meth:`WalkerClient.walker_nodes` (s)
DISCOVERY_MAX = 3.0


class WalkerClient:
    """Typed calls to one walker's nodes (see the module docstring).

    ``namespace``: the walkers' ROS namespace ("" = root); ``timeout``: the default wall-time
    limit of each call (s); ``resend``: re-send period of idempotent queries (s);
    ``args``: ROS command-line arguments for the private context (e.g. remappings)."""

    def __init__(self, namespace: str = "", timeout: float = DEFAULT_TIMEOUT,
                 resend: float = 5.0, node_name: str = "bslip_client",
                 args: list[str] | None = None) -> None:
        if not timeout > 0.0:
            raise ValueError(f"timeout = {timeout} is out of range: must be > 0 s")
        self.namespace = "/" + namespace.strip("/") if namespace.strip("/") else ""
        self.timeout = float(timeout)
        self.resend = float(resend)
        self.context = Context()
        rclpy.init(args=args, context=self.context,
                   signal_handler_options=SignalHandlerOptions.NO)
        try:
            self.node = rclpy.create_node(node_name, context=self.context)
            self.executor = SingleThreadedExecutor(context=self.context)
            self.executor.add_node(self.node)
        except Exception:
            rclpy.try_shutdown(context=self.context)
            raise
        self._clients: dict[str, Any] = {}
        self._ready_since: dict[str, float] = {}
        self._walker_nodes: list[str] = []

    # --- lifetime -----------------------------------------------------------------------
    def close(self) -> None:
        """Destroy the node and shut the private context down (idempotent)."""
        if self.context.ok():
            self.executor.shutdown()
            self.node.destroy_node()
            rclpy.try_shutdown(context=self.context)

    def __enter__(self) -> WalkerClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- plumbing -----------------------------------------------------------------------
    def service_name(self, node: str, service: str) -> str:
        """Absolute name of ``node``'s ``service`` in this client's namespace."""
        return f"{self.namespace}/{node}/{service}"

    def spin_until(self, predicate: Callable[[], object], timeout: float) -> bool:
        """Spin the private executor until ``predicate()`` holds or ``timeout`` s pass."""
        deadline = time.monotonic() + timeout
        while not predicate():
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                return bool(predicate())
            self.executor.spin_once(timeout_sec=min(0.05, remaining))
        return True

    def node_names(self) -> list[str]:
        """Names of the nodes currently seen in this client's namespace."""
        ns = self.namespace or "/"
        return sorted(n for n, s in self.node.get_node_names_and_namespaces() if s == ns)

    def wait_until_ready(self, nodes: Iterable[str] = WALKER_NODES,
                         timeout: float | None = None) -> CallResult:
        """Wait until every node of ``nodes`` serves its parameters (so it is up and
        discovered); UNAVAILABLE with the missing ones after ``timeout`` s."""
        limit = self.timeout if timeout is None else float(timeout)
        t0 = time.monotonic()
        clients = {}
        for node in nodes:
            name = self.service_name(node, "get_parameters")
            if name not in self._clients:
                self._clients[name] = self.node.create_client(GetParameters, name,
                                                                 qos_profile=service_qos())
            clients[node] = self._clients[name]
        self.spin_until(lambda: all(c.service_is_ready() for c in clients.values()), limit)
        missing = [n for n, c in clients.items() if not c.service_is_ready()]
        dt = time.monotonic() - t0
        if missing:
            return CallResult(Outcome.UNAVAILABLE, f"not running after {limit:g} s in namespace "
                              f"{self.namespace or '/'!r}: {', '.join(missing)}", dt)
        return CallResult(Outcome.SUCCEEDED, "", dt)

    def walker_nodes(self, timeout: float = 3.0) -> list[str]:
        """The walker nodes (simulator, controller, analyzer) running in the namespace, once
        the set has not changed for :data:`SERVICE_SETTLE` s (discovery of several nodes is
        not instantaneous; at most ``timeout`` s); at once if it is the set that settled on
        an earlier call."""
        deadline = time.monotonic() + timeout
        seen: list[str] = []
        since = time.monotonic()
        while True:
            now = [n for n in WALKER_NODES if n in self.node_names()]
            if now and now == self._walker_nodes:  # the set settled on an earlier call
                return now
            if now != seen:
                seen, since = now, time.monotonic()
            if seen and time.monotonic() - since >= SERVICE_SETTLE:
                self._walker_nodes = seen
                return seen
            if time.monotonic() >= deadline:
                return seen
            self.executor.spin_once(timeout_sec=0.05)

    def call(self, srv_type: type, name: str, request: Any, timeout: float | None = None,
             idempotent: bool = False) -> tuple[Outcome, Any, str, float]:
        """Call service ``name``; returns (outcome, response or None, reason, seconds).

        Outcome is SUCCEEDED when an answer arrived (whatever it says), UNAVAILABLE when the
        service did not appear, TIMEOUT when no answer came within ``timeout`` s."""
        limit = self.timeout if timeout is None else float(timeout)
        t0 = time.monotonic()
        deadline = t0 + limit
        client = self._clients.get(name)
        if client is None:
            client = self._clients[name] = self.node.create_client(srv_type, name,
                                                                   qos_profile=service_qos())
        if not self.spin_until(client.service_is_ready, limit):
            self._ready_since.pop(name, None)
            return (Outcome.UNAVAILABLE, None, f"service {name} not available within "
                    f"{limit:g} s (is the node running in namespace "
                    f"{self.namespace or '/'!r}?)", time.monotonic() - t0)
        ready = self._ready_since.setdefault(name, time.monotonic())
        settle_end = min(ready + SERVICE_SETTLE, deadline)
        self.spin_until(lambda: time.monotonic() >= settle_end, limit)
        while True:
            future = client.call_async(request)
            remaining = max(deadline - time.monotonic(), 0.0)
            wait = min(self.resend, remaining) if idempotent else remaining
            if self.spin_until(future.done, wait):
                return Outcome.SUCCEEDED, future.result(), "", time.monotonic() - t0
            client.remove_pending_request(future)
            if not idempotent or time.monotonic() >= deadline:
                return (Outcome.TIMEOUT, None, f"service {name}: no answer within {limit:g} s",
                        time.monotonic() - t0)

    def _trigger(self, cls: type[CallResult], node: str, service: str,
                 parse: Callable[[str, float], CallResult], timeout: float | None,
                 idempotent: bool) -> Any:
        """Call a Trigger service and parse its answer. A query (``idempotent``) answered
        "busy" is asked again every :data:`BUSY_RETRY` s until the timeout."""
        name = self.service_name(node, service)
        limit = self.timeout if timeout is None else float(timeout)
        t0 = time.monotonic()
        while True:
            remaining = max(limit - (time.monotonic() - t0), 0.1)
            outcome, response, reason, _ = self.call(Trigger, name, Trigger.Request(),
                                                     remaining, idempotent)
            dt = time.monotonic() - t0
            if response is None:
                return failure(cls, outcome, reason, dt)
            if response.success:
                break
            answer = refused(cls, response.message, dt)
            if not (idempotent and answer.outcome is Outcome.BUSY
                    and dt + BUSY_RETRY < limit):
                return answer
            self.spin_until(lambda: False, BUSY_RETRY)
        try:
            return parse(response.message, dt)
        except (ValueError, KeyError, TypeError) as exc:
            return failure(cls, Outcome.INVALID, f"{name}: unreadable answer "
                           f"({type(exc).__name__}: {exc}): {response.message[:200]!r}", dt)

    # --- analyzer -----------------------------------------------------------------------
    def find_periodic_solution(self, timeout: float | None = None) -> PeriodicSolutionResult:
        """The analyzer's periodic solution for its configured walker."""
        return self._trigger(PeriodicSolutionResult, ANALYZER, "find_periodic_solution",
                             parse_periodic_solution, timeout, idempotent=True)

    def walking_radius(self, timeout: float | None = None) -> WalkingRadiusResult:
        """The radius measured by the analyzer over its last ``radius_window`` strides."""
        return self._trigger(WalkingRadiusResult, ANALYZER, "walking_radius",
                             parse_walking_radius, timeout, idempotent=True)

    def start_recording(self, timeout: float | None = None) -> RecordingResult:
        """Open a new bag in the analyzer (FAILED if it is already recording)."""
        return self._trigger(RecordingResult, ANALYZER, "start_recording", parse_recording,
                             timeout, idempotent=False)

    def stop_recording(self, timeout: float | None = None) -> RecordingResult:
        """Close the analyzer's bag; the result holds its path and message counts."""
        return self._trigger(RecordingResult, ANALYZER, "stop_recording", parse_recording,
                             timeout, idempotent=False)

    # --- simulator ----------------------------------------------------------------------
    def reset(self, timeout: float | None = None) -> ResetResult:
        """Restart the simulator's walker from its start state."""
        return self._trigger(ResetResult, SIMULATOR, "reset", parse_reset, timeout,
                             idempotent=False)

    # --- parameters ---------------------------------------------------------------------
    def get_parameters(self, node: str, names: Iterable[str],
                       timeout: float | None = None) -> GetParametersResult:
        """Current values of ``names`` on ``node`` (e.g. ``"bslip_simulator"``); an
        undeclared name gives FAILED."""
        names = list(names)
        name = self.service_name(node, "get_parameters")
        outcome, response, reason, dt = self.call(GetParameters, name,
                                                  GetParameters.Request(names=names),
                                                  timeout, idempotent=True)
        if response is None:
            return failure(GetParametersResult, outcome, reason, dt)
        values = {n: parameter_value_to_python(v) for n, v in zip(names, response.values,
                                                                  strict=False)}
        missing = [n for n, v in zip(names, response.values, strict=False)
                   if v.type == ParameterType.PARAMETER_NOT_SET]
        if missing or len(response.values) != len(names):
            return failure(GetParametersResult, Outcome.FAILED,
                           f"{node}: parameters not declared: {', '.join(missing) or names}",
                           dt)
        return GetParametersResult(outcome=Outcome.SUCCEEDED, seconds=dt, values=values)

    def set_parameters(self, node: str, values: Mapping[str, Any],
                       timeout: float | None = None) -> ParametersResult:
        """Set ``values`` on one ``node`` atomically (all accepted or none).

        Values are converted to each parameter's declared type where that is lossless
        (an int for a double parameter, a list of ints for a double array), so
        ``{"dbeta_deg": 2}`` works; anything else is sent as is and the node decides."""
        limit = self.timeout if timeout is None else float(timeout)
        t0 = time.monotonic()
        names = list(values)
        types_name = self.service_name(node, "get_parameter_types")
        outcome, types, reason, _ = self.call(GetParameterTypes, types_name,
                                              GetParameterTypes.Request(names=names),
                                              limit, idempotent=True)
        if types is None:
            return self._node_failure(node, outcome, reason, t0)
        declared = dict(zip(names, types.types, strict=False))
        msgs = [_parameter_msg(n, values[n], declared.get(n)) for n in names]
        set_name = self.service_name(node, "set_parameters_atomically")
        remaining = max(limit - (time.monotonic() - t0), 0.1)
        outcome, response, reason, _ = self.call(
            SetParametersAtomically, set_name, SetParametersAtomically.Request(parameters=msgs),
            remaining, idempotent=True)
        if response is None:
            return self._node_failure(node, outcome, reason, t0)
        res = response.result
        accepted = bool(res.successful)
        per_param = tuple(ParameterOutcome(node, n, accepted, "" if accepted else res.reason)
                          for n in names)
        return ParametersResult(
            outcome=Outcome.SUCCEEDED if accepted else Outcome.FAILED,
            reason="" if accepted else f"{node} refused {', '.join(names)}: {res.reason}",
            seconds=time.monotonic() - t0,
            per_node={node: Outcome.SUCCEEDED if accepted else Outcome.FAILED},
            parameters=per_param)

    def set_walker_parameters(self, values: Mapping[str, Any],
                              nodes: Iterable[str] | None = None,
                              timeout: float | None = None) -> ParametersResult:
        """Set shared walker parameters (``dbeta_deg``, ``dk``, ``policy``, ...; see
        :mod:`bslip_ros.nodes.walker_params`) on every walker node.

        ``nodes`` default: those of simulator, controller and analyzer that are running now
        (UNAVAILABLE if none is). Each node is updated atomically; the result is SUCCEEDED
        iff every node accepted, and lists each node's outcome."""
        t0 = time.monotonic()
        if nodes is None:
            limit = self.timeout if timeout is None else float(timeout)
            targets = self.walker_nodes(min(limit, DISCOVERY_MAX))
            if not targets:
                return failure(ParametersResult, Outcome.UNAVAILABLE,
                               f"no walker node ({', '.join(WALKER_NODES)}) in namespace "
                               f"{self.namespace or '/'!r}", time.monotonic() - t0)
        else:
            targets = list(nodes)
        results = [self.set_parameters(n, values, timeout) for n in targets]
        per_node = {n: r.outcome for n, r in zip(targets, results, strict=True)}
        bad = [r.reason for r in results if not r.ok]
        worst = next((r.outcome for r in results if not r.ok), Outcome.SUCCEEDED)
        return ParametersResult(outcome=worst, reason="; ".join(bad),
                                seconds=time.monotonic() - t0, per_node=per_node,
                                parameters=tuple(p for r in results for p in r.parameters))

    def _node_failure(self, node: str, outcome: Outcome, reason: str,
                      t0: float) -> ParametersResult:
        return ParametersResult(outcome=outcome, reason=reason, seconds=time.monotonic() - t0,
                                per_node={node: outcome})


def _parameter_msg(name: str, value: Any, declared: int | None) -> ParameterMsg:
    """``value`` as a Parameter message, converted to the ``declared`` type if lossless."""
    if declared == ParameterType.PARAMETER_DOUBLE and isinstance(value, int) \
            and not isinstance(value, bool):
        value = float(value)
    elif declared == ParameterType.PARAMETER_DOUBLE_ARRAY and isinstance(value, (list, tuple)):
        value = [float(v) for v in value]
    return Parameter(name, value=value).to_parameter_msg()
