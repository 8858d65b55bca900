"""Simulator node: a ROS adapter over the walk session (parameters, publishers, pacing).

The walk itself is :class:`bslip_ros.session.WalkSession` (ROS-free: the walker, its swing
requests and placements, strides, typed records); events are located by the kernel's
integrator, not by the publishing rate. This node turns the session's records into standard
messages, paces them by ``real_time_factor`` and answers swing requests in-process or from a
controller over the placement contract (docs/placement.md). Topic names and types:
:mod:`bslip_ros.interfaces`.

Published (names relative, frame ``world``): ``odom`` (nav_msgs/Odometry, child frame ``com``,
world-aligned twist), ``com_pose`` (yaw = heading of the horizontal velocity),
``leg{1,2}/wrench`` (force of the leg on the CoM, N; zero in swing), ``leg{1,2}/touchdown`` and
``leg{1,2}/takeoff`` (foot point, stamped at the event), ``leg{1,2}/swing`` (swing requests),
``stride`` (CoM and heading at every section), ``markers``, ``diagnostics``, ``/clock``.

Stamps: ``header.stamp`` = model time + ``time_offset`` (s); the state at every event
instant is a sample. Stamps only move forward: a ``time_offset`` update that would move them
backwards is refused with its reason, and a hold never re-publishes a stamp.

Leg placement (``leg_placement``): ``bo`` / ``wo`` answer each swing request in-process with
the kernel's policies; ``external`` waits for ``leg{N}/placement`` (geometry_msgs/Vector3Stamped,
frame ``world`` or ``heading``): in ``lockstep`` the answer stamped with the request (2 per
stride: the offline stride map exactly), otherwise the latest answer for that leg. An answer
that cannot touch down is refused with its reason (log + diagnostics WARN) and the previous
valid placement of that leg, else the walker's ``policy``, is used. A missing answer is
reported once per hold after ``command_timeout`` wall seconds, precisely ("placements for
leg 2 arrive stamped 12.301 s, the request was 0.274 s"), and when the hold ends.

Every hold (``wait_for_subscribers`` / ``wait_for_all_topics``, a missing placement) is logged
once when it starts and once when it ends. A failed walk (fall, flight, ...) is reported with
reason and model time and stepping stops (``~/reset`` restarts from the start state); with
``shutdown_on_done`` the process then exits with status EXIT_WALK_FAILED
(:mod:`bslip_ros.exit_codes`), after ``max_strides`` with 0.

Parameter updates are validated (refused with a reason). Walker parameters take effect at
the next stride start; ``leg_placement``, ``lockstep``, ``policy``, ``psi0_deg`` at the next
request; ``publish_rate`` at the next phase; ``real_time_factor`` at once; ``time_offset``
at once if it does not lower the stamps; ``start*`` and ``energy`` at the next ``~/reset``.
"""

from __future__ import annotations

import enum
import json
import math
import sys
import time
from collections import deque
from collections.abc import Mapping
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, PoseStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rosgraph_msgs.msg import Clock as ClockMsg
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from bslip_ros import interfaces as io
from bslip_ros.model import (
    NoSolutionError,
    ParameterError,
    Walker,
    WalkerParams,
    find_periodic,
    policy_from_name,
)
from bslip_ros.nodes import messages as m
from bslip_ros.nodes.parameters import Value, current, declare_node_parameters
from bslip_ros.nodes.runner import StartupError, run_nodes
from bslip_ros.nodes.service_qos import service_qos
from bslip_ros.nodes.topic_qos import stream_qos, topic_qos
from bslip_ros.nodes.walker_params import WALKER_SPECS, walker_from_values
from bslip_ros.parameters.nodes import NOISE_PARAMS, SIMULATOR_PARAMS
from bslip_ros.session import (
    EventKind,
    EventRecord,
    FailureRecord,
    Refusal,
    Sample,
    SessionState,
    StrideRecord,
    SwingRequest,
    WalkSession,
)
from bslip_ros.session.inbox import Answer, PlacementInbox, seconds

PROG = "bslip-simulator"

SIMULATOR_SPECS = SIMULATOR_PARAMS  # declared in bslip_ros.parameters.nodes

