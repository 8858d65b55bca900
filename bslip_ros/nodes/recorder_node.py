"""Recorder node: records the walker's topics into an MCAP bag.

Subscribes (``raw=True``: serialized CDR bytes, no deserialization) to the configured
topics with their known types (no graph polling; readers and QoS:
:mod:`bslip_ros.nodes.recorder_topics`) and writes every message into a rosbag2 v9 directory
``output_dir/<bag_name or UTC start time>/`` (metadata.yaml + .mcap; each topic registered
at its first message, when its publishers' offered QoS is known, the silent ones 2 s after
the start)
with the message's
header stamp (sim time) as bag timestamp (:mod:`bslip_ros.bags.recorder`). KEEP_LAST
``qos_depth`` (default 5000 = 5 s of slack per topic at 1 kHz).
Messages are written in the subscription callback (a pre-serialized write costs ~10 us);
each callback also drains its subscription's queue (SingleThreadedExecutor), lossless to
~2.4 kHz per topic on the five streaming topics (bench/bench_recorder.py). MCAP chunks are
closed every ``chunk_seconds`` (wall) or ``chunk_bytes``, so a ``kill -9`` loses at most
that much. The walker parameters of the node (JSON) go into the bag on ``/bslip/walker``
(std_msgs/String, once at the first recorded stamp and again after each change) and into
metadata.yaml ``custom_data["bslip.walker"]``.
A storage failure (disk full, I/O error, bag removed) stops the bag, not the node: an
ERROR in the log and on ``diagnostics`` (repeated every second while it lasts); the bag
keeps its complete chunks (docs/reliability.md).

Services (std_srvs/Trigger, JSON in ``message``, README "Analyzer and bags"; request queues
:mod:`bslip_ros.nodes.service_qos`): ``~/start_recording``, ``~/stop_recording``.

The node is ``bslip_analyzer`` (the name, parameters and services users know): it holds
every parameter of ``bslip-analyzer`` (:data:`bslip_ros.parameters.nodes.ANALYZER_PARAMS`
and the walker); the gait queries are :mod:`bslip_ros.nodes.gait_service`, started next to it
by :mod:`bslip_ros.nodes.analyzer`. :func:`main` runs the recorder alone.
"""

from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import String
from std_srvs.srv import Trigger

from bslip_ros.bags.loss import LossCounter, published_counts
from bslip_ros.bags.recorder import (
    WALKER_INFO_TOPIC,
    WALKER_INFO_TYPE,
    BagNameError,
    BagRecorder,
    StorageError,
    check_bag_name,
    create_bag,
    default_bag_name,
    header_stamp_ns,
)
from bslip_ros.bags.walk_log import PROVENANCE_KEY
from bslip_ros.interfaces import DIAGNOSTICS, DIAGNOSTICS_TYPE
from bslip_ros.nodes.bag_qos import offered_profiles
from bslip_ros.nodes.diagnostic_names import own_statuses
from bslip_ros.nodes.parameters import NodeParameterError, current, declare_node_parameters
from bslip_ros.nodes.recorder_report import FailureReport, bag_info
from bslip_ros.nodes.recorder_topics import (
    RecentMessages,
    msg_class,
    parse_topic_entries,
    topic_readers,
)
from bslip_ros.nodes.runner import run_nodes
from bslip_ros.nodes.service_qos import service_qos
from bslip_ros.nodes.topic_qos import overridable
from bslip_ros.nodes.walker_params import walker_from_values, walker_values
from bslip_ros.nodes.who_walked import CONTROLLER_INFO_TOPIC, WALK_INFO_TOPIC, info_qos, merge
from bslip_ros.parameters.nodes import ANALYZER_PARAMS
from bslip_ros.results import document

PROG = "bslip-analyzer"

#: A bag is started only with room for this many chunks (else ~/start_recording says "no
#: space": a bag that would fail at once is not worth opening)
MIN_FREE_CHUNKS = 4

#: s (wall) after a bag's start when the topics without a message yet are registered in it
SILENT_TOPICS_S = 2.0

#: Extra messages a callback takes from its subscription's queue (SingleThreadedExecutor).
DRAIN_BATCH = 16

