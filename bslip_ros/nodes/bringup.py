"""``bslip-bringup``: simulator + controller + analyzer in one process, from one parameter file.

Usage::

    bslip-bringup [--strides N] [--no-controller | --controller MODULE:CLASS] [--no-analyzer] \\
        --ros-args --params-file config/walker.yaml [-p name:=value ...]

The three nodes (``bslip_simulator``, ``bslip_controller``, ``bslip_analyzer``) share one
``SingleThreadedExecutor`` in this process and read the same parameter file (the ``/**:``
walker block plus their own blocks). If the analyzer module is not installed, it is skipped
with a warning. SIGINT / SIGTERM stop all of them cleanly (the analyzer's bag is closed).

``--strides N`` sets the simulator's ``max_strides = N`` and ``shutdown_on_done``: the
process then exits by itself after N strides and prints the result: the walker, the core's
periodic solution and walking radius, and the radius and x_c measured from what the
simulator published (stride poses, odometry, touchdown points).

``--live`` also runs the ``bslip_live`` node (:mod:`bslip_ros.nodes.live`): the walker served
to Foxglove over WebSocket on ``--live-host``:``--live-port`` (default 127.0.0.1:8765).

``--controller my_pkg.my_module:MyController`` runs that class (imported with the current
directory on ``sys.path``) instead of the built-in controller node, in the same process
(:mod:`bslip_ros.nodes.controller_loader`).
"""

from __future__ import annotations

import importlib
import json
import math
import sys
from collections.abc import Callable

import numpy as np
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.utilities import remove_ros_args

from bslip_ros.exit_codes import EXIT_USAGE
from bslip_ros.nodes import messages as m
from bslip_ros.nodes.controller import ControllerNode, PolicyController
from bslip_ros.nodes.controller_loader import ControllerLoadError, controller_factory
from bslip_ros.nodes.runner import preflight, run_nodes
from bslip_ros.nodes.simulator import SimulatorNode
from bslip_ros.parameters.entry import bringup_parser, options_text
from bslip_ros.results import GaitMonitor, RadiusSummary

PROG = "bslip-bringup"


def _analyzer_factories() -> list[Callable[[], Node]]:
    try:
        module = importlib.import_module("bslip_ros.nodes.analyzer")
    except ModuleNotFoundError as exc:
        if exc.name != "bslip_ros.nodes.analyzer":
            raise
        print(f"{PROG}: warning: bslip_ros.nodes.analyzer not found; running without the "
              "analyzer", file=sys.stderr)
        return []
    return module.analyzer_factories()


def measured_radius(poses: list) -> RadiusSummary:
    """The walking radius of every stride between the stride poses (geometry_msgs/PoseStamped
    at successive sections): the gait service's estimator (the same
    :func:`~bslip_ros.nodes.messages.add_stride_pose` into a
    :class:`~bslip_ros.results.GaitMonitor`, ``~/walking_radius``'s summary over all strides;
    ``radius_of_mean_curvature`` is the walk's radius, m, CCW positive, inf when straight)."""
    monitor = GaitMonitor()
    for msg in poses:
        m.add_stride_pose(monitor, msg)
    return monitor.summary()


def recorded_vs_published(sim: SimulatorNode, counts: dict[str, int]) -> str:
    """``"published == recorded on all N topics"`` or the topics that differ."""
    differ = [f"{t} {n} published, {counts.get(t, 0)} recorded"
              for t, n in sorted(sim.out.published.items()) if counts.get(t, 0) != n]
    if not differ:
        return f"published == recorded on all {len(sim.out.published)} simulator topics"
    return "MISSING in the bag: " + "; ".join(differ)


def result_lines(nodes: list[Node], closed: dict[str, dict]) -> list[str]:
    """The run's summary (see module docstring): the recording and the simulator's state
    first, the result (periodic solution, walking radius core vs measured) last."""
    sim = next((n for n in nodes if isinstance(n, SimulatorNode)), None)
    if sim is None:
        return []
    p = sim.walker_params
    lines = [f"walker: k = {p.k1:g}, {p.k2:g} N/m, l0 = {p.l01:g}, {p.l02:g} m, alpha = "
             f"{math.degrees(p.alpha1):.4f}, {math.degrees(p.alpha2):.4f} deg, beta = "
             f"{math.degrees(p.beta1):.4f}, {math.degrees(p.beta2):.4f} deg, E = {p.energy:g} "
             f"J; leg placement {sim.cfg['leg_placement']}"
             f"{' (lockstep)' if sim.cfg['lockstep'] else ''}"]
    for path, info in closed.items():
        lines.append(f"bag: {path} ({info.get('messages', 0)} messages; "
                     f"{recorded_vs_published(sim, info.get('counts', {}))})")
    lines.append(f"simulator: {sim.walk.state}{': ' + sim.reason if sim.reason else ''}")
    lines.append(f"pace: {sim.pace_summary()}")
    builtin = any(isinstance(getattr(n, "controller", None), PolicyController)
                  for n in nodes if isinstance(n, ControllerNode))
    if sim.cfg["leg_placement"] == "external" and not builtin:  # a user's controller
        lines += _own_strides(sim, nodes)
        return lines
    if sim.out.section_xc:
        xc = sim.out.section_xc[-1]
        line = f"x_c after stride {len(sim.out.section_xc)} (from odom + touchdown points): " \
               f"{np.array2string(xc, precision=10)}"
        if sim.periodic is not None:
            line += f"; max |x_c - periodic| = {np.max(np.abs(xc - sim.periodic.xc)):.2e}"
        lines.append(line)
    sol = sim.periodic
    if sol is not None:
        lines.append(f"periodic solution (core): x_c = [z, zdot, |v|, l1, zeta] = "
                     f"{np.array2string(sol.xc, precision=10)}, max |eigenvalue| "
                     f"{sol.max_abs_eigenvalue:.4f} ({'stable' if sol.stable else 'unstable'})")
        lines.append(f"walking radius (core): {sol.metrics.radius:.6g} m")
    measured = measured_radius(list(sim.out.stride_poses))
    lines.append(f"walking radius measured over {measured.n_strides} strides (the estimator of "
                 f"~/walking_radius): {measured.radius_of_mean_curvature:.6g} m "
                 f"({'straight' if measured.straight else '1 / mean curvature'})")
    return lines