#: wall seconds of work per timer tick when free-running (keeps services responsive)
FREE_RUN_SLICE = 0.02
#: shortest timer period when paced (s): every due sample is published per tick; an
#: executor turn costs ~0.1-0.2 ms in rclpy, so ticking at the sample rate would cost more
MIN_TICK = 0.002
#: lag (model s, times max(1, real_time_factor)) after which pacing re-anchors, not catches up
MAX_LAG = 0.2
#: once odom has its subscribers: start when no publisher's subscriber count has changed for
#: this many wall seconds (their other endpoints match in the same discovery burst) ...
SUBSCRIBER_SETTLE = 0.3
#: ... but at the latest this long after odom had them (a topic nobody subscribes to)
SUBSCRIBER_SETTLE_MAX = 3.0
#: KEEP_LAST depth limit of ``markers`` (MarkerArray with the CoM trail: ~11 KB each)
MARKERS_DEPTH = 1000

#: rclpy message class of each interface type
MESSAGE_CLASSES = {
    io.ODOMETRY: Odometry, io.POSE: PoseStamped, io.WRENCH: WrenchStamped, io.POINT: PointStamped,
    io.VECTOR: Vector3Stamped, io.MARKERS_TYPE: MarkerArray, io.DIAGNOSTICS_TYPE: DiagnosticArray,
    io.CLOCK_TYPE: ClockMsg,
}


class Hold(enum.Enum):
    """Why the node is not publishing although the walk could go on."""

    NONE = "none"
    SUBSCRIBERS = "waiting for subscribers"
    PLACEMENT = "waiting for a placement"