#: At stop, queues are drained until nothing arrived for this long (s, wall) ...
DRAIN_QUIET_S = 0.3
#: ... or at most this long (s, wall)
DRAIN_LONGEST_S = 5.0


class RecorderNode(Node):
    """Records the walker topics into a bag (see module docstring)."""

    def __init__(self, node_name: str = "bslip_analyzer", **kwargs: object) -> None:
        super().__init__(node_name, **kwargs)
        self._declare()
        self._setup(record=bool(self.values["record"]))

    def _declare(self) -> None:
        """Declare the parameters (and their checks); nothing else."""
        values = declare_node_parameters(self, "bslip_analyzer", self._check_node_values)
        self.values = {p.name: values[p.name] for p in ANALYZER_PARAMS}
        self.recorder: BagRecorder | None = None
        self._silent_due: float | None = None
        #: drain subscription queues in callbacks; only safe (and only set by the runner)
        #: when the node spins in a SingleThreadedExecutor
        self.drain = False
        #: who walked: the simulator's and the controller's latched descriptions
        self._walk_info: dict | None = None
        self._controller_info: dict | None = None
        self.add_post_set_parameters_callback(self._after_set)

    def _setup(self, record: bool) -> None:
        """Subscribe to the topics, create the services and the timer; ``record``: open a bag
        now (NodeParameterError when it cannot be opened)."""
        self.values = current(self, ANALYZER_PARAMS)
        self.topic_specs = parse_topic_entries(list(self.values["topics"]),
                                               self.get_namespace())
        names = {name for name, _ in self.topic_specs}
        extra = [str(e).strip() for e in self.values["extra_topics"] if str(e).strip()]
        if extra:  # adds to the defaults (a topic already recorded is recorded once)
            for spec in parse_topic_entries(extra, self.get_namespace()):
                if spec[0] not in names:
                    names.add(spec[0])
                    self.topic_specs.append(spec)
        self.recorder: BagRecorder | None = None
        self.last_bag: Path | None = None
        self.received: dict[str, int] = {}
        self.write_errors = 0
        self._takers: list[tuple[list, type, object]] = []  # (subscription holder, cls, record)
        self.last_stamp_ns: int | None = None
        self._walker_pending = True  # write /bslip/walker at the next recorded stamp
        #: messages lost between the simulator and this bag (bslip_ros.bags.loss)
        self.loss = LossCounter()
        self._lock = threading.Lock()  # recorder access (executor thread vs. shutdown)
        self.subs = []
        self.topic_types: dict[str, str] = {}
        depth = int(self.values["qos_depth"])
        for name, msgtype in self.topic_specs:
            readers = topic_readers(name, msgtype, depth, bool(self.values["clock_best_effort"]))
            topic = self.resolve_topic_name(name)
            recent = RecentMessages() if len(readers) > 1 else None
            for qos, events in readers:
                holder: list = []
                # qos_overrides.<topic>.subscription[_transient_local|_volatile].<policy>
                entity = qos.durability.name.lower() if len(readers) > 1 else None
                sub = self.create_subscription(
                    msg_class(msgtype), name,
                    self._make_callback(topic, msgtype, holder, recent), qos,
                    raw=True, event_callbacks=events,
                    qos_overriding_options=overridable(entity))
                holder.append(sub)
                self.subs.append(sub)
            self.topic_types[topic] = msgtype
            self.received[topic] = 0

        for topic, attr in ((WALK_INFO_TOPIC, "_walk_info"),
                            (CONTROLLER_INFO_TOPIC, "_controller_info")):
            self.create_subscription(String, topic,
                                     lambda msg, attr=attr: self._on_info(attr, msg), info_qos())
        #: storage failures (ERROR) on ``diagnostics``, next to the simulator's
        self.failure = FailureReport(self)
        qos = service_qos()
        self.create_service(Trigger, "~/start_recording", self._srv_start, qos_profile=qos)
        self.create_service(Trigger, "~/stop_recording", self._srv_stop, qos_profile=qos)
        self.create_timer(0.05, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        if record:
            ok, msg = self.start_recording()
            if not ok:
                self.destroy_node()
                raise NodeParameterError("bag_name", msg)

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

    # -- recording -----------------------------------------------------------------------------
    def _make_callback(self, topic: str, msgtype: str, holder: list,
                       recent: RecentMessages | None = None):  # noqa: ANN202
        """The raw-bytes callback of ``topic``: record with the header stamp (with
        ``recent``, shared by a topic's two readers: only a message not recorded yet).

        With ``self.drain`` (a SingleThreadedExecutor) the callback also
        takes up to :data:`DRAIN_BATCH` further queued messages of its subscription
        (``take_message``, as the executor does), sparing one wait-set round per message.
        """
        counts = self.received
        cls = msg_class(msgtype)
        # /diagnostics is shared by every walker: this bag keeps its own walker's statuses
        own = own_statuses(self) if topic == DIAGNOSTICS else None

        def record(data: bytes) -> None:
            if recent is not None and not recent.first(data):
                return
            if own is not None and not own(data):
                return
            counts[topic] += 1
            stamp = header_stamp_ns(msgtype, data)
            if stamp is None:
                stamp = self.get_clock().now().nanoseconds
            try:
                rec = self.recorder
                if rec is not None:
                    with self._lock:
                        if self.recorder is not None:
                            if topic not in rec.counts:  # its first message in this bag
                                self._add_topic(rec, topic)
                            if self._walker_pending:
                                self._write_walker(stamp)
                            rec.write(topic, stamp, data)
                            self.last_stamp_ns = stamp
                            self._count_loss(topic, msgtype, stamp, data)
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

    def _add_topic(self, rec: BagRecorder, topic: str) -> None:
        """Register ``topic`` in the bag at its first message (or at close), when its
        publishers are known: their QoS goes into the bag (``offered_qos_profiles``, as
        rosbag2 writes it; ``bslip replay`` offers it again)."""
        rec.add_topic(topic, self.topic_types[topic], offered_qos=offered_profiles(self, topic))

    def _on_info(self, attr: str, msg: String) -> None:
        try:
            info = json.loads(msg.data)
        except ValueError:
            self.get_logger().warning(f"{attr[1:]}: not JSON, ignored", throttle_duration_sec=5.0)
            return
        if info != getattr(self, attr):
            setattr(self, attr, info)
            self._walker_pending = True  # re-announced in the bag at the next stamp

    @property
    def who_walked(self) -> dict | None:
        """The bag's provenance (:mod:`bslip_ros.bags.walk_log`), None before any arrived."""
        return merge(self._walk_info, self._controller_info)

    def _count_loss(self, topic: str, msgtype: str, stamp: int, data: bytes) -> None:
        """Feed the loss counter (a simulator diagnostics message is a checkpoint)."""
        self.loss.message(topic, stamp)
        if msgtype == DIAGNOSTICS_TYPE:
            try:
                published = published_counts(deserialize_message(data, DiagnosticArray))
            except Exception:  # noqa: BLE001 - a malformed message: no checkpoint
                published = None
            if published:
                self.loss.checkpoint(published, stamp)
                self.failure.loss(self.recorder, self.loss)

    def _walker_json(self) -> str:
        values = walker_values(self)
        try:
            params = walker_from_values(values).as_dict()
        except ValueError as exc:
            params = {"error": str(exc)}
        return json.dumps(document({"parameters": values, "walker": params,
                                    "who_walked": self.who_walked}), default=str)

    def _write_walker(self, stamp: int) -> None:
        text = self._walker_json()
        self.recorder.write(WALKER_INFO_TOPIC, stamp, serialize_message(String(data=text)))
        self.recorder.set_custom_data("bslip.walker", text)
        who = self.who_walked
        if who is not None:
            self.recorder.set_custom_data(PROVENANCE_KEY,
                                          json.dumps(who, sort_keys=True, default=str))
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
                rec.add_topic(WALKER_INFO_TOPIC, WALKER_INFO_TYPE)
            except Exception as exc:  # noqa: BLE001 - any reason is an answer, never a crash
                kind = "" if isinstance(exc, (BagNameError, StorageError, OSError)) \
                    else f"{type(exc).__name__}: "
                return False, (f"cannot start recording (output_dir = "
                               f"{str(self.values['output_dir'])!r}): {kind}{exc}")
            path = rec.path
            self.recorder = rec
            self.loss = LossCounter()
            self.failure.clear()
            self._walker_pending = True
            self.last_bag = path
            # topics still without a message then are registered (with the QoS of whatever
            # publishers they have by then) SILENT_TOPICS_S after the start
            self._silent_due = time.monotonic() + SILENT_TOPICS_S
        self.get_logger().info(f"recording {len(self.topic_types)} topics into {path}")
        return True, json.dumps(document({"bag": str(path), "topics": sorted(self.topic_types)}))

    def drain_queues(self, limit: int = 1_000_000, quiet: float = DRAIN_QUIET_S,
                     longest: float = DRAIN_LONGEST_S) -> int:
        """Record every message still queued in the subscriptions (at shutdown: the executor
        no longer runs), and what DDS still delivers, until nothing arrived for ``quiet``
        seconds (at most ``longest``; a recorder resumed after a stop gets the writers'
        backlog only now); returns how many were taken."""
        taken_total = 0
        deadline = time.monotonic() + longest
        idle_since = time.monotonic()
        while taken_total < limit and time.monotonic() < deadline:
            n = self._drain_once(limit - taken_total)
            taken_total += n
            now = time.monotonic()
            if n:
                idle_since = now
            elif now - idle_since >= quiet:
                break
            else:
                time.sleep(0.01)
        return taken_total

    def _drain_once(self, limit: int) -> int:
        """One pass over every subscription's queue; returns the messages taken."""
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
                for topic in self.topic_types:  # the topics that had no message
                    if topic not in rec.counts:
                        self._add_topic(rec, topic)
                if self._walker_pending and self.last_stamp_ns is not None:
                    self.recorder = rec
                    self._write_walker(self.last_stamp_ns)
                self.loss.finish()
                rec.set_custom_data("bslip.loss", json.dumps(self.loss.report()))
                rec.close()
            except StorageError as exc:
                failed = exc
            finally:
                self.recorder = None
        if failed is not None:
            self._report_failure(rec, failed)
            return False, (f"bag {rec.path} stopped with an error: {failed}; its complete "
                           f"chunks are on disk: run 'bslip bag-reindex {rec.path}'")
        info = bag_info(rec, drained, self.loss)
        lost = info["loss"]["total"]
        if lost:
            self.get_logger().error(f"bag {rec.path}: {lost} messages LOST between the "
                                    f"simulator and the recorder: {info['loss']['lost']}")
        if log:
            self.get_logger().info(f"bag closed: {rec.path} ({info['messages']} messages, "
                                   f"{lost} lost)")
        return True, json.dumps(document(info))

    def _tick(self) -> None:
        self.failure.tick()
        rec = self.recorder
        if rec is not None:
            try:
                with self._lock:
                    if self.recorder is not None:
                        if self._silent_due is not None and time.monotonic() >= self._silent_due:
                            self._silent_due = None  # (a bag torn by kill -9 lists them too)
                            for topic in self.topic_types:
                                if topic not in rec.counts:
                                    self._add_topic(rec, topic)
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
        self.failure.report(rec, exc)

    # -- services ------------------------------------------------------------------------------
    def _srv_start(self, request: Trigger.Request, response: Trigger.Response):  # noqa: ANN201
        response.success, response.message = self.start_recording()
        return response

    def _srv_stop(self, request: Trigger.Request, response: Trigger.Response):  # noqa: ANN201
        response.success, response.message = self.stop_recording()
        return response


def close_bags(nodes: list[Node]) -> None:
    """``on_exit`` of the runner: record what is still queued and close every recorder's bag
    while the context is alive (the bag is always closed)."""
    for node in nodes:
        if isinstance(node, RecorderNode) and node.recorder is not None:
            _ok, msg = node.stop_recording(log=False, drain=True)
            print(f"{PROG}: bag closed: {msg}", file=sys.stderr)


def executor_of(nodes: list[Node]) -> str:
    """The executor a recorder asks for (its ``executor`` parameter; else ``single``)."""
    kinds = {str(n.values["executor"]) for n in nodes if isinstance(n, RecorderNode)}
    return "events" if "events" in kinds else "single"


def main(args: list[str] | None = None) -> int:
    """Run the recorder alone until SIGINT / SIGTERM; the bag is always closed."""
    return run_nodes([RecorderNode], PROG, args, on_exit=close_bags, executor=executor_of,
                     description=__doc__.split("\n\n")[0])


if __name__ == "__main__":
    sys.exit(main())
