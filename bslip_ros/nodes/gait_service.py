"""Gait-service node: the periodic solution of the configured walker and the walking radius.

Services (std_srvs/Trigger; the answer is JSON in ``message``: a Solution and a
WalkingRadius document of :mod:`bslip_ros.results`, schema in docs/results.md; request queues
KEEP_LAST 1000, :mod:`bslip_ros.nodes.service_qos`)
    ``find_periodic_solution``, ``walking_radius`` under the parameter node's name
    (``/bslip_analyzer/...``). Failures give ``success: false`` and the reason; the node keeps
    running. Solves run in a bounded worker (requests for the same walker share one solve;
    beyond :data:`QUERY_QUEUE_LIMIT` distinct solves waiting: ``busy: N requests queued``), so
    every request is answered and nothing else waits for a solve.

Topics
    ``periodic_solution`` (std_msgs/Float64MultiArray, transient local, reliable, depth 1,
    under the same name): the latest periodic solution, one labelled dimension per value
    (:data:`SOLUTION_FIELDS`: the Solution's numeric columns; read it back with
    ``Solution.from_array``); solved in the worker at start-up and after every walker
    parameter change, and on each ``find_periodic_solution`` request. Subscribed: ``stride``
    (the stride poses of a :class:`bslip_ros.results.GaitMonitor`: the estimator of
    ``analyze-bag`` and of the bringup summary).

Parameters: the walker and ``radius_window`` of the node whose parameters it serves. Alone
(:func:`main`) the node is ``bslip_analyzer`` and declares them itself; next to a recorder
(``bslip-analyzer``, :mod:`bslip_ros.nodes.analyzer`) it is ``<owner>_queries``, reads the
owner's parameters and spins in its own thread (:meth:`GaitServiceNode.spin_in_thread`), so
a request is taken at once whatever the recorder's executor is doing.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import sys
import threading
import time

from geometry_msgs.msg import PoseStamped
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from std_srvs.srv import Trigger

from bslip_ros.nodes import messages as m
from bslip_ros.nodes.parameters import declare_node_parameters
from bslip_ros.nodes.request_worker import BoundedWorker, Busy, Pending
from bslip_ros.nodes.runner import run_nodes
from bslip_ros.nodes.service_qos import service_qos
from bslip_ros.nodes.topic_qos import stream_qos
from bslip_ros.nodes.walker_params import policy_from_values, walker_from_values, walker_values
from bslip_ros.parameters.walker import WALKER_PARAMS
from bslip_ros.results import Found, GaitMonitor, Solution, WalkingRadius

PROG = "bslip-analyzer"

#: Distinct periodic solves allowed to wait for the worker; beyond: "busy: N requests queued"
QUERY_QUEUE_LIMIT = 8

#: Values on ``periodic_solution``, in order; each is one labelled dimension of size 1 (the
#: Solution record's numeric columns, docs/results.md).
SOLUTION_FIELDS: tuple[str, ...] = Solution.array_labels()

WALKER_NAMES = frozenset(p.name for p in WALKER_PARAMS)

#: depth of the ``stride`` subscription (one pose per stride)
STRIDE_DEPTH = 1000


#: stride poses remembered (the window of a request is at most this long)
MEMORY = 100_000


def solution_array(sol: Solution) -> Float64MultiArray:
    """The ``periodic_solution`` message of a solution (:data:`SOLUTION_FIELDS`)."""
    labels, values = sol.to_array()
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=f, size=1, stride=1) for f in labels]
    msg.layout.data_offset = 0
    msg.data = values
    return msg


class GaitServiceNode(Node):
    """Answers gait questions for the walker of a parameter node (see module docstring)."""

    def __init__(self, owner: Node | None = None, **kwargs: object) -> None:
        if owner is None:
            super().__init__("bslip_analyzer", **kwargs)
            declare_node_parameters(self, "bslip_analyzer")
            self.params_node: Node = self
        else:
            super().__init__(f"{owner.get_name()}_queries", namespace=owner.get_namespace(),
                             context=owner.context, use_global_arguments=False,
                             start_parameter_services=False)
            self.params_node = owner
        base = self.params_node.get_fully_qualified_name()
        #: stride poses -> walking radius (thread-safe: fed by the subscription, read by the
        #: services)
        self.monitor = GaitMonitor(maxlen=MEMORY)
        self._solution_cache: tuple[str, Solution] | None = None
        self._solve_lock = threading.Lock()  # one solve at a time (service and background)
        # reentrant: a request waiting for the worker (a pending coroutine) must not hold a
        # mutually exclusive group, or the wake-up and every other request would wait too
        group = ReentrantCallbackGroup()
        wake = self.create_guard_condition(lambda: None, callback_group=group)
        self.worker = BoundedWorker(QUERY_QUEUE_LIMIT, "bslip_analyzer_solve", wake.trigger)
        latched = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.solution_pub = self.create_publisher(Float64MultiArray,
                                                  f"{base}/periodic_solution", latched)
        qos = service_qos()
        self.create_service(Trigger, f"{base}/find_periodic_solution", self._srv_periodic,
                            qos_profile=qos, callback_group=group)
        self.create_service(Trigger, f"{base}/walking_radius", self._srv_radius,
                            qos_profile=qos, callback_group=group)
        self.create_subscription(PoseStamped, self.params_node.resolve_topic_name("stride"),
                                 self._on_stride, stream_qos(STRIDE_DEPTH))
        self.params_node.add_post_set_parameters_callback(self._after_set)
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.solve_in_background()

    def _after_set(self, params: list[Parameter]) -> None:
        if any(p.name in WALKER_NAMES for p in params):
            self.solve_in_background()

    def _on_stride(self, msg: PoseStamped) -> None:
        # an earlier stamp than the last starts a new walk (a restarted simulator, a replay)
        m.add_stride_pose(self.monitor, msg)

    def measured_radius(self, model: Solution | None = None,
                        model_error: str = "") -> WalkingRadius:
        """Measured radius of the last ``radius_window`` strides beside ``model`` (ValueError
        with fewer than 2 stride poses)."""
        window = int(self.params_node.get_parameter("radius_window").value)
        return self.monitor.walking_radius(window, model, model_error)

    # -- periodic solution ---------------------------------------------------------------------
    def solve_in_background(self) -> None:
        """Solve for the current walker in a worker thread, so ``periodic_solution`` holds
        it without a request (at start-up and after each parameter change). Each solve reads
        the parameters when it gets the lock, so the last one published is the current one."""
        def work() -> None:
            try:
                self.periodic_solution()
            except Exception as exc:  # noqa: BLE001 - reported on request; log only here
                with contextlib.suppress(Exception):  # the node may be gone at shutdown
                    self.get_logger().warning(f"no periodic solution for the current walker: "
                                              f"{type(exc).__name__}: {exc}")

        threading.Thread(target=work, name="bslip_analyzer_solve", daemon=True).start()

    def _walker_key(self) -> str:
        return json.dumps(walker_values(self.params_node), sort_keys=True, default=str)

    def cached_solution(self) -> Solution | None:
        """The periodic solution of the current walker if it is solved already, else None."""
        cache = self._solution_cache
        return cache[1] if cache is not None and cache[0] == self._walker_key() else None

    def periodic_solution(self) -> Solution:
        """The periodic solution of the configured walker (cached per parameter set)."""
        from bslip_ros.model import find_periodic

        with self._solve_lock:
            values = walker_values(self.params_node)
            key = json.dumps(values, sort_keys=True, default=str)
            if self._solution_cache is not None and self._solution_cache[0] == key:
                return self._solution_cache[1]
            t0 = time.perf_counter()
            params = walker_from_values(values)
            sol = find_periodic(params, policy=policy_from_values(values))
            found = sol.found or Found(method="continuation", iterations=sol.iterations)
            result = Solution.of(sol, dataclasses.replace(found, seconds=time.perf_counter() - t0),
                                 policy=str(values.get("policy", "bo")))
            self._solution_cache = (key, result)
            self.solution_pub.publish(solution_array(result))
            return result

    async def _solution(self) -> Solution:
        """The current walker's periodic solution: cached, or solved by the worker (raises
        :class:`Busy` at once when its queue is full)."""
        cached = self.cached_solution()
        if cached is not None:
            return cached
        return await Pending(self.worker.submit(self._walker_key(), self.periodic_solution))

    # -- services ------------------------------------------------------------------------------
    async def _srv_periodic(self, request: Trigger.Request,
                            response: Trigger.Response) -> Trigger.Response:
        try:
            response.message = json.dumps((await self._solution()).to_json(), allow_nan=False)
            response.success = True
        except Busy as exc:
            response.success, response.message = False, str(exc)
        except Exception as exc:  # noqa: BLE001 - any failure is an answer, never a crash
            response.success = False
            response.message = f"no periodic solution: {type(exc).__name__}: {exc}"
        return response

    async def _srv_radius(self, request: Trigger.Request,
                          response: Trigger.Response) -> Trigger.Response:
        try:
            self.measured_radius()  # enough stride poses? (before waiting for a solve)
        except ValueError as exc:
            response.success = False
            response.message = str(exc)
            return response
        sol, error = None, ""
        try:
            sol = await self._solution()
        except Exception as exc:  # noqa: BLE001 - busy or no solution: still an answer
            error = str(exc) if isinstance(exc, Busy) else f"{type(exc).__name__}: {exc}"
        response.success = True
        response.message = json.dumps(self.measured_radius(sol, error).to_json(),
                                      allow_nan=False)
        return response

    # -- its own thread (next to a recorder) ---------------------------------------------------
    def spin_in_thread(self) -> None:
        """Spin this node by its own SingleThreadedExecutor in a daemon thread, until
        :meth:`destroy_node`; a failed callback never ends the loop."""
        executor = SingleThreadedExecutor(context=self.context)
        executor.add_node(self)
        self._executor = executor

        def spin() -> None:
            while not self._stop.is_set() and self.context.ok():
                try:
                    executor.spin_once(timeout_sec=0.1)
                except Exception as exc:  # noqa: BLE001 - e.g. a response not deliverable
                    if self._stop.is_set() or not self.context.ok():
                        break
                    with contextlib.suppress(Exception):
                        self.get_logger().warning(f"query service: {type(exc).__name__}: "
                                                  f"{exc}", throttle_duration_sec=5.0)

        self._thread = threading.Thread(target=spin, name="bslip_analyzer_queries",
                                        daemon=True)
        self._thread.start()

    #: spun by itself (:meth:`spin_in_thread`): the runner must not add it to its executor
    @property
    def spins_itself(self) -> bool:
        return self._thread is not None

    def destroy_node(self) -> None:
        """Stop its thread (out of rcl before the context goes) and the worker, then the node."""
        self._stop.set()
        if self._thread is not None:
            with contextlib.suppress(Exception):
                self._thread.join(timeout=3.0)
                self._executor.shutdown(timeout_sec=2.0)
        with contextlib.suppress(Exception):
            self.worker.shutdown()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Run the gait service alone (as ``bslip_analyzer``, no recorder)."""
    return run_nodes([GaitServiceNode], PROG, args, description=__doc__.split("\n\n")[0])


if __name__ == "__main__":
    sys.exit(main())
