"""Analyzer node: records the walker's topics into an MCAP bag and answers gait questions.

Recording
    Subscribes (``raw=True``: serialized CDR bytes, no deserialization) to the configured
    topics with their known types (no graph polling) and writes every message into a rosbag2
    v9 directory ``output_dir/<bag_name or UTC start time>/`` (metadata.yaml + .mcap) with the
    message's header stamp (sim time) as bag timestamp (:mod:`bslip_ros.bags.recorder`).
    All topics, ``/clock`` included, use RELIABLE, KEEP_LAST ``qos_depth`` (default 5000 = 5 s
    of slack per topic at 1 kHz; 1000 lost samples in a 10-min soak on a loaded machine);
    VOLATILE, except the placement contract's ``leg{N}/swing`` and ``leg{N}/placement``:
    each is read twice, TRANSIENT_LOCAL (requests and placements that a TRANSIENT_LOCAL
    writer such as our simulator and controller sent before the recorder matched it are
    recorded too) and VOLATILE (a user's VOLATILE writer, which a TRANSIENT_LOCAL reader
    cannot match), each message recorded once (:class:`RecentMessages`;
    :mod:`bslip_ros.nodes.topic_qos`).
    Messages are written in the subscription callback (a pre-serialized write costs ~10 us);
    each callback also drains its subscription's queue
    (SingleThreadedExecutor), lossless to ~2.4 kHz per topic on the five streaming topics
    (bench/bench_recorder.py). MCAP chunks are closed every ``chunk_seconds`` (wall) or
    ``chunk_bytes``, so a ``kill -9`` loses at most that much.
    The walker parameters of the analyzer (JSON) go into the bag on ``/bslip/walker``
    (std_msgs/String, once at the first recorded stamp and again after each change) and into
    metadata.yaml ``custom_data["bslip.walker"]``.
    A storage failure (disk full, I/O error, bag removed) stops the bag, not the node: an
    ERROR in the log and on ``diagnostics``; the bag keeps its complete chunks
    (docs/reliability.md).

Services (std_srvs/Trigger; the answer is JSON in ``message``, schema in README "Analyzer
and bags"; request queues KEEP_LAST 1000, :mod:`bslip_ros.nodes.service_qos`)
    ``~/start_recording``, ``~/stop_recording``, ``~/find_periodic_solution``,
    ``~/walking_radius``. Failures give ``success: false`` and the reason; the node keeps running.
    The two queries are served by a helper node ``<name>_queries`` in its own thread, solves
    by a bounded worker (``busy: N requests queued`` beyond it), so every request is answered
    and recording never waits for a solve.

Topics published
    ``~/periodic_solution`` (std_msgs/Float64MultiArray, transient local, reliable, depth 1):
    the latest periodic solution, one labelled dimension per value (:data:`SOLUTION_FIELDS`);
    solved in a worker thread at start-up and after every walker parameter change, and on
    each ``~/find_periodic_solution`` request.

Parameters: the shared walker parameters (:mod:`bslip_ros.nodes.walker_params`, changeable
at run time) and ``record``, ``output_dir``, ``bag_name``, ``topics``, ``qos_depth``,
``chunk_bytes``, ``chunk_seconds``, ``radius_window``, ``executor`` (see :data:`NODE_SPECS`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib
import json
import signal
import sys
import threading
import time
from collections import deque
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String
from std_srvs.srv import Trigger

from bslip_ros.bags.recorder import (
    WALKER_INFO_TOPIC,
    WALKER_INFO_TYPE,
    WALKER_TOPIC_TYPES,
    BagNameError,
    BagRecorder,
    StorageError,
    check_bag_name,
    create_bag,
    default_bag_name,
    header_stamp_ns,
)
from bslip_ros.interfaces import is_transient_local
from bslip_ros.nodes.parameters import NodeParameterError, declare_node_parameters
from bslip_ros.nodes.request_worker import BoundedWorker, Busy, Pending
from bslip_ros.nodes.runner import preflight
from bslip_ros.nodes.service_qos import service_qos
from bslip_ros.nodes.topic_qos import contract_qos, stream_qos
from bslip_ros.nodes.walker_params import (
    policy_from_values,
    walker_from_values,
    walker_values,
)
from bslip_ros.parameters.entry import EARLY_SIGNALS
from bslip_ros.parameters.nodes import ANALYZER_PARAMS
from bslip_ros.results import GaitMonitor, Solution, WalkingRadius

#: Default recorded topics: every simulator and controller topic (relative names) and /clock.
DEFAULT_TOPICS: tuple[str, ...] = tuple(WALKER_TOPIC_TYPES)

#: A bag is started only with room for this many chunks (else ~/start_recording says "no
#: space": a bag that would fail at once is not worth opening)
MIN_FREE_CHUNKS = 4

#: Distinct periodic solves allowed to wait for the worker; beyond: "busy: N requests queued"
QUERY_QUEUE_LIMIT = 8

#: Extra messages a callback takes from its subscription's queue (SingleThreadedExecutor).
DRAIN_BATCH = 16

#: Values on ``~/periodic_solution``, in order; each is one labelled dimension of size 1
#: (the Solution record's numeric columns, docs/results.md).
SOLUTION_FIELDS: tuple[str, ...] = Solution.array_labels()

NODE_SPECS = ANALYZER_PARAMS  # declared in bslip_ros.parameters.nodes (with DEFAULT_TOPICS)


def _msg_class(msgtype: str) -> type:
    """The rclpy message class of ``pkg/msg/Name``."""
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def parse_topic_entry(entry: str) -> tuple[str, str]:
    """``"odom"`` -> ("odom", known type); ``"/x:std_msgs/msg/String"`` -> ("/x", type)."""
    if ":" in entry:
        name, msgtype = entry.split(":", 1)
    else:
        name, msgtype = entry, WALKER_TOPIC_TYPES.get(entry, "")
    if not name or not msgtype or msgtype.count("/") != 2:
        raise NodeParameterError(
            "topics", f"topics entry {entry!r} refused: give a walker topic "
            f"({', '.join(WALKER_TOPIC_TYPES)}) or 'name:pkg/msg/Type'")
    try:
        _msg_class(msgtype)
    except (ImportError, AttributeError) as exc:
        raise NodeParameterError("topics", f"topics entry {entry!r}: unknown message type "
                                 f"{msgtype!r}") from exc
    return name, msgtype


#: period (s, wall) of the storage failure's diagnostics status while it lasts
FAILURE_PERIOD_S = 1.0


class RecentMessages:
    """The last ``size`` messages (serialized bytes) of one topic that has two readers (a
    TRANSIENT_LOCAL and a VOLATILE one): a TRANSIENT_LOCAL writer reaches both, and its
    message is recorded only the first time. (An exact repeat of a message within the last
    ``size`` is recorded once too.) Thread-safe."""

    def __init__(self, size: int = 4096) -> None:
        self._order: deque[bytes] = deque()
        self._set: set[bytes] = set()
        self._size = size
        self._lock = threading.Lock()

    def first(self, data: bytes) -> bool:
        """Whether ``data`` is new (and remember it)."""
        with self._lock:
            if data in self._set:
                return False
            self._set.add(data)
            self._order.append(data)
            if len(self._order) > self._size:
                self._set.discard(self._order.popleft())
            return True


class AnalyzerNode(Node):
    """Records the walker topics and serves periodic-solution and walking-radius requests."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("bslip_analyzer", **kwargs)
        values = declare_node_parameters(self, "bslip_analyzer", self._check_node_values)
        self.values = {p.name: values[p.name] for p in NODE_SPECS}
        self.topic_specs = [parse_topic_entry(str(e)) for e in self.values["topics"]]
        self.add_post_set_parameters_callback(self._after_set)

        self.recorder: BagRecorder | None = None
        self.last_bag: Path | None = None
        self.received: dict[str, int] = {}
        self.write_errors = 0
        #: drain subscription queues in callbacks; only safe (and only set by :func:`main`)
        #: when the node spins in a SingleThreadedExecutor
        self.drain = False
        self._takers: list[tuple[list, type, object]] = []  # (subscription holder, cls, record)
        self.last_stamp_ns: int | None = None
        self._walker_pending = True  # write /bslip/walker at the next recorded stamp
        self._lock = threading.Lock()  # recorder access (executor thread vs. shutdown)
        #: stride poses -> walking radius (thread-safe: fed here, read by the query services)
        self.gait = GaitMonitor(maxlen=100_000)
        self._solution_cache: tuple[str, Solution] | None = None
        self._solve_lock = threading.Lock()  # one solve at a time (service and background)

        depth = int(self.values["qos_depth"])
        # the placement contract's topics (swing requests, placements) are read both
        # TRANSIENT_LOCAL (a recorder that matches their writers late still records what they
        # sent before, up to qos_depth per topic) and VOLATILE (writers that offer only that),
        # each message once; every other topic VOLATILE
        # /clock too is recorded RELIABLE (the simulator and `bslip replay` publish it
        # reliably), so it is covered by the zero-loss guarantee like every other topic. A
        # best-effort /clock publisher does not match: set clock_best_effort for one.
        clock_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                               reliability=ReliabilityPolicy.BEST_EFFORT
                               if self.values["clock_best_effort"]
                               else ReliabilityPolicy.RELIABLE)
        self.subs = []
        self.topic_types: dict[str, str] = {}
        # the TRANSIENT_LOCAL reader of a contract topic expects VOLATILE writers it cannot
        # match (its VOLATILE twin records those): no incompatible-QoS warning for them
        quiet = SubscriptionEventCallbacks(incompatible_qos=lambda _status: None)
        for name, msgtype in self.topic_specs:
            if msgtype == "rosgraph_msgs/msg/Clock":
                readers = [(clock_qos, None)]
            elif is_transient_local(name):
                readers = [(contract_qos(depth), quiet), (stream_qos(depth), None)]
            else:
                readers = [(stream_qos(depth), None)]
            topic = self.resolve_topic_name(name)
            is_stride = name.lstrip("/").endswith("stride") and msgtype.endswith("PoseStamped")
            recent = RecentMessages() if len(readers) > 1 else None
            for qos, events in readers:
                holder: list = []
                sub = self.create_subscription(
                    _msg_class(msgtype), name,
                    self._make_callback(topic, msgtype, is_stride, holder, recent), qos,
                    raw=True, event_callbacks=events)
                holder.append(sub)
                self.subs.append(sub)
            self.topic_types[topic] = msgtype
            self.received[topic] = 0

        latched = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.solution_pub = self.create_publisher(Float64MultiArray, "~/periodic_solution",
                                                  latched)
        #: storage failures (ERROR) are reported here, next to the simulator's diagnostics
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, "diagnostics", 100)
        self.recording_failure: str | None = None
        #: the last storage failure's status, republished every FAILURE_PERIOD_S (diagnostics
        #: are periodic: a monitor that subscribes late, or matched late, still sees it) until
        #: a new bag opens
        self._failure_status: DiagnosticStatus | None = None
        self._failure_due = 0.0
        qos = service_qos()
        self.create_service(Trigger, "~/start_recording", self._srv_start, qos_profile=qos)
        self.create_service(Trigger, "~/stop_recording", self._srv_stop, qos_profile=qos)
        self._start_query_services(qos)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.05, self._tick, clock=steady)

        if self.values["record"]:
            ok, msg = self.start_recording()
            if not ok:
                # the query thread is already in rcl: stop it before the error ends the
                # process, or its C++ side aborts ("terminate called without an active
                # exception", exit -6 instead of 2)
                self.destroy_node()
                raise NodeParameterError("bag_name", msg)
        self.solve_in_background()

    # -- parameters ----------------------------------------------------------------------------
    def _check_node_values(self, values: dict, changed: frozenset = frozenset(),
                           startup: bool = False) -> str | None:
        name = values.get("bag_name", "")
        if name:
            try:
                check_bag_name(str(name))
            except BagNameError as exc:
                return str(exc)
        return None

    def _after_set(self, params: list[Parameter]) -> None:
        for p in params:
            if p.name in self.values:
                self.values[p.name] = p.value
        self._walker_pending = True  # a changed walker is re-announced in the bag
        if any(p.name not in self.values for p in params):  # a walker parameter changed
            self.solve_in_background()

    # -- recording -----------------------------------------------------------------------------
    def _make_callback(self, topic: str, msgtype: str, is_stride: bool,
                       holder: list, recent: RecentMessages | None = None):  # noqa: ANN202
        """The raw-bytes callback of ``topic``: record with the header stamp (with
        ``recent``, shared by a topic's two readers: only a message not recorded yet).

        With ``self.drain`` (the SingleThreadedExecutor of :func:`main`) the callback also
        takes up to :data:`DRAIN_BATCH` further queued messages of its subscription
        (``take_message``, as the executor does), sparing one wait-set round per message.
        """
        counts = self.received
        cls = _msg_class(msgtype)

        def record(data: bytes) -> None:
            if recent is not None and not recent.first(data):
                return
            counts[topic] += 1
            stamp = header_stamp_ns(msgtype, data)
            if stamp is None:
                stamp = self.get_clock().now().nanoseconds
            try:
                if is_stride:
                    self._on_stride(data)
                rec = self.recorder
                if rec is not None:
                    with self._lock:
                        if self.recorder is not None:
                            if self._walker_pending:
                                self._write_walker(stamp)
                            rec.write(topic, stamp, data)
                            self.last_stamp_ns = stamp
            except StorageError as exc:  # disk full, I/O error, bag removed: stop this bag
                self._storage_failed(rec, exc)
            except Exception as exc:  # noqa: BLE001 - never crash on one message
                self.write_errors += 1
                self.get_logger().error(f"{topic}: message not recorded: {exc}",
                                        throttle_duration_sec=5.0)

        self._takers.append((holder, cls, record))

        def callback(data: bytes) -> None:
            record(data)
            if self.drain and holder:
                handle = holder[0].handle
                for _ in range(DRAIN_BATCH):
                    with handle:
                        taken = handle.take_message(cls, True)
                    if taken is None:
                        break
                    record(taken[0])

        return callback

    def _walker_json(self) -> str:
        values = walker_values(self)
        try:
            params = walker_from_values(values).as_dict()
        except ValueError as exc:
            params = {"error": str(exc)}
        return json.dumps({"parameters": values, "walker": params}, default=str)

    def _write_walker(self, stamp: int) -> None:
        text = self._walker_json()
        self.recorder.write(WALKER_INFO_TOPIC, stamp, serialize_message(String(data=text)))
        self.recorder.set_custom_data("bslip.walker", text)
        self._walker_pending = False

    def start_recording(self) -> tuple[bool, str]:
        """Open a new bag; returns (success, JSON or reason)."""
        with self._lock:
            if self.recorder is not None:
                return False, f"already recording into {self.recorder.path}"
            name = str(self.values["bag_name"]) or default_bag_name()
            try:  # the bag directory is claimed atomically (racing recorders: next suffix)
                chunk_bytes = int(self.values["chunk_bytes"])
                rec = create_bag(str(self.values["output_dir"]), name,
                                 min_free_bytes=MIN_FREE_CHUNKS * chunk_bytes,
                                 chunk_bytes=chunk_bytes,
                                 chunk_seconds=float(self.values["chunk_seconds"]))
                for topic, msgtype in self.topic_types.items():
                    rec.add_topic(topic, msgtype)
                rec.add_topic(WALKER_INFO_TOPIC, WALKER_INFO_TYPE)
            except Exception as exc:  # noqa: BLE001 - any reason is an answer, never a crash
                kind = "" if isinstance(exc, (BagNameError, StorageError, OSError)) \
                    else f"{type(exc).__name__}: "
                return False, (f"cannot start recording (output_dir = "
                               f"{str(self.values['output_dir'])!r}): {kind}{exc}")
            path = rec.path
            self.recorder = rec
            self._failure_status = None  # recording again: the failure is no longer current
            self._walker_pending = True
            self.last_bag = path
        self.get_logger().info(f"recording {len(self.topic_types)} topics into {path}")
        return True, json.dumps({"bag": str(path), "topics": sorted(self.topic_types)})

    def drain_queues(self, limit: int = 1_000_000) -> int:
        """Record every message still queued in the subscriptions (at shutdown: the executor
        no longer runs); returns how many were taken."""
        taken_total = 0
        for holder, cls, record in self._takers:
            if not holder:
                continue
            handle = holder[0].handle
            while taken_total < limit:
                try:
                    with handle:
                        taken = handle.take_message(cls, True)
                except Exception:  # noqa: BLE001 - handle or context already gone
                    break
                if taken is None:
                    break
                record(taken[0])
                taken_total += 1
        return taken_total

    def stop_recording(self, log: bool = True, drain: bool | None = None) -> tuple[bool, str]:
        """Close the bag (last chunk, summary, metadata.yaml); returns (success, JSON/reason).

        ``drain`` (default: ``self.drain``) first records what is still queued in the
        subscriptions (:meth:`drain_queues`).
        """
        drained = 0
        if self.recorder is not None and (self.drain if drain is None else drain):
            drained = self.drain_queues()
        with self._lock:
            rec, self.recorder = self.recorder, None
            if rec is None:
                return False, "not recording"
            failed = None
            try:
                if self._walker_pending and self.last_stamp_ns is not None:
                    self.recorder = rec
                    self._write_walker(self.last_stamp_ns)
                rec.close()
            except StorageError as exc:
                failed = exc
            finally:
                self.recorder = None
        if failed is not None:
            self._report_failure(rec, failed)
            return False, (f"bag {rec.path} stopped with an error: {failed}; its complete "
                           f"chunks are on disk: run 'bslip bag-reindex {rec.path}'")
        stats = rec.stats
        info = {
            "bag": str(rec.path),
            "counts": rec.counts,
            "messages": sum(rec.counts.values()),
            "write_latency_us": {
                "mean": 1e6 * stats.total / stats.n if stats.n else None,
                "max": 1e6 * stats.max if stats.n else None,
            },
            "chunks": rec.chunks_written,
            "drained_at_stop": drained,
        }
        if log:
            self.get_logger().info(f"bag closed: {rec.path} ({info['messages']} messages)")
        return True, json.dumps(info)

    def _tick(self) -> None:
        if self._failure_status is not None and time.monotonic() >= self._failure_due:
            self._publish_failure()
        rec = self.recorder
        if rec is not None:
            try:
                with self._lock:
                    if self.recorder is not None:
                        rec.tick()
            except StorageError as exc:
                self._storage_failed(rec, exc)

    def _storage_failed(self, rec: BagRecorder | None, exc: StorageError) -> None:
        """The bag ``rec`` cannot be written: stop it (once), log an ERROR and publish it on
        ``diagnostics``; the node and its services stay up, ``~/start_recording`` may retry."""
        with self._lock:
            if rec is None or self.recorder is not rec:
                return  # already handled
            self.recorder = None
        self._report_failure(rec, exc)

    def _report_failure(self, rec: BagRecorder, exc: StorageError) -> None:
        self.write_errors += 1
        n = sum(rec.counts.values())
        text = (f"recording stopped: {exc}; {rec.path} keeps its complete chunks (run "
                f"'bslip bag-reindex {rec.path}' for metadata.yaml); the node keeps running")
        self.recording_failure = text
        self.get_logger().error(text)
        status = DiagnosticStatus(level=DiagnosticStatus.ERROR, name=f"{self.get_name()}: recorder",
                                  message=f"recording stopped: {exc}", hardware_id="bslip")
        status.values = [KeyValue(key="bag", value=str(rec.path)),
                         KeyValue(key="reason", value=str(exc)),
                         KeyValue(key="messages written", value=str(n))]
        self._failure_status = status
        self._publish_failure()

    def _publish_failure(self) -> None:
        """Publish the current storage failure on ``diagnostics`` (now, then every
        FAILURE_PERIOD_S from :meth:`_tick`)."""
        status = self._failure_status
        if status is None:
            return
        self._failure_due = time.monotonic() + FAILURE_PERIOD_S
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        with contextlib.suppress(Exception):  # never let reporting crash the node
            self.diagnostics_pub.publish(msg)

    # -- strides and radius --------------------------------------------------------------------
    def _on_stride(self, data: bytes) -> None:
        msg = deserialize_message(data, PoseStamped)
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        q, p = msg.pose.orientation, msg.pose.position
        # sim time going backwards (a new run, a replay) starts a new walk in the monitor
        self.gait.add_pose(stamp, (p.x, p.y), (q.x, q.y, q.z, q.w))

    def measured_radius(self, model: Solution | None = None,
                        model_error: str = "") -> WalkingRadius:
        """Measured radius of the last ``radius_window`` strides beside ``model`` (raises
        ValueError with fewer than 2 stride poses)."""
        return self.gait.walking_radius(int(self.values["radius_window"]), model, model_error)

    # -- periodic solution ---------------------------------------------------------------------
    def solve_in_background(self) -> None:
        """Solve for the current walker in a worker thread, so ``~/periodic_solution`` holds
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

    def periodic_solution(self) -> Solution:
        """The periodic solution of the configured walker (cached per parameter set)."""
        with self._solve_lock:
            return self._periodic_solution()

    def _walker_key(self) -> str:
        return json.dumps(walker_values(self), sort_keys=True, default=str)

    def cached_solution(self) -> Solution | None:
        """The periodic solution of the current walker if it is solved already, else None."""
        cache = self._solution_cache
        return cache[1] if cache is not None and cache[0] == self._walker_key() else None

    def _periodic_solution(self) -> Solution:
        from bslip_ros.model import find_periodic
        from bslip_ros.results import Found

        values = walker_values(self)
        key = json.dumps(values, sort_keys=True, default=str)
        if self._solution_cache is not None and self._solution_cache[0] == key:
            return self._solution_cache[1]
        params = walker_from_values(values)
        policy = policy_from_values(values)
        t0 = time.perf_counter()
        sol = find_periodic(params, policy=policy)
        found = sol.found or Found(method="continuation", iterations=sol.iterations)
        result = Solution.of(sol, dataclasses.replace(found, seconds=time.perf_counter() - t0),
                             policy=str(values.get("policy", "bo")))
        self._solution_cache = (key, result)
        self._publish_solution(result)
        return result

    def _publish_solution(self, sol: Solution) -> None:
        labels, values = sol.to_array()
        msg = Float64MultiArray()
        msg.layout.dim = [MultiArrayDimension(label=f, size=1, stride=1) for f in labels]
        msg.layout.data_offset = 0
        msg.data = values
        self.solution_pub.publish(msg)

    # -- services ------------------------------------------------------------------------------
    def _srv_start(self, request: Trigger.Request, response: Trigger.Response):  # noqa: ANN201
        response.success, response.message = self.start_recording()
        return response

    def _srv_stop(self, request: Trigger.Request, response: Trigger.Response):  # noqa: ANN201
        response.success, response.message = self.stop_recording()
        return response

    # -- query services: their own node and thread, heavy work in a bounded worker ----------
    def _start_query_services(self, qos: QoSProfile) -> None:
        """``~/find_periodic_solution`` and ``~/walking_radius`` (this node's names) are served
        by a helper node (``<name>_queries``, no global arguments) spun by its own
        SingleThreadedExecutor in a daemon thread: a request is taken at once whatever this
        node's executor is doing (recording), the solve runs in :attr:`worker` (requests for
        the same walker share one solve; beyond :data:`QUERY_QUEUE_LIMIT` distinct solves
        waiting the answer is ``busy: N requests queued``); every request gets one answer."""
        base = self.get_fully_qualified_name()
        self._query_node = Node(f"{self.get_name()}_queries", namespace=self.get_namespace(),
                                context=self.context, use_global_arguments=False,
                                start_parameter_services=False)
        # reentrant: a request waiting for the worker (a pending coroutine) must not hold a
        # mutually exclusive group, or the wake-up and every other request would wait too
        group = ReentrantCallbackGroup()
        wake = self._query_node.create_guard_condition(lambda: None, callback_group=group)
        self.worker = BoundedWorker(QUERY_QUEUE_LIMIT, "bslip_analyzer_solve", wake.trigger)
        self._query_node.create_service(Trigger, f"{base}/find_periodic_solution",
                                        self._srv_periodic, qos_profile=qos,
                                        callback_group=group)
        self._query_node.create_service(Trigger, f"{base}/walking_radius", self._srv_radius,
                                        qos_profile=qos, callback_group=group)
        self._query_executor = SingleThreadedExecutor(context=self.context)
        self._query_executor.add_node(self._query_node)

        self._queries_stop = threading.Event()

        def spin() -> None:  # until destroy_node; a failed callback never ends the loop
            while not self._queries_stop.is_set() and self.context.ok():
                try:
                    self._query_executor.spin_once(timeout_sec=0.1)
                except Exception as exc:  # noqa: BLE001 - e.g. a response not deliverable
                    if self._queries_stop.is_set() or not self.context.ok():
                        break
                    with contextlib.suppress(Exception):
                        self.get_logger().warning(f"query service: {type(exc).__name__}: "
                                                  f"{exc}", throttle_duration_sec=5.0)

        self._query_thread = threading.Thread(target=spin, name="bslip_analyzer_queries",
                                              daemon=True)
        self._query_thread.start()

    async def _solution(self) -> Solution:
        """The current walker's periodic solution: cached, or solved by the worker (raises
        :class:`Busy` at once when its queue is full)."""
        cached = self.cached_solution()
        if cached is not None:
            return cached
        return await Pending(self.worker.submit(self._walker_key(), self.periodic_solution))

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

    def destroy_node(self) -> None:
        """Stop the query services' thread and worker, then this node."""
        with contextlib.suppress(Exception):
            self._queries_stop.set()
            self._query_thread.join(timeout=3.0)  # out of rcl before the context goes
            self._query_executor.shutdown(timeout_sec=2.0)
            self._query_node.destroy_node()
        with contextlib.suppress(Exception):
            self.worker.shutdown()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Run the analyzer until SIGINT / SIGTERM; the bag is always closed. Returns exit status."""
    argv = sys.argv if args is None else args
    early = preflight("bslip-analyzer", argv, __doc__.split("\n\n")[0])
    if early is not None:
        return early
    try:
        # own SIGINT/SIGTERM handling: stop spinning, then record what is still queued and
        # close the bag while the context is alive (rclpy's handlers would shut it down first)
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 - e.g. a missing or malformed params file
        print(f"bslip-analyzer: error: {exc}".splitlines()[0], file=sys.stderr)
        return 2
    node = None
    status = 0
    stop: list[int] = list(EARLY_SIGNALS)  # a signal while the executable was loading

    def on_signal(signum: int, frame: object) -> None:
        stop.append(signum)

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        node = AnalyzerNode()
        if node.values["executor"] == "events":
            from rclpy.experimental import EventsExecutor

            executor = EventsExecutor()
        else:
            executor = SingleThreadedExecutor()
            node.drain = True
        executor.add_node(node)
        # EventsExecutor.spin() of this rclpy build (7.1.x wheels) never dispatches anything and
        # ignores SIGINT (measured); a spin_once loop works.
        while rclpy.ok() and not stop:
            try:
                executor.spin_once(timeout_sec=0.1)
            except Exception:  # noqa: BLE001 - a signal mid-spin: rcl errors on a dead context
                if rclpy.ok():
                    raise
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (NodeParameterError, ValueError) as exc:  # bad start-up parameter
        print(f"bslip-analyzer: error: {exc}", file=sys.stderr)
        status = 2
    finally:
        if node is not None:
            if node.recorder is not None:
                ok, msg = node.stop_recording(log=False, drain=True)
                print(f"bslip-analyzer: bag closed: {msg}", file=sys.stderr)
            node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == "__main__":
    sys.exit(main())