class SimulatorNode(Node):
    """The walker simulator (see module docstring)."""

    def __init__(self, node_name: str = "bslip_simulator", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self._declare_parameters()
        #: the process should end (shutdown_on_done after max_strides or a failure) ...
        self.finished = False
        #: ... because the walk failed (the runner then exits with EXIT_WALK_FAILED)
        self.failed = False
        #: every reliable subscriber acknowledged everything (set by the runner's linger;
        #: None if it did not run)
        self.all_acked: bool | None = None
        self.reason = ""
        self.stride_poses: deque[PoseStamped] = deque(maxlen=100_000)
        #: x_c at every completed stride's section (the start excluded)
        self.section_xc: deque[np.ndarray] = deque(maxlen=100_000)
        self.periodic = None  # PeriodicSolution of the start, when start = periodic
        #: messages published per topic (absolute name): the reference for "published =
        #: recorded" checks; in every diagnostics message and printed at exit
        self.published: dict[str, int] = {}
        self.inbox = PlacementInbox()
        self._queue: deque = deque()
        self._anchor: tuple[float, float] | None = None  # (wall, model t)
        self._next_marker_t = -math.inf
        self._trail: deque[np.ndarray] = deque(maxlen=max(1, int(self.cfg["trail_length"])))
        self._footholds: deque[tuple[int, np.ndarray]] = deque(maxlen=12)
        self._feet_now: dict[int, np.ndarray] = {}
        self._last_ns = -1  # stamp (ns) and model time (s) of the last published sample
        self._last_t = 0.0
        self._hold = Hold.NONE
        self._hold_since = 0.0
        self._hold_reported = False
        self.session: WalkSession | None = None
        self._ended: SessionState | None = None  # DONE / FAILED once published
        self._strides = 0  # strides published
        self._request_ns = 0  # stamp of the last swing request published

        self.frame = str(self.cfg["frame_id"])
        self._msgs = m.StateMessages(self.frame)
        self._make_publishers()
        # VOLATILE on purpose, although the controller writes TRANSIENT_LOCAL: a simulator
        # (re)started next to a running controller must not be handed its old answers (out
        # of lockstep it takes the latest one received); it gets only answers sent after it
        # matched, i.e. to its own requests
        place_qos = stream_qos(int(self.cfg["qos_depth"]))
        for leg in io.LEGS:
            self.create_subscription(Vector3Stamped, io.placement_topic(leg),
                                     lambda msg, leg=leg: self._on_placement(leg, msg),
                                     place_qos)
        self.create_service(Trigger, "~/reset", self._on_reset, qos_profile=service_qos())

        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = None
        self._make_timer()
        self._diag_timer = self.create_timer(float(self.cfg["diagnostics_period"]),
                                             self._publish_diagnostics, clock=self._steady)
        self._start()  # StartupError if the start state cannot be made
        self.add_post_set_parameters_callback(self._after_set)

    # --- parameters (the one place that talks to the parameter layer) ----------------------
    def _declare_parameters(self) -> None:
        values = declare_node_parameters(self, "bslip_simulator", self._check_update)
        self._walker_values = {p.name: values[p.name] for p in WALKER_SPECS}
        self.walker_params = walker_from_values(self._walker_values)
        self.cfg: dict[str, Value] = {p.name: values[p.name] for p in SIMULATOR_SPECS}
        self.noise_cfg: dict[str, Value] = {p.name: values[p.name] for p in NOISE_PARAMS}

    def _check_update(self, values: Mapping[str, Value], changed: frozenset,
                      startup: bool) -> str | None:
        """Run-time checks beyond the spec and the core (start-up: ``_start`` checks)."""
        if startup:
            return None
        names = {p.name for p in WALKER_SPECS}
        return (self._check_walker_update(values) if changed & names else None) or \
            (self._check_settings_update(values) if changed - names else None)

    def _check_walker_update(self, values: Mapping[str, Value]) -> str | None:
        params = walker_from_values(values)  # valid: the spec's check ran first
        if self.cfg["start"] == "periodic" and params != self.walker_params:
            try:
                self.periodic = self._solve(params)
            except NoSolutionError as exc:
                return f"no periodic gait for this walker (start = periodic): {exc}"
        return None

    def _check_settings_update(self, values: Mapping[str, Value]) -> str | None:
        if values["start"] == "xc":
            try:
                Walker.from_xc(self.walker_params, values["start_xc"])
            except (ValueError, ParameterError) as exc:
                return f"start_xc is not a valid section state: {exc}"
        offset = float(values["time_offset"])
        if offset < float(self.cfg["time_offset"]) and self._last_ns >= 0:
            t = self._last_t
            return (f"stamps would move backwards: the last published stamp is "
                    f"{seconds(self._last_ns)} (model time {t:.6f} s + time_offset "
                    f"{float(self.cfg['time_offset']):g} s); time_offset {offset:g} s would "
                    f"stamp it {seconds(m.stamp_ns(t, offset))}. time_offset may only grow "
                    f"while the node runs")
        return None

    def _after_set(self, params: list[Parameter]) -> None:
        names = {p.name for p in params}
        if names & {s.name for s in WALKER_SPECS}:
            self._walker_values = current(self, WALKER_SPECS)
            new = walker_from_values(self._walker_values)
            if new != self.walker_params:
                self.walker_params = new
                self.session.set_params(new)
                self.get_logger().info("walker parameters changed: applied at the next "
                                       "stride start")
        if names & {s.name for s in SIMULATOR_SPECS}:
            self.cfg = current(self, SIMULATOR_SPECS)
            self.session.dt_out = 1.0 / float(self.cfg["publish_rate"])
            if names & {"real_time_factor", "publish_rate"}:
                self._anchor = None
                self._make_timer()
            if "max_strides" in names:
                was_done = self.session.state is SessionState.DONE
                self.session.set_max_strides(int(self.cfg["max_strides"]))
                if was_done and self.session.state is not SessionState.DONE:
                    self.reason, self._anchor, self._ended = "", None, None
                    self.get_logger().info(f"max_strides = {self.cfg['max_strides']}: "
                                           "walking on")
        self._set_policies()

    # --- configuration ----------------------------------------------------------------------
    def _make_publishers(self) -> None:
        depth = int(self.cfg["qos_depth"])
        # topic_qos: swing requests TRANSIENT_LOCAL (for a controller that (re)starts during
        # a hold, and a recorder that matches late), the rest VOLATILE; markers (~11 KB
        # each) at most MARKERS_DEPTH deep (docs/reliability.md). Events, strides,
        # diagnostics and /clock keep ``depth`` too (the writer's history is its repair
        # window); /clock stays compatible with rclpy's best-effort depth-1 time-source
        # subscriber
        markers = stream_qos(min(depth, MARKERS_DEPTH))
        self._pubs: dict[str, Publisher] = {}
        for topic, kind in io.SIMULATOR_TOPICS.items():
            qos = markers if topic == io.MARKERS else topic_qos(topic, depth)
            pub = self.create_publisher(MESSAGE_CLASSES[kind], topic, qos)
            self._pubs[topic] = pub
            self.published[pub.topic_name] = 0

    def _publish(self, topic: str, msg: object) -> None:
        """Publish on one of this node's topics and count it (``self.published``)."""
        pub = self._pubs[topic]
        pub.publish(msg)
        self.published[pub.topic_name] += 1

    def _solve(self, params: WalkerParams):
        """The periodic solution for ``params`` (from the current one if there is one)."""
        return find_periodic(params, guess=None if self.periodic is None else self.periodic.xc)

    def _start_walker(self, params: WalkerParams, cfg: Mapping[str, Value], t: float = 0.0):
        """(Walker, PeriodicSolution | None) at the start section for ``params``/``cfg``."""
        heading = math.radians(float(cfg["start_heading_deg"]))
        solution = None
        if cfg["start"] == "periodic":
            if self.periodic is not None and self.periodic.params == params:
                solution = self.periodic
            else:
                try:
                    solution = self._solve(params)
                except NoSolutionError as exc:
                    raise StartupError(f"start = periodic: no periodic gait for this walker: "
                                       f"{exc}") from exc
            xc = solution.xc
        else:
            xc = np.asarray(cfg["start_xc"], dtype=float)
        try:
            walker = Walker.from_xc(params, xc, heading=heading, t=t)
        except (ValueError, ParameterError) as exc:
            raise StartupError(f"start_xc = {list(xc)} refused: {exc}") from exc
        return walker, solution

    def _noise_hook(self):
        """The session's swing hook for the noise parameter block (None without noise): a
        fresh :class:`~bslip_ros.analysis.noise.LegNoise` from ``noise_seed`` at every
        start, so a start (and ~/reset) walks the same path for a seed."""
        from bslip_ros.analysis.noise import LegNoise, NoiseError, NoiseSpec

        c = self.noise_cfg
        try:
            spec = NoiseSpec(
                sigma={"k": float(c["noise_k"]), "alpha": math.radians(c["noise_alpha_deg"]),
                       "beta": math.radians(c["noise_beta_deg"]), "l0": float(c["noise_l0"])},
                kind=str(c["noise_kind"]), corr_length=float(c["noise_corr_length"]),
                hurst=float(c["noise_hurst"]))
        except NoiseError as exc:
            raise StartupError(f"noise parameters: {exc}") from exc
        return LegNoise(spec, int(c["noise_seed"])).apply if spec.active else None

    def _start(self, t: float = 0.0) -> None:
        walker, solution = self._start_walker(self.walker_params, self.cfg, t)
        hook = self._noise_hook()
        if solution is not None:
            self.periodic = solution
            self.get_logger().info(
                f"periodic solution x_c = {np.array2string(solution.xc, precision=10)} "
                f"(residual {solution.residual:.1e}, max |eigenvalue| "
                f"{solution.max_abs_eigenvalue:.4f})")
        policy, fallback = self._policies()
        if self.session is None:
            self.session = WalkSession(walker, policy=policy, fallback=fallback,
                                       dt_out=1.0 / float(self.cfg["publish_rate"]),
                                       max_strides=int(self.cfg["max_strides"]),
                                       swing_hook=hook)
            records = self.session.advance()
        else:
            self.session.policy, self.session.fallback = policy, fallback
            self.session.swing_hook = hook
            records = self.session.reset(walker)
        self._queue.clear()
        self._queue.extend(records)
        self.failed = False
        self._ended = None
        self.reason = ""
        self._anchor = None
        self._hold = Hold.NONE  # (a reset ends any hold)
        if int(self.cfg["wait_for_subscribers"]) > 0 or bool(self.cfg["wait_for_all_topics"]):
            self._begin_hold(Hold.SUBSCRIBERS)
            self._subscribers_seen: float | None = None
            self._matched: tuple[int, ...] = ()  # subscriber count per publisher, and since
            self._matched_since = 0.0
        self._feet_now = {leg: p.copy() for leg, p in walker.feet.items()}
        self._publish_diagnostics()

    def _policies(self):
        """(in-process policy or None, fallback): leg_placement bo / wo answer the swing
        requests in-process (external: None); the fallback is the walker's ``policy``."""
        psi0 = math.radians(float(self._walker_values["psi0_deg"]))
        placement = str(self.cfg["leg_placement"])
        fallback = policy_from_name(str(self._walker_values["policy"]), psi0)
        return (None if placement == "external" else policy_from_name(placement, psi0)), fallback

    def _set_policies(self) -> None:
        self.session.policy, self.session.fallback = self._policies()

    def _make_timer(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self.destroy_timer(self._timer)
        rtf = float(self.cfg["real_time_factor"])
        rate = float(self.cfg["publish_rate"])
        period = 1e-4 if rtf == 0.0 else max(MIN_TICK, 1.0 / (rate * rtf))
        self._timer = self.create_timer(period, self._tick, clock=self._steady)

    @property
    def state(self) -> SessionState:
        """The walk's state as published so far: DONE / FAILED once that record went out
        (the session itself may have run a phase ahead of the publications)."""
        if self._ended is not None:
            return self._ended
        state = self.session.state
        return SessionState.WALKING if state in (SessionState.DONE, SessionState.FAILED) \
            else state

    # --- placements ---------------------------------------------------------------------------
    def _on_placement(self, leg: int, msg: Vector3Stamped) -> None:
        u = m.xyz(msg.vector)
        self.inbox.put(leg, Answer(m.ns_of(msg.header.stamp), tuple(float(c) for c in u),
                                   msg.header.frame_id))

    def _answer_request(self) -> bool:
        """Answer the open request (the session is AWAITING_PLACEMENT); False: holding."""
        session = self.session
        request = session.request
        if session.policy is not None:  # switched to an in-process policy meanwhile
            session.apply_policy()
        else:
            ns = self._request_ns
            answer = self.inbox.take(request.leg, ns, bool(self.cfg["lockstep"]))
            if answer is None:
                self._holding_for(request, ns)
                return False
            refusals = session.refusals
            session.answer(answer.direction, answer.frame)
            if session.refusals != refusals:
                self.inbox.forget_latest(request.leg)
        self._end_hold()
        self._anchor = None
        return True

    def _holding_for(self, request: SwingRequest, ns: int) -> None:
        """A missing placement: report once after command_timeout (precisely why)."""
        if self._hold is not Hold.PLACEMENT:
            self._begin_hold(Hold.PLACEMENT)
        timeout = float(self.cfg["command_timeout"])
        if self._hold_reported or time.monotonic() - self._hold_since < timeout:
            return
        self._hold_reported = True
        self.reason = (f"no placement for leg {request.leg} within {timeout:g} s of its swing "
                       f"request (model time t = {request.t:.4f} s); holding: "
                       f"{self.inbox.diagnose(request.leg, ns)}")
        self.get_logger().error(self.reason)
        self._publish_diagnostics()

    # --- holds --------------------------------------------------------------------------------
    def _begin_hold(self, hold: Hold) -> None:
        self._hold, self._hold_since, self._hold_reported = hold, time.monotonic(), False
        if hold is Hold.SUBSCRIBERS:
            self._hold_reported = True
            self.reason = "waiting: " + (self._missing_subscribers() or "subscribers settling")
            self.get_logger().info(self.reason)

    def _end_hold(self) -> None:
        hold, self._hold = self._hold, Hold.NONE
        if hold is Hold.NONE or not self._hold_reported:
            return
        waited = time.monotonic() - self._hold_since
        if hold is Hold.SUBSCRIBERS:
            self.get_logger().info(f"subscribers matched after {waited:.2f} s: walking")
        else:
            self.get_logger().info(f"placement received after {waited:.2f} s of holding: "
                                   "walking on")
        self.reason = ""
        self._publish_diagnostics()

    def _missing_subscribers(self) -> str:
        """Why the start is still held ("" = not held): odom short of ``wait_for_subscribers``
        subscribers, or (``wait_for_all_topics``) the topics nobody subscribes to yet."""
        wanted = int(self.cfg["wait_for_subscribers"])
        have = self._pubs[io.ODOM].get_subscription_count()
        if have < wanted:
            return f"odom has {have} of {wanted} subscribers"
        if self.cfg["wait_for_all_topics"]:
            lonely = [p.topic_name for p in self._pubs.values()
                      if p.get_subscription_count() == 0]
            if lonely:
                return "no subscriber yet on " + ", ".join(lonely)
        return ""

    def _subscribers_ready(self) -> bool:
        if self._missing_subscribers():
            return False
        now = time.monotonic()
        matched = tuple(p.get_subscription_count() for p in self._pubs.values())
        if self._subscribers_seen is None:  # then a moment for their other endpoints
            self._subscribers_seen = now
        if matched != self._matched:
            self._matched, self._matched_since = matched, now
        return (now - self._matched_since >= SUBSCRIBER_SETTLE
                or now - self._subscribers_seen >= SUBSCRIBER_SETTLE_MAX)

    # --- the loop -----------------------------------------------------------------------------
    def _tick(self) -> None:
        if self.finished:
            return
        if self._hold is Hold.SUBSCRIBERS:
            if not self._subscribers_ready():
                return
            # the diagnostics at the end of the hold are the first message everybody
            # matched gets (a recorder can tell what it missed before: published /odom = 0)
            self._end_hold()
        rtf = float(self.cfg["real_time_factor"])
        budget_end = time.monotonic() + FREE_RUN_SLICE
        batch = int(self.cfg["free_run_batch"])
        session = self.session
        while not self.finished:
            if not self._queue:
                if session.state is SessionState.AWAITING_PLACEMENT:
                    if not self._answer_request():
                        return
                elif session.state is not SessionState.WALKING:
                    return
                self._queue.extend(session.advance())
                continue
            item = self._queue[0]
            if rtf > 0.0:
                now = time.monotonic()
                if self._anchor is None:
                    self._anchor = (now, item.t)
                target = self._anchor[1] + rtf * (now - self._anchor[0])
                if target - item.t > MAX_LAG * max(1.0, rtf):  # fell behind: don't burst
                    self._anchor = (now, item.t)
                    target = item.t
                if item.t > target:
                    return
            elif batch <= 0 or time.monotonic() > budget_end:
                return
            self._queue.popleft()
            self._emit(item)
            if isinstance(item, Sample):
                batch -= 1

    def _ns(self, t: float) -> int:
        return m.stamp_ns(t, float(self.cfg["time_offset"]))

    def _emit(self, record) -> None:
        """Publish one session record."""
        if isinstance(record, Sample):
            self._publish_sample(record)
        elif isinstance(record, EventRecord):
            ns = self._ns(record.t)
            if record.kind is EventKind.TOUCHDOWN:
                self._publish(io.touchdown_topic(record.leg),
                              m.point_stamped(ns, record.point, self.frame))
                self._footholds.append((record.leg, record.point.copy()))
                self._feet_now = {**self._feet_now, record.leg: record.point.copy()}
            else:
                self._publish(io.takeoff_topic(record.leg),
                              m.point_stamped(ns, record.point, self.frame))
                self._feet_now = {k: p for k, p in self._feet_now.items() if k != record.leg}
        elif isinstance(record, StrideRecord):
            msg = m.com_pose(self._ns(record.t), record.y, self.frame)
            self.stride_poses.append(msg)
            self._publish(io.STRIDE, msg)
            self._strides = record.index
            if record.index > 0:
                self.section_xc.append(record.xc)
            if self.session.state is SessionState.DONE and not self._queue:
                self._done(record)
        elif isinstance(record, SwingRequest):
            # the answer must carry this stamp, even if time_offset changes meanwhile
            self._request_ns = self._ns(record.t)
            self._publish(io.swing_topic(record.leg),
                          m.odometry(self._request_ns, record.y, self.frame))
        elif isinstance(record, Refusal):
            used = "nothing valid" if record.used is None else f"the {record.used.value} one"
            text = (f"placement for leg {record.leg} (request t = {record.t:.4f} s, frame "
                    f"{record.frame!r}, direction {list(record.direction)}) refused: "
                    f"{record.reason}; used {used}")
            self.get_logger().warning(text)
            self._diag(DiagnosticStatus.WARN, text)
        elif isinstance(record, FailureRecord):
            self._fail(record)

    def _publish_sample(self, sample: Sample) -> None:
        ns = self._ns(sample.t)
        if ns <= self._last_ns:
            return  # an event instant that rounds onto the previous grid sample
        self._last_ns, self._last_t = ns, sample.t
        msgs = self._msgs
        msgs.fill(ns, sample.y, sample.forces)
        if self.cfg["publish_clock"]:
            self._publish(io.CLOCK, msgs.clock)
        self._publish(io.ODOM, msgs.odom)
        self._publish(io.COM_POSE, msgs.pose)
        for leg in io.LEGS:
            self._publish(io.wrench_topic(leg), msgs.wrench[leg])
        rate = float(self.cfg["markers_rate"])
        if rate > 0.0 and (sample.t >= self._next_marker_t or sample.last):
            self._next_marker_t = sample.t + 1.0 / rate
            self._trail.append(sample.y[:3].copy())
            self._publish(io.MARKERS, m.walker_markers(
                ns, sample.y, sample.feet, list(self._footholds), list(self._trail), self.frame))

    def _done(self, record: StrideRecord) -> None:
        limit = int(self.cfg["max_strides"])
        self.reason = f"max_strides = {limit} reached at t = {record.t:.4f} s"
        self._ended = SessionState.DONE
        self.get_logger().info(f"done: {self.reason}")
        self._publish_diagnostics()
        if self.cfg["shutdown_on_done"]:
            self.finished = True

    def _fail(self, failure: FailureRecord) -> None:
        self.reason = str(failure)
        self._ended = SessionState.FAILED
        self.get_logger().error(f"walker failed: {self.reason}; stepping stopped")
        self._queue.clear()
        self._publish_diagnostics()
        self.failed = True
        if self.cfg["shutdown_on_done"]:
            self.finished = True  # the runner exits with EXIT_WALK_FAILED and the reason

    def destroy_node(self) -> None:
        """Print the publication counts (one JSON line on stderr) and whether every reliable
        subscriber acknowledged them (``all_acked``, set by the runner's linger; ``None`` if
        it did not run), then destroy the node."""
        print(f"[{self.get_name()}] published per topic: "
              f"{json.dumps(self.published, sort_keys=True)}", file=sys.stderr, flush=True)
        print(f"[{self.get_name()}] all acknowledged: "
              f"{json.dumps(self.all_acked)}", file=sys.stderr, flush=True)
        super().destroy_node()

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response):
        t = self.session.t
        cfg = current(self, SIMULATOR_SPECS)
        try:
            _walker, solution = self._start_walker(self.walker_params, cfg, t)
        except StartupError as exc:
            response.success, response.message = False, str(exc)
            return response
        self.cfg = cfg
        self.periodic = solution or self.periodic
        self._start(t)
        response.success = True
        response.message = f"reset to the start state at model time t = {t:.4f} s"
        return response

    # --- diagnostics --------------------------------------------------------------------------
    def _state_label(self) -> str:
        return self._hold.value if self._hold is not Hold.NONE else self.state.value

    def _diag(self, level: bytes, message: str) -> None:
        session = self.session
        status = DiagnosticStatus(
            level=level, name=f"{self.get_fully_qualified_name()}: walker", message=message,
            hardware_id="bslip_ros", values=[
                KeyValue(key="state", value=self._state_label()),
                KeyValue(key="model_time", value=f"{self._last_t:.6f}"),
                KeyValue(key="strides", value=str(self._strides)),
                KeyValue(key="leg_placement", value=str(self.cfg["leg_placement"])),
                KeyValue(key="requests", value=str(session.requests)),
                KeyValue(key="refusals", value=str(session.refusals)),
                KeyValue(key="reason", value=self.reason),
            ] + [
                # "published <topic>": messages so far, this diagnostics message included
                KeyValue(key=f"published {name}",
                         value=str(n + (name == self._pubs[io.DIAGNOSTICS].topic_name)))
                for name, n in sorted(self.published.items())
            ])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = m.time_msg(max(self._last_ns, self._ns(self._last_t)))
        self._publish(io.DIAGNOSTICS, msg)

    def _publish_diagnostics(self) -> None:
        state = self.state
        if state is SessionState.FAILED:
            self._diag(DiagnosticStatus.ERROR, f"walker failed: {self.reason}")
        elif self._hold is Hold.PLACEMENT and self._hold_reported:
            request = self.session.request
            self.reason = (self.reason.split("; holding:")[0] + "; holding: "
                           + self.inbox.diagnose(request.leg, self._request_ns))
            self._diag(DiagnosticStatus.ERROR, self.reason)
        elif state is SessionState.DONE:
            self._diag(DiagnosticStatus.OK, f"done: {self.reason}")
        elif self._hold is Hold.SUBSCRIBERS:
            self._diag(DiagnosticStatus.OK, "waiting: " + (self._missing_subscribers()
                                                           or "subscribers settling"))
        else:
            self._diag(DiagnosticStatus.OK, f"walking, {self._strides} strides")


def main(args: list[str] | None = None) -> int:
    """``bslip-simulator`` / ``ros2 run bslip_ros simulator``; the exit status is
    EXIT_WALK_FAILED (:mod:`bslip_ros.exit_codes`) with the reason on stderr when the walk
    failed under ``shutdown_on_done``."""
    return run_nodes([SimulatorNode], PROG, args, description=__doc__.split("\n\n")[0])


if __name__ == "__main__":
    sys.exit(main())
