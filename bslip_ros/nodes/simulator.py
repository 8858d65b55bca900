"""Simulator node: the 3D BSLIP walker advanced by the core, published on standard topics.

The node holds one :class:`bslip_ros.model.Walker` and advances it phase by phase
(``Walker.run_phase``): events (touchdown, takeoff) are located by the core's integrator, not
by the publishing rate; ``publish_rate`` only sets the sampling grid of the published state
(multiples of ``1/publish_rate`` in model time, plus every event instant).

Published (names relative, so a namespace can hold several walkers; frame ``world``):

- ``odom`` (nav_msgs/Odometry): CoM position + velocity, child frame ``com`` with identity
  orientation, so the twist is world-aligned;
- ``com_pose`` (geometry_msgs/PoseStamped): CoM, yaw = heading of the horizontal velocity;
- ``leg1/wrench``, ``leg2/wrench`` (geometry_msgs/WrenchStamped): force of the leg on the CoM
  (= ground reaction force, N); zero in swing;
- ``leg1/touchdown``, ``leg2/touchdown``, ``leg1/takeoff``, ``leg2/takeoff``
  (geometry_msgs/PointStamped): the contact point, stamped at the event time;
- ``stride`` (geometry_msgs/PoseStamped): CoM and heading at every stride start (takeoff of
  leg 2), and at the start state;
- ``markers`` (visualization_msgs/MarkerArray): CoM, legs, footholds, trail;
- ``diagnostics`` (diagnostic_msgs/DiagnosticArray): state, model time, strides, failures;
- ``/clock`` (rosgraph_msgs/Clock): model time, when ``publish_clock`` is true.

Stamps: ``header.stamp`` of every message = model time + ``time_offset`` (s, default 0: the
walk starts at stamp 0). The state at an event instant is always published as a sample, so
``odom`` holds the exact touchdown / takeoff states.

Leg placement (``leg_placement``): ``bo`` / ``wo`` place each touchdown in-process with the
core's ``BO()`` / ``WO(psi0)``; ``external`` takes the leg direction from ``leg1/command``,
``leg2/command`` (geometry_msgs/Vector3Stamped, unit CoM -> foot, frame ``world`` or empty).

- ``lockstep: true``: at each touchdown the node publishes the touchdown-instant ``odom``
  (stamp = event time) and waits for a command of that leg whose ``header.stamp`` equals it
  exactly. A simulator + external controller run is then the offline stride map.
- ``lockstep: false``: the latest command received for that leg is used (real-time
  prototyping); before the first command arrives the node waits as in lockstep.
- Waiting never hangs silently: after ``command_timeout`` (wall s) it reports
  ``no command for leg N within X s`` (log + diagnostics, ERROR), holds, and re-publishes the
  touchdown ``odom`` every ``command_timeout`` so a restarted controller can answer; it
  continues as soon as a command arrives (diagnostic back to OK).

A walker that fails (fall, flight, no touchdown) is reported with reason and model time (log
+ diagnostics ERROR) and stepping stops; the node stays alive (``~/reset`` restarts it from
the start state). Non-finite samples are never published.

Parameter updates at run time are validated (refused with a reason, previous values kept).
Walker parameters take effect at the next stride start (the walker continues from its state
with the new legs); ``leg_placement``, ``lockstep``, ``policy``, ``psi0_deg`` at the next
touchdown; ``publish_rate`` at the next phase; ``real_time_factor`` at once; ``start``,
``start_xc``, ``start_heading_deg`` and ``energy`` at the next ``~/reset``.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections import OrderedDict, deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, PoseStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from bslip_ros.model import (
    BO,
    WO,
    NoSolutionError,
    ParameterError,
    Walker,
    WalkerParams,
    find_periodic,
    state_to_xc,
)
from bslip_ros.nodes import messages as m
from bslip_ros.nodes.parameters import Value, current, declare_node_parameters
from bslip_ros.nodes.runner import StartupError, run_nodes
from bslip_ros.nodes.walker_params import WALKER_SPECS, walker_from_values
from bslip_ros.spec.nodes import SIMULATOR_PARAMS

SIMULATOR_SPECS = SIMULATOR_PARAMS  # declared in bslip_ros.spec.nodes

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
#: commands remembered per leg for stamp matching
COMMAND_MEMORY = 256


@dataclass
class _Item:
    """A queued publication at model time ``t``."""

    t: float
    kind: str  # "sample" | "takeoff" | "touchdown" | "failure"
    data: Any = None


@dataclass
class _Wait:
    """A touchdown waiting for an external command."""

    leg: int
    t: float
    ns: int
    y: np.ndarray
    since: float = field(default_factory=time.monotonic)
    next_report: float = 0.0
    reported: bool = False


class SimulatorNode(Node):
    """The walker simulator (see module docstring)."""

    def __init__(self, node_name: str = "bslip_simulator", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        values = declare_node_parameters(self, "bslip_simulator", self._check_update)
        self._walker_values = {p.name: values[p.name] for p in WALKER_SPECS}
        self.walker_params = walker_from_values(self._walker_values)
        self.cfg: dict[str, Value] = {p.name: values[p.name] for p in SIMULATOR_SPECS}
        #: the process should end (shutdown_on_done after max_strides or a failure) ...
        self.finished = False
        #: ... because the walk failed (the runner then exits with status 3)
        self.failed = False
        self.state = "idle"
        #: every reliable subscriber acknowledged everything (set by the runner's linger;
        #: None if it did not run)
        self.all_acked: bool | None = None
        self.reason = ""
        self.strides = 0
        self.stride_poses: deque[PoseStamped] = deque(maxlen=100_000)
        #: x_c at every completed stride's section (the start excluded)
        self.section_xc: deque[np.ndarray] = deque(maxlen=100_000)
        self.periodic = None  # PeriodicSolution of the start, when start = periodic
        self._queue: deque[_Item] = deque()
        self._wait: _Wait | None = None
        self._walker: Walker | None = None
        self._pending_params: WalkerParams | None = None
        self._commands: dict[int, OrderedDict[int, np.ndarray]] = {1: OrderedDict(),
                                                                   2: OrderedDict()}
        self._latest: dict[int, np.ndarray | None] = {1: None, 2: None}
        self._anchor: tuple[float, float] | None = None  # (wall, model t)
        self._next_marker_t = -math.inf
        self._trail: deque[np.ndarray] = deque(maxlen=max(1, int(self.cfg["trail_length"])))
        self._footholds: deque[tuple[int, np.ndarray]] = deque(maxlen=12)
        self._feet_now: dict[int, np.ndarray] = {}
        self._last_ns = 0

        frame = str(self.cfg["frame_id"])
        self.frame = frame
        self._msgs = m.StateMessages(frame)
        stream = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(self.cfg["qos_depth"]),
                            reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.VOLATILE)
        # events, strides, diagnostics and /clock use ``stream`` too (the writer's history is
        # its repair window); markers (~11 KB each) at most MARKERS_DEPTH: 33 s of markers in
        # real time, ~1.7 s when free-running 20x (depth 100 lost 5 of 169 to a test probe
        # lagging under 2x CPU overload; depth 10 lost markers in the 10-min soak)
        markers = QoSProfile(history=HistoryPolicy.KEEP_LAST,
                             depth=min(int(self.cfg["qos_depth"]), MARKERS_DEPTH),
                             reliability=ReliabilityPolicy.RELIABLE)
        self.pub_odom = self.create_publisher(Odometry, "odom", stream)
        self.pub_pose = self.create_publisher(PoseStamped, "com_pose", stream)
        self.pub_wrench = {leg: self.create_publisher(WrenchStamped, f"leg{leg}/wrench", stream)
                           for leg in (1, 2)}
        self.pub_td = {leg: self.create_publisher(PointStamped, f"leg{leg}/touchdown", stream)
                       for leg in (1, 2)}
        self.pub_to = {leg: self.create_publisher(PointStamped, f"leg{leg}/takeoff", stream)
                       for leg in (1, 2)}
        self.pub_stride = self.create_publisher(PoseStamped, "stride", stream)
        self.pub_markers = self.create_publisher(MarkerArray, "markers", markers)
        self.pub_diag = self.create_publisher(DiagnosticArray, "diagnostics", stream)
        # /clock: reliable with the streaming depth, so a reliable recorder gets every tick;
        # still compatible with rclpy's best-effort depth-1 time-source subscriber
        self.pub_clock = self.create_publisher(ClockMsg, "/clock", stream)
        cmd_qos = QoSProfile(depth=64, reliability=ReliabilityPolicy.RELIABLE)
        for leg in (1, 2):
            self.create_subscription(Vector3Stamped, f"leg{leg}/command",
                                     lambda msg, leg=leg: self._on_command(leg, msg), cmd_qos)
        self.create_service(Trigger, "~/reset", self._on_reset)
        #: messages published per topic (absolute name): the reference for "published =
        #: recorded" checks; in every diagnostics message and printed at exit
        self.published: dict[str, int] = {}
        self._count_publications()

        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = None
        self._make_timer()
        self._diag_timer = self.create_timer(float(self.cfg["diagnostics_period"]),
                                             self._publish_diagnostics, clock=self._steady)

        self._start()  # StartupError if the start state cannot be made
        self.add_post_set_parameters_callback(self._after_set)

    # --- configuration --------------------------------------------------------------------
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

    def _start(self, t: float = 0.0) -> None:
        walker, solution = self._start_walker(self.walker_params, self.cfg, t)
        if solution is not None:
            self.periodic = solution
            self.get_logger().info(
                f"periodic solution x_c = {np.array2string(solution.xc, precision=10)} "
                f"(residual {solution.residual:.1e}, max |eigenvalue| "
                f"{solution.max_abs_eigenvalue:.4f})")
        self._walker = walker
        self._queue.clear()
        self._wait = None
        self._pending_params = None
        self.strides = 0
        self.state = "running"
        self.failed = False
        self.reason = ""
        self._anchor = None
        self._last_ns = 0
        self._hold_for_subscribers = (int(self.cfg["wait_for_subscribers"]) > 0
                                      or bool(self.cfg["wait_for_all_topics"]))
        self._subscribers_seen: float | None = None
        self._matched: tuple[int, ...] = ()  # subscriber count per publisher, and since when
        self._matched_since = 0.0
        self._feet_now = {leg: p.copy() for leg, p in walker.feet.items()}
        forces = walker.forces()
        self._queue.append(_Item(walker.t, "sample", (walker.y.copy(), forces, True)))
        self._queue.append(_Item(walker.t, "stride", walker.y.copy()))
        self._publish_diagnostics()

    def _solve(self, params: WalkerParams):
        """The periodic solution for ``params`` (from the current one if there is one)."""
        return find_periodic(params, guess=None if self.periodic is None else self.periodic.xc)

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
        return None

    def _after_set(self, params: list[Parameter]) -> None:
        names = {p.name for p in params}
        if names & {s.name for s in WALKER_SPECS}:
            self._walker_values = current(self, WALKER_SPECS)
            new = walker_from_values(self._walker_values)
            if new != self.walker_params:
                self.walker_params = new
                self._pending_params = new
                self.get_logger().info("walker parameters changed: applied at the next "
                                       "stride start")
        if names & {s.name for s in SIMULATOR_SPECS}:
            self.cfg = current(self, SIMULATOR_SPECS)
            if names & {"real_time_factor", "publish_rate"}:
                self._anchor = None
                self._make_timer()
            limit = int(self.cfg["max_strides"])
            if self.state == "done" and (limit == 0 or limit > self.strides):
                self.state, self.reason, self._anchor = "running", "", None  # walk on
                self.get_logger().info(f"max_strides = {limit}: walking on")

    def _make_timer(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self.destroy_timer(self._timer)
        rtf = float(self.cfg["real_time_factor"])
        rate = float(self.cfg["publish_rate"])
        period = 1e-4 if rtf == 0.0 else max(MIN_TICK, 1.0 / (rate * rtf))
        self._timer = self.create_timer(period, self._tick, clock=self._steady)

    # --- commands ---------------------------------------------------------------------------
    def _on_command(self, leg: int, msg: Vector3Stamped) -> None:
        u = m.xyz(msg.vector)
        if msg.header.frame_id not in ("", self.frame):
            self.get_logger().warning(
                f"leg{leg}/command ignored: frame_id {msg.header.frame_id!r}, expected "
                f"{self.frame!r}", throttle_duration_sec=5.0)
            return
        if not np.all(np.isfinite(u)) or not np.linalg.norm(u) > 0.0:
            self.get_logger().warning(f"leg{leg}/command ignored: not a finite non-zero "
                                      f"vector {u.tolist()}", throttle_duration_sec=5.0)
            return
        memory = self._commands[leg]
        memory[m.ns_of(msg.header.stamp)] = u
        while len(memory) > COMMAND_MEMORY:
            memory.popitem(last=False)
        self._latest[leg] = u

    # --- the loop -------------------------------------------------------------------------
    def _missing_subscribers(self) -> str:
        """Why the start is still held ("" = not held): odom short of ``wait_for_subscribers``
        subscribers, or (``wait_for_all_topics``) the topics nobody subscribes to yet."""
        wanted = int(self.cfg["wait_for_subscribers"])
        have = self.pub_odom.get_subscription_count()
        if have < wanted:
            return f"odom has {have} of {wanted} subscribers"
        if self.cfg["wait_for_all_topics"]:
            lonely = [p.topic_name for p in self.publishers
                      if p.topic_name not in ("/rosout", "/parameter_events")
                      and p.get_subscription_count() == 0]
            if lonely:
                return "no subscriber yet on " + ", ".join(lonely)
        return ""

    def _tick(self) -> None:
        if self.state != "running":
            return
        if self._hold_for_subscribers:
            if self._missing_subscribers():
                return
            now = time.monotonic()
            matched = tuple(p.get_subscription_count() for p in self.publishers)
            if self._subscribers_seen is None:  # then a moment for their other endpoints
                self._subscribers_seen = now
            if matched != self._matched:
                self._matched, self._matched_since = matched, now
            if (now - self._matched_since < SUBSCRIBER_SETTLE
                    and now - self._subscribers_seen < SUBSCRIBER_SETTLE_MAX):
                return
            self._hold_for_subscribers = False
            # the first message after the hold: everything from here on reaches the matched
            # subscribers (a recorder can tell what it missed before: published /odom = 0)
            self._publish_diagnostics()
        rtf = float(self.cfg["real_time_factor"])
        now = time.monotonic()
        budget_end = now + FREE_RUN_SLICE
        batch = int(self.cfg["free_run_batch"])
        while self.state == "running":
            if self._wait is not None:
                if not self._try_external_touchdown():
                    return
                continue
            if not self._queue:
                self._run_phase()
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
            self._publish_item(item)
            if item.kind == "sample":
                batch -= 1

    def _run_phase(self) -> None:
        walker = self._walker
        dt = 1.0 / float(self.cfg["publish_rate"])
        feet = {leg: p.copy() for leg, p in walker.feet.items()}
        phase = walker.run_phase(dt_out=dt)
        self._feet_now = feet
        n = len(phase.t)
        for i in range(n):
            y, f = phase.y[i], phase.forces[i]
            if not (np.all(np.isfinite(y)) and np.all(np.isfinite(f))):
                self._queue.append(_Item(float(phase.t[i]), "failure",
                                         ("numerical", float(phase.t[i]),
                                          "non-finite state from the integrator")))
                return
            self._queue.append(_Item(float(phase.t[i]), "sample", (y, f, i == n - 1)))
        if phase.failure is not None:
            fail = phase.failure
            self._queue.append(_Item(fail.t, "failure", (fail.reason, fail.t, fail.detail)))
        elif phase.event.kind == "touchdown":
            self._queue.append(_Item(phase.event.t, "touchdown", phase.event))
        else:
            self._queue.append(_Item(phase.event.t, "takeoff", phase.event))

    def _ns(self, t: float) -> int:
        return m.stamp_ns(t, float(self.cfg["time_offset"]))

    def _publish_item(self, item: _Item) -> None:
        if item.kind == "sample":
            y, forces, force_markers = item.data
            self._publish_sample(item.t, y, forces, force_markers)
        elif item.kind == "touchdown":
            self._touchdown(item.data)
        elif item.kind == "takeoff":
            ev = item.data
            ns = self._ns(ev.t)
            self.pub_to[ev.leg].publish(m.point_stamped(ns, ev.point, self.frame))
            if ev.leg == 2:
                self.strides += 1
                self._section(ev.y)
        elif item.kind == "stride":
            self._publish_stride(item.t, item.data)
        elif item.kind == "failure":
            reason, t, detail = item.data
            self._fail(reason, t, detail)

    def _publish_sample(self, t: float, y: np.ndarray, forces: np.ndarray,
                        force_markers: bool = False) -> None:
        ns = self._ns(t)
        if ns <= self._last_ns and self._last_ns:
            return  # an event instant that rounds onto the previous grid sample
        self._last_ns = ns
        msgs = self._msgs
        msgs.fill(ns, y, forces)
        if self.cfg["publish_clock"]:
            self.pub_clock.publish(msgs.clock)
        self.pub_odom.publish(msgs.odom)
        self.pub_pose.publish(msgs.pose)
        for leg in (1, 2):
            self.pub_wrench[leg].publish(msgs.wrench[leg])
        rate = float(self.cfg["markers_rate"])
        if rate > 0.0 and (t >= self._next_marker_t or force_markers):
            self._next_marker_t = t + 1.0 / rate
            self._trail.append(y[:3].copy())
            self.pub_markers.publish(m.walker_markers(
                ns, y, self._feet_now, list(self._footholds), list(self._trail), self.frame))

    def _publish_stride(self, t: float, y: np.ndarray) -> None:
        msg = m.com_pose(self._ns(t), y, self.frame)
        self.stride_poses.append(msg)
        self.pub_stride.publish(msg)

    def _section(self, y: np.ndarray) -> None:
        """Takeoff of leg 2: a stride is complete; the walker is at the section."""
        self._publish_stride(self._walker.t, y)
        self.section_xc.append(state_to_xc(y, self._walker.feet[1]))
        limit = int(self.cfg["max_strides"])
        if self._pending_params is not None:
            w = self._walker
            self._walker = Walker(self._pending_params, w.y, w.feet, t=w.t)
            self._pending_params = None
            self.get_logger().info(f"new walker parameters in effect at t = {w.t:.4f} s")
        if limit and self.strides >= limit:
            self.state = "done"
            self.reason = f"max_strides = {limit} reached at t = {self._walker.t:.4f} s"
            self.get_logger().info(f"done: {self.reason}")
            self._publish_diagnostics()
            if self.cfg["shutdown_on_done"]:
                self.finished = True

    def _touchdown(self, event) -> None:
        placement = str(self.cfg["leg_placement"])
        if placement == "external":
            self._wait = _Wait(event.leg, event.t, self._ns(event.t), event.y.copy())
            self._wait.next_report = self._wait.since + float(self.cfg["command_timeout"])
            return
        values = self._walker_values
        policy = WO(math.radians(float(values["psi0_deg"]))) if placement == "wo" else BO()
        self._placed(self._walker.touchdown_with(policy))

    def _placed(self, ev) -> None:
        self.pub_td[ev.leg].publish(m.point_stamped(self._ns(ev.t), ev.point, self.frame))
        self._footholds.append((ev.leg, ev.point.copy()))
        self._feet_now = {leg: p.copy() for leg, p in self._walker.feet.items()}

    def _try_external_touchdown(self) -> bool:
        """Touch down with the awaited command if it is there; else report/republish."""
        wait = self._wait
        placement = str(self.cfg["leg_placement"])
        if placement != "external":  # switched to an in-process policy while waiting
            psi0 = math.radians(float(self._walker_values["psi0_deg"]))
            u = (WO(psi0) if placement == "wo" else BO())(
                wait.leg, wait.y[:3].copy(), wait.y[3:].copy(), wait.t, self._walker.params)
        elif self.cfg["lockstep"]:
            u = self._commands[wait.leg].pop(wait.ns, None)
        else:
            u = self._latest[wait.leg]
        if u is not None:
            try:
                ev = self._walker.touchdown(u)
            except ValueError as exc:
                self._latest[wait.leg] = None
                self._diag(DiagnosticStatus.WARN, f"command for leg {wait.leg} refused: {exc}")
                self.get_logger().warning(f"command for leg {wait.leg} at t = {wait.t:.4f} s "
                                          f"refused: {exc}")
                return False
            waited = time.monotonic() - wait.since
            self._wait = None
            self._anchor = None
            self._placed(ev)
            if wait.reported:
                self.get_logger().info(f"command for leg {wait.leg} received after "
                                       f"{waited:.2f} s; continuing")
                self.reason = ""
                self._publish_diagnostics()
            return True
        now = time.monotonic()
        if now >= wait.next_report:
            timeout = float(self.cfg["command_timeout"])
            wait.reported = True
            wait.next_report = now + timeout
            self.reason = (f"no command for leg {wait.leg} within {timeout:g} s (touchdown at "
                           f"model time t = {wait.t:.4f} s); holding")
            self.get_logger().error(self.reason, throttle_duration_sec=10.0)
            self._publish_diagnostics()
            # let a (re)started controller answer: the touchdown state again, same stamp
            self.pub_odom.publish(m.odometry(wait.ns, wait.y, self.frame))
        return False

    def _fail(self, reason: str, t: float, detail: str) -> None:
        self.state = "failed"
        self.reason = f"{reason} at t = {t:.4f} s" + (f": {detail}" if detail else "")
        self.get_logger().error(f"walker failed: {self.reason}; stepping stopped")
        self.failed = True
        if self.cfg["shutdown_on_done"]:
            self.finished = True  # the runner exits with EXIT_WALK_FAILED and the reason
        self._queue.clear()
        self._publish_diagnostics()

    def _count_publications(self) -> None:
        """Wrap each of this node's publishers so that ``self.published`` counts its messages."""
        for pub in self.publishers:
            name = pub.topic_name
            if name in ("/rosout", "/parameter_events"):
                continue
            self.published[name] = 0

            def counted(msg, _publish=pub.publish, _name=name) -> None:
                _publish(msg)
                self.published[_name] += 1

            pub.publish = counted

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
        t = self._walker.t if self._walker is not None else 0.0
        cfg = current(self, SIMULATOR_SPECS)
        try:
            walker, solution = self._start_walker(self.walker_params, cfg, t)
        except StartupError as exc:
            response.success, response.message = False, str(exc)
            return response
        self.cfg = cfg
        self.periodic = solution or self.periodic
        self._start(t)
        response.success = True
        response.message = f"reset to the start state at model time t = {t:.4f} s"
        return response

    # --- diagnostics ----------------------------------------------------------------------
    def _diag(self, level: bytes, message: str) -> None:
        t = self._walker.t if self._walker is not None else 0.0
        status = DiagnosticStatus(
            level=level, name=f"{self.get_fully_qualified_name()}: walker", message=message,
            hardware_id="bslip_ros", values=[
                KeyValue(key="state", value=self.state),
                KeyValue(key="model_time", value=f"{t:.6f}"),
                KeyValue(key="strides", value=str(self.strides)),
                KeyValue(key="leg_placement", value=str(self.cfg["leg_placement"])),
                KeyValue(key="reason", value=self.reason),
            ] + [
                # "published <topic>": messages so far, this diagnostics message included
                KeyValue(key=f"published {name}",
                         value=str(n + (name == self.pub_diag.topic_name)))
                for name, n in sorted(self.published.items())
            ])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = m.time_msg(self._ns(t))
        self.pub_diag.publish(msg)

    def _publish_diagnostics(self) -> None:
        if self.state == "failed":
            self._diag(DiagnosticStatus.ERROR, f"walker failed: {self.reason}")
        elif self._wait is not None and self._wait.reported:
            self._diag(DiagnosticStatus.ERROR, self.reason)
        elif self.state == "done":
            self._diag(DiagnosticStatus.OK, f"done: {self.reason}")
        elif self.state == "running" and self._hold_for_subscribers:
            self._diag(DiagnosticStatus.OK, "waiting: " + (self._missing_subscribers()
                                                           or "subscribers settling"))
        else:
            self._diag(DiagnosticStatus.OK, f"walking, {self.strides} strides")


def main(args: list[str] | None = None) -> int:
    """``bslip-simulator`` / ``ros2 run bslip_ros simulator``."""
    return run_nodes([SimulatorNode], "bslip-simulator", args,
                     description=__doc__.split("\n\n")[0])


if __name__ == "__main__":
    import sys

    sys.exit(main())
