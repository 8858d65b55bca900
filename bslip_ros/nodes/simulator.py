"""Simulator node: a ROS adapter over the walk session (parameters, publishers, reports).

The walk is :class:`bslip_ros.session.WalkSession` (ROS-free: the walker, its swing requests
and placements, strides, typed records), released in wall-clock time by
:class:`bslip_ros.session.pacing.PacedWalk` (ROS-free: pacing by ``real_time_factor``, stamps
= model time + ``time_offset`` that only move forward, the placement inbox, the subscriber
and placement holds, the walk's one state). This node declares the parameters, publishes the
released records as standard messages (:mod:`bslip_ros.nodes.simulator_publish`: topics,
frames) and reports holds, refusals and failures in the log and on ``diagnostics``.

Leg placement (``leg_placement``): ``bo`` / ``wo`` answer each swing request in-process with
the kernel's policies; ``external`` waits for ``leg{N}/placement`` (docs/placement.md): in
``lockstep`` the answer stamped with the request (the offline stride map exactly), otherwise
the latest answer for that leg. A refused answer (log + diagnostics WARN) is replaced by the
leg's previous valid placement, else the walker's ``policy``; a missing one is reported once
per hold after ``command_timeout`` wall seconds, precisely, and when the hold ends. A failed
walk is reported with reason and model time and stepping stops (``~/reset`` restarts); with
``shutdown_on_done`` the process then exits with EXIT_WALK_FAILED, after ``max_strides`` 0.

Parameter updates are checked cheaply in the on-set callback (types, ranges of every
physical parameter, the core's walker checks; refused with the reason). With ``start:
periodic`` an accepted walker update is then checked for a periodic gait in a worker (never
in the callback, :mod:`bslip_ros.session.updates`): without one (or if the solve fails in
any way) the walker stays as it was, the parameters are set back, and the failure is logged
and published on ``diagnostics``. When each update takes effect: docs/nodes.md.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Mapping
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped, Vector3Stamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from bslip_ros import interfaces as io
from bslip_ros.model import (
    DisturbanceError,
    ParameterError,
    PeriodicSolution,
    Push,
    Walker,
    WalkerParams,
    policy_from_name,
)
from bslip_ros.model.disturbance import schedule_from_json
from bslip_ros.nodes import messages as m
from bslip_ros.nodes.diagnostic_names import status_name
from bslip_ros.nodes.graph_guard import DISCOVERY_S, SameNameGuard
from bslip_ros.nodes.graph_guard import PERIOD_S as GUARD_PERIOD_S
from bslip_ros.nodes.parameters import Value, checked_walker, current, declare_node_parameters
from bslip_ros.nodes.runner import StartupError, run_nodes
from bslip_ros.nodes.service_qos import service_qos
from bslip_ros.nodes.simulator_publish import WalkPublisher
from bslip_ros.nodes.topic_qos import overridable, stream_qos
from bslip_ros.nodes.walker_params import WALKER_PARAMS, walker_from_values
from bslip_ros.nodes.who_walked import WALK_INFO_TOPIC, InfoPublisher, walk_info
from bslip_ros.parameters.nodes import NOISE_PARAMS, SIMULATOR_PARAMS
from bslip_ros.session import (
    DisturbanceRecord,
    EventRecord,
    FailureRecord,
    Refusal,
    Sample,
    SessionState,
    StrideRecord,
    SwingRequest,
    WalkSession,
)
from bslip_ros.session.inbox import Answer
from bslip_ros.session.pacing import AUTO_DEADLINE, Hold, HoldChange, HoldOverdue, PacedWalk
from bslip_ros.session.start import StartError, noise_hook, start_walker
from bslip_ros.session.updates import WalkerUpdates

PROG = "bslip-simulator"

#: shortest timer period when paced (s): every due sample is published per tick; an
#: executor turn costs ~0.1-0.2 ms in rclpy, so ticking at the sample rate would cost more
MIN_TICK = 0.002

_WALKER_NAMES = frozenset(p.name for p in WALKER_PARAMS)


class SimulatorNode(Node):
    """The walker simulator (see module docstring)."""

    def __init__(self, node_name: str = "bslip_simulator", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self._declare()
        self._setup()

    #: walking (a managed node: between activate and deactivate; bslip_ros.nodes.managed)
    active = True

    def _declare(self) -> None:
        """Declare the parameters (and their checks); nothing else."""
        declare_node_parameters(self, "bslip_simulator", self._check_update)
        #: the process should end (shutdown_on_done after max_strides or a failure)
        self.finished = False
        #: every reliable subscriber acknowledged everything (set by the runner's linger)
        self.all_acked: bool | None = None
        self.walk: PacedWalk | None = None
        self.out: WalkPublisher | None = None

    def _setup(self) -> None:
        """Build the walker from the current parameters, solve and check its start, create the
        publishers, subscriptions, services and timers (StartupError if the start state
        cannot be made)."""
        self._walker_values = current(self, WALKER_PARAMS)
        self.walker_params = walker_from_values(self._walker_values)
        self.cfg: dict[str, Value] = current(self, SIMULATOR_PARAMS)
        self.noise_cfg: dict[str, Value] = current(self, NOISE_PARAMS)
        self.periodic = None  # PeriodicSolution of the start, when start = periodic
        self.walk = None
        #: gait checks of walker updates (start = periodic), in a worker thread
        self.updates = WalkerUpdates(self._walker_values)
        self.frame = str(self.cfg["frame_id"])
        self.out = WalkPublisher(self, self.frame, int(self.cfg["qos_depth"]),
                                 int(self.cfg["trail_length"]))
        # VOLATILE on purpose (the controller writes TRANSIENT_LOCAL): a (re)started simulator
        # must not be handed old answers, only those sent after it matched (to its requests)
        for leg in io.LEGS:
            self.create_subscription(Vector3Stamped, io.placement_topic(leg),
                                     lambda msg, leg=leg: self._on_placement(leg, msg),
                                     stream_qos(int(self.cfg["qos_depth"])),
                                     qos_overriding_options=overridable())
        # disturbances at run time (docs/robustness.md): refused ones are counted
        self.disturbance_refusals = 0
        place_qos = stream_qos(int(self.cfg["qos_depth"]))
        self.create_subscription(Vector3Stamped, io.PUSH, self._on_push, place_qos)
        self.create_subscription(PointStamped, io.GROUND_STEP, self._on_ground_step, place_qos)
        self.create_service(Trigger, "~/reset", self._on_reset, qos_profile=service_qos())
        #: who walks (bslip/walk_info, latched): for the recorder's provenance
        self._info = InfoPublisher(self, WALK_INFO_TOPIC)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        #: another walker with our names on the graph (graph_guard): the walk holds
        self.guard = SameNameGuard(self, [self.out.pubs[io.ODOM].topic_name,
                                          *(self.out.pubs[io.swing_topic(leg)].topic_name
                                            for leg in io.LEGS)])
        self.duplicate: str | None = None
        self._guard_at = time.monotonic() + DISCOVERY_S  # first look after discovery
        self._guard_looked = False
        self._timer = None
        self._make_timer()
        self.create_timer(float(self.cfg["diagnostics_period"]), self._publish_diagnostics,
                          clock=self._steady)  # (and at every change of state)
        self._start()  # StartupError if the start state cannot be made
        self._publish_info()
        self.add_post_set_parameters_callback(self._after_set)

    def _publish_info(self) -> None:
        self._info.publish(walk_info(self, self.walker_params.as_dict(), self.cfg,
                                     self.noise_cfg))

    @property
    def failed(self) -> bool:
        """The walk failed (the runner then exits with EXIT_WALK_FAILED)."""
        return self.walk is not None and self.walk.state is SessionState.FAILED

    @property
    def reason(self) -> str:
        return "" if self.walk is None else self.walk.reason

    # --- parameters: cheap checks in the callback, the gait check in a worker ----------------
    def _check_update(self, values: Mapping[str, Value], changed: frozenset,
                      startup: bool) -> str | None:
        """Run-time checks beyond the spec and the core (start-up: ``_start`` checks)."""
        if startup or not changed - _WALKER_NAMES or self.walk is None:
            return None
        if "disturbances" in changed:
            try:
                schedule_from_json(str(values["disturbances"]))
            except DisturbanceError as exc:
                return f"disturbances: {exc}"
        if values["start"] == "xc" or "start_xc" in changed:
            try:
                Walker.from_xc(self.walker_params, values["start_xc"])
            except (ValueError, ParameterError) as exc:
                return f"start_xc is not a valid section state: {exc}"
        return self.walk.offset_refusal(float(values["time_offset"]))

    def _after_set(self, params: list[Parameter]) -> None:
        names = {p.name for p in params}
        if names & _WALKER_NAMES:
            self._walker_values = current(self, WALKER_PARAMS)
            new = checked_walker(self) or walker_from_values(self._walker_values)
            if new == self.walker_params and not self.updates.pending:
                self.updates.walking = dict(self._walker_values)  # (e.g. the policy)
            elif self.cfg["start"] == "periodic":  # checked outside this callback
                self.updates.check(new, self._walker_values, self.periodic)
            else:
                self.updates.walking = dict(self._walker_values)
                self._apply_walker(new, None)
        if names & {s.name for s in SIMULATOR_PARAMS}:
            self._apply_settings(names)
        self.walk.session.policy, self.walk.session.fallback = self._policies()
        self._publish_info()

    def _apply_settings(self, names: set[str]) -> None:
        self.cfg = current(self, SIMULATOR_PARAMS)
        walk = self.walk
        walk.configure(self._walk_settings(),
                       reanchor=bool(names & {"real_time_factor", "publish_rate"}))
        if names & {"real_time_factor", "publish_rate"}:
            self._make_timer()
        if "max_strides" in names:
            was_done = walk.state is SessionState.DONE
            walk.session.set_max_strides(int(self.cfg["max_strides"]))
            if was_done and walk.session.state is not SessionState.DONE:
                walk.walk_on()
                self.get_logger().info(f"max_strides = {self.cfg['max_strides']}: walking on")

    def _apply_walker(self, params: WalkerParams, solution: PeriodicSolution | None) -> None:
        self.walker_params = params
        if solution is not None:
            self.periodic = solution
        self.walk.session.set_params(params)
        self.get_logger().info("walker parameters changed: applied at the next stride start")

    def _finish_updates(self) -> None:
        """Apply the walker updates whose gait check passed; report (and set the
        parameters back) for those that failed. Runs in the executor, never in a callback
        of the parameter services."""
        for result, _values in self.updates.done():
            if result.ok:
                self._apply_walker(result.params, result.solution)
                continue
            text = (f"walker update refused after its gait check (start = periodic): "
                    f"{result.error}; the walker stays as it was")
            self.get_logger().error(text)
            self._diag(DiagnosticStatus.WARN, text)
            back = self.updates.set_back(current(self, WALKER_PARAMS))
            if back:  # the parameters show the walker that walks again
                self.set_parameters_atomically([Parameter(n, value=v) for n, v in back.items()])

    # --- configuration ----------------------------------------------------------------------
    def _start(self, t: float = 0.0) -> None:
        cfg = self.cfg
        try:
            walker, solution = start_walker(
                self.walker_params, str(cfg["start"]), cfg["start_xc"],
                math.radians(float(cfg["start_heading_deg"])), t, self.periodic)
            hook = noise_hook(self.noise_cfg)
            schedule = schedule_from_json(str(cfg["disturbances"]))
        except StartError as exc:
            raise StartupError(str(exc)) from exc
        except DisturbanceError as exc:
            raise StartupError(f"disturbances: {exc}") from exc
        if solution is not None:
            self.periodic = solution
            self.get_logger().info(
                f"periodic solution x_c = {np.array2string(solution.xc, precision=10)} (residual "
                f"{solution.residual:.1e}, max |eigenvalue| {solution.max_abs_eigenvalue:.4f})")
        policy, fallback = self._policies()
        if self.walk is None:
            self.walk = PacedWalk(WalkSession(walker, policy=policy, fallback=fallback,
                                              max_strides=int(cfg["max_strides"]),
                                              swing_hook=hook, disturbances=schedule),
                                  self._walk_settings())
        else:
            session = self.walk.session
            session.policy, session.fallback, session.swing_hook = policy, fallback, hook
            session.disturbances = schedule
            self.walk.restart(session.reset(walker))
        if int(cfg["wait_for_subscribers"]) > 0 or bool(cfg["wait_for_all_topics"]):
            self.walk.hold_for_subscribers(self._missing_subscribers(), time.monotonic())
            self.get_logger().info(self.walk.reason)
        self._publish_diagnostics()

    def _walk_settings(self) -> dict[str, Value]:
        """The pacing settings: the parameters, the placement deadline made effective (0 =
        automatic: :data:`AUTO_DEADLINE` when the run is bounded, else none)."""
        cfg = dict(self.cfg)
        deadline = float(cfg["placement_deadline"])
        if deadline <= 0.0 and int(cfg["max_strides"]) > 0 and bool(cfg["shutdown_on_done"]):
            deadline = AUTO_DEADLINE
        cfg["placement_deadline"] = deadline
        return cfg

    def _policies(self):  # noqa: ANN202
        """(in-process policy or None, fallback): leg_placement bo / wo answer the swing
        requests in-process (external: None); the fallback is the walker's ``policy``."""
        psi0 = math.radians(float(self._walker_values["psi0_deg"]))
        placement = str(self.cfg["leg_placement"])
        fallback = policy_from_name(str(self._walker_values["policy"]), psi0)
        return (None if placement == "external" else policy_from_name(placement, psi0)), fallback

    def _make_timer(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self.destroy_timer(self._timer)
        rtf = float(self.cfg["real_time_factor"])
        rate = float(self.cfg["publish_rate"])
        period = 1e-4 if rtf == 0.0 else max(MIN_TICK, 1.0 / (rate * rtf))
        self._timer = self.create_timer(period, self._tick, clock=self._steady)

    def _missing_subscribers(self) -> str:
        return self.out.missing_subscribers(int(self.cfg["wait_for_subscribers"]),
                                            bool(self.cfg["wait_for_all_topics"]))

    def _on_placement(self, leg: int, msg: Vector3Stamped) -> None:
        u = tuple(float(c) for c in m.xyz(msg.vector))
        self.walk.put(leg, Answer(m.ns_of(msg.header.stamp), u, msg.header.frame_id))

    def _on_push(self, msg: Vector3Stamped) -> None:
        """A push (Δv in ``frame_id``) at the stamp's model time, or at once if that is not
        ahead of the walk; refused (log, diagnostics, counted) if it cannot be applied."""
        session = self.walk.session
        try:
            t = m.seconds_of(msg.header.stamp) - self.walk.time_offset
            dv = tuple(float(c) for c in m.xyz(msg.vector))
            push = Push(dv, msg.header.frame_id, t=max(t, session.t))
        except DisturbanceError as exc:
            self._refuse_disturbance(f"push refused: {exc}")
            return
        session.add_push(push)
        self.get_logger().info(f"push dv = {list(push.dv)} m/s ({push.frame.value}) at model "
                               f"time {push.t:.4f} s")

    def _on_ground_step(self, msg: PointStamped) -> None:
        """The ground changes by ``point.z`` (m) for every touchdown from the next on."""
        x, y, dh = (float(c) for c in m.xyz(msg.point))
        if x != 0.0 or y != 0.0 or not math.isfinite(dh):
            self._refuse_disturbance(f"ground step refused: point = ({x:g}, {y:g}, {dh:g}) "
                                     "must be (0, 0, dh) with dh a finite height change (m)")
            return
        step = self.walk.session.add_ground_step(dh)
        self.get_logger().info(f"ground step dh = {dh:g} m from touchdown {step} on")

    def _refuse_disturbance(self, text: str) -> None:
        self.disturbance_refusals += 1
        self.get_logger().warning(f"{text} ({self.disturbance_refusals} refused so far)")
        self._diag(DiagnosticStatus.WARN, text)

    def _tick(self) -> None:
        if self.updates.pending:
            self._finish_updates()
        if self.finished or not self.active:
            return
        walk, now = self.walk, time.monotonic()
        if now >= self._guard_at:
            self._check_graph(now)
        if self.duplicate is not None or not self._guard_looked:
            return  # another walker with our names (or not looked yet): hold
        if walk.hold is Hold.SUBSCRIBERS:
            change = walk.subscribers_settled(self._missing_subscribers(),
                                              self.out.subscriber_counts(), now)
            if change is None:
                return
            # the diagnostics at the end of the hold are the first message everybody
            # matched gets (a recorder can tell what it missed before: published /odom = 0)
            self._emit(change)
        for item in walk.release(now):
            self._emit(item)
            if self.finished:
                break

    def _check_graph(self, now: float) -> None:
        """Look for another walker with our names (graph_guard); hold while there is one."""
        self._guard_at = now + GUARD_PERIOD_S
        self._guard_looked = True
        problem = self.guard.problem()
        if problem == self.duplicate:
            return
        if problem is not None:
            self.get_logger().error(problem)
        else:
            self.get_logger().info("no other walker with our names on the graph any more: "
                                   "walking on")
            self.walk.reanchor()
        self.duplicate = problem
        self._publish_diagnostics()

    def _emit(self, item: object) -> None:
        """Publish or report one released item."""
        walk = self.walk
        if isinstance(item, Sample):
            self.out.sample(item, walk.last_ns, bool(self.cfg["publish_clock"]),
                            float(self.cfg["markers_rate"]))
        elif isinstance(item, EventRecord):
            self.out.event(item, walk.stamp(item.t))
        elif isinstance(item, StrideRecord):
            self.out.stride(item, walk.stamp(item.t))
            if walk.state is SessionState.DONE:
                self._ended("done", DiagnosticStatus.OK)
        elif isinstance(item, SwingRequest):
            self.out.swing(item, walk.request_ns)
        elif isinstance(item, DisturbanceRecord):
            self.out.publish(*m.disturbance(item, walk.time_offset, self.frame))
        elif isinstance(item, Refusal):
            self.get_logger().warning(str(item))
            self._diag(DiagnosticStatus.WARN, str(item))
        elif isinstance(item, FailureRecord):
            self._ended("walker failed", DiagnosticStatus.ERROR)
        elif isinstance(item, HoldOverdue):  # every command_timeout s while it lasts
            self.get_logger().error(f"holding: {item}")
            self._publish_diagnostics()
        elif isinstance(item, HoldChange) and not item.started:
            self.get_logger().info(str(item))
            self._publish_diagnostics()

    def _ended(self, what: str, level: bytes) -> None:
        """The walk is DONE or FAILED (released): report; end with shutdown_on_done."""
        if level == DiagnosticStatus.ERROR:
            self.get_logger().error(f"{what}: {self.reason}; stepping stopped")
        else:
            self.get_logger().info(f"{what}: {self.reason}")
        self.get_logger().info(self.pace_summary())
        self._publish_diagnostics()
        if self.cfg["shutdown_on_done"]:
            self.finished = True  # the runner exits (EXIT_WALK_FAILED when failed)

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response):  # noqa: ANN201
        t = self.walk.session.t
        cfg, self.cfg = self.cfg, current(self, SIMULATOR_PARAMS)
        try:
            self._start(t)
        except StartupError as exc:
            self.cfg = cfg
            response.success, response.message = False, str(exc)
            return response
        response.success = True
        response.message = f"reset to the start state at model time t = {t:.4f} s"
        return response

    # --- diagnostics ------------------------------------------------------------------------
    def pace_summary(self) -> str:
        """The real-time factor achieved and the placement waits, in words."""
        walk = self.walk
        rate = walk.achieved_rate()
        asked = float(self.cfg["real_time_factor"])
        achieved = "n/a" if rate is None else f"{rate:.3g}"
        return (f"real-time factor achieved {achieved} (asked "
                f"{'as fast as possible' if asked == 0.0 else f'{asked:g}'}); waited "
                f"{walk.held:.2f} s in all for placements")

    def _diag(self, level: bytes, message: str) -> None:
        walk = self.walk
        rate = walk.achieved_rate()
        last = walk.session.last_refusal
        self.out.walk_status(status_name(self, "walker"), level, message,
                             walk, {"leg_placement": str(self.cfg["leg_placement"]),
                                    "walker_updates_refused": str(self.updates.refused),
                                    "disturbances_refused":
                                        str(getattr(self, "disturbance_refusals", 0)),
                                    "pushes_applied": str(walk.session.pushes_applied),
                                    "hold": walk.holding_text(time.monotonic()),
                                    "placement_wait": f"{walk.held:.3f}",
                                    "real_time_factor_achieved":
                                        "" if rate is None else f"{rate:.4g}",
                                    "last_refusal": "" if last is None else
                                        f"leg {last.leg} at t = {last.t:.4f} s: {last.reason}"})

    def _publish_diagnostics(self) -> None:
        if getattr(self, "duplicate", None) is not None:
            self._diag(DiagnosticStatus.ERROR, self.duplicate)
            return
        if not self.active:
            self._diag(DiagnosticStatus.OK, "inactive (lifecycle): activate to walk")
            return
        self._diag(*self.out.walk_summary(self.walk, self._missing_subscribers))

    def destroy_node(self) -> None:
        """Print the publication counts (one JSON line on stderr) and whether every reliable
        subscriber acknowledged them (``all_acked``, set by the runner's linger; ``None`` if
        it did not run), then destroy the node."""
        if self.out is not None:
            print(f"[{self.get_name()}] published per topic: "
                  f"{json.dumps(self.out.published, sort_keys=True)}", file=sys.stderr,
                  flush=True)
            print(f"[{self.get_name()}] all acknowledged: "
                  f"{json.dumps(self.all_acked)}", file=sys.stderr, flush=True)
            self.updates.shutdown()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """``bslip-simulator`` / ``ros2 run bslip_ros simulator``; the exit status is
    EXIT_WALK_FAILED (:mod:`bslip_ros.exit_codes`) with the reason on stderr when the walk
    failed under ``shutdown_on_done``. With ``managed: true`` the node is a lifecycle node
    (:mod:`bslip_ros.nodes.managed`)."""
    from bslip_ros.nodes.managed import simulator_factory

    node_class = simulator_factory(sys.argv if args is None else args)
    return run_nodes([node_class], PROG, args, description=__doc__.split("\n\n")[0])


if __name__ == "__main__":
    sys.exit(main())