def _own_strides(sim: SimulatorNode, nodes: list[Node]) -> list[str]:
    """An external controller's walk against itself: who placed, its strides' radius, the
    heading change and the drift of x_c over the last strides (not the built-in gait's
    periodic solution: the controller walks its own gait)."""
    who = [f"{getattr(n, 'source', type(n).__name__)} (node {n.get_fully_qualified_name()})"
           for n in nodes if isinstance(n, ControllerNode)]
    lines = [f"placements by: {', '.join(who) or 'an external controller (another process)'}"]
    poses = list(sim.out.stride_poses)
    r, n = measured_radius(poses)
    lines.append(f"walking radius measured from {n} stride poses: {r:.6g} m")
    if len(poses) >= 2:
        yaw = np.unwrap([2.0 * math.atan2(p.pose.orientation.z, p.pose.orientation.w)
                         for p in poses])
        last = min(5, len(yaw) - 1)
        recent = math.degrees((yaw[-1] - yaw[-1 - last]) / last)
        lines.append(f"heading change: {math.degrees(yaw[-1] - yaw[0]):+.4f} deg over "
                     f"{len(yaw) - 1} strides, {recent:+.4f} deg per stride over the last "
                     f"{last}")
    xcs = list(sim.out.section_xc)
    if len(xcs) >= 2:
        drift = np.max(np.abs(np.asarray(xcs[-1]) - np.asarray(xcs[-2])))
        lines.append(f"x_c drift over the last stride: max |x_c[n] - x_c[n-1]| = {drift:.2e} "
                     f"(x_c after stride {len(xcs)}: {np.array2string(xcs[-1], precision=6)})")
    return lines


class Summary:
    """Collects the result when the walk is done (``on_finished``) and the closed bags
    (``on_exit``); :meth:`print` writes it on stdout after the nodes are gone, so the last
    thing on the console is the result, not the recorder's shutdown."""

    def __init__(self) -> None:
        self.closed: dict[str, dict] = {}
        self.lines: list[str] = []

    def finished(self, nodes: list[Node]) -> None:
        self.nodes = nodes

    def close(self, nodes: list[Node]) -> None:
        """Close what must be closed before the nodes go (the analyzer's bag)."""
        for node in nodes:
            if getattr(node, "recorder", None) is not None and hasattr(node, "stop_recording"):
                ok, msg = node.stop_recording(log=False)
                try:
                    info = json.loads(msg) if ok else {}
                except ValueError:
                    info = {}
                if not ok or "bag" not in info:
                    print(f"{PROG}: bag not closed cleanly: {msg}", file=sys.stderr)
                    continue
                self.closed[info["bag"]] = info
        if hasattr(self, "nodes"):
            self.lines = result_lines(self.nodes, self.closed)

    def print(self) -> None:
        if self.lines:
            print("\n".join(self.lines))
            sys.stdout.flush()


def main(args: list[str] | None = None) -> int:
    """``bslip-bringup`` / ``ros2 run bslip_ros bringup``; returns the exit status."""
    argv = list(sys.argv if args is None else args)
    parser = bringup_parser()
    options = options_text(PROG)
    early = preflight(PROG, argv, __doc__.split("\n\n")[0], options)
    if early is not None:
        return early
    try:
        own_args = remove_ros_args(args=argv)[1:]
    except RuntimeError as exc:  # RCLInvalidROSArgsError: unreadable --params-file, ...
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    opts = parser.parse_args(own_args)
    if opts.strides < 0:
        parser.error(f"--strides {opts.strides}: must be an integer >= 0")
    if opts.controller and opts.no_controller:
        parser.error("--controller and --no-controller exclude each other")
    try:
        controller = controller_factory(opts.controller) if opts.controller else ControllerNode
    except ControllerLoadError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if opts.live:
        from bslip_ros.live.view import LiveUnavailable, require_foxglove

        if not 0 <= opts.live_port <= 65535:
            parser.error(f"--live-port {opts.live_port}: must be in [0, 65535]")
        try:
            require_foxglove()
        except LiveUnavailable as exc:
            print(f"{PROG}: error: {exc}", file=sys.stderr)
            return EXIT_USAGE
    overrides = []
    if opts.strides:
        overrides = [Parameter("max_strides", value=opts.strides),
                     Parameter("shutdown_on_done", value=True)]
    # the recorder first and the simulator last, so the analyzer sees its first message
    factories: list[Callable[[], Node]] = []
    if not opts.no_analyzer:
        factories += _analyzer_factories()
    if not opts.no_controller:
        factories.append(controller)
    if opts.live:
        from bslip_ros.nodes.live import LiveNode

        factories.append(lambda: LiveNode(host=opts.live_host, port=opts.live_port))
    factories.append(lambda: SimulatorNode(parameter_overrides=overrides))
    summary = Summary()
    status = run_nodes(factories, PROG, argv, on_finished=summary.finished,
                       on_exit=summary.close, executor=opts.executor,
                       description=__doc__.split("\n\n")[0],
                       options=options)
    summary.print()
    return status


if __name__ == "__main__":
    sys.exit(main())
