"""Console entry points of the node executables: ``--help`` without importing rclpy.

``bslip-simulator --help`` (and -controller, -analyzer, -heartbeat, -bringup) prints the
parameters from the spec and exits 0 before rclpy (and with it the RMW / DDS library) is
loaded; anything else imports the node module and runs its ``main``.
"""

from __future__ import annotations

import signal

#: SIGINT / SIGTERM received before the node module took over signal handling (while
#: rclpy and the core load): the runner then stops at once instead of starting the nodes.
#: Installed when this module is imported, i.e. first thing in every node executable.
EARLY_SIGNALS: list[int] = []


def _early_signal(signum: int, _frame: object) -> None:
    EARLY_SIGNALS.append(signum)


import os  # noqa: E402
import sys  # noqa: E402

#: the console-script names of the nodes (``bslip-*`` in the venv, short under ``ros2 run``)
_SCRIPTS = {f"{prefix}{name}" for name in ("simulator", "controller", "analyzer", "heartbeat",
                                           "bringup") for prefix in ("bslip-", "")}
if os.path.basename(sys.argv[0]) in _SCRIPTS:  # an executable starting (not a test importing)
    for _sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(_sig, _early_signal)

import argparse  # noqa: E402
import importlib  # noqa: E402

from bslip_ros.parameters.help import handle_help  # noqa: E402

#: executable -> (module with main(), one-line description for --help)
TARGETS = {
    "bslip-simulator": ("bslip_ros.nodes.simulator", "Simulator node: the 3D BSLIP walker "
                        "advanced by the walk session, published on standard topics; swing "
                        "requests on leg{N}/swing, placements from leg{N}/placement."),
    "bslip-controller": ("bslip_ros.nodes.controller", "Leg-placement controller node: answers "
                         "each swing request (leg{N}/swing) on leg{N}/placement (the core's "
                         "BO / WO policy, or your PlacementController)."),
    "bslip-analyzer": ("bslip_ros.nodes.analyzer", "Analyzer node: records the walker's topics "
                       "into an MCAP bag and answers gait questions."),
    "bslip-heartbeat": ("bslip_ros.nodes.heartbeat", "Heartbeat node: publishes "
                        "std_msgs/Header on heartbeat at a fixed rate."),
    "bslip-bringup": ("bslip_ros.nodes.bringup", "bslip-bringup: simulator + controller + "
                      "analyzer in one process, from one parameter file."),
}


def bringup_parser() -> argparse.ArgumentParser:
    """The own options of ``bslip-bringup`` (ROS arguments follow ``--ros-args``)."""
    parser = argparse.ArgumentParser(prog="bslip-bringup", description=TARGETS[
        "bslip-bringup"][1], epilog="ROS arguments follow --ros-args")
    parser.add_argument("--strides", type=int, default=0, metavar="N",
                        help="walk N strides (N > 0), print the result and exit (status 3 "
                        "if the walk fails first)")
    parser.add_argument("--no-controller", action="store_true",
                        help="do not start the controller (simulator leg_placement bo|wo)")
    parser.add_argument("--controller", metavar="MODULE:CLASS",
                        help="run this controller class (a PlacementController subclass, a "
                             "class with placement(leg, state), or a Node) instead of the "
                             "built-in one; imported with the current directory on sys.path "
                             "(e.g. examples.heading_controller:HeadingController)")
    parser.add_argument("--no-analyzer", action="store_true", help="do not start the analyzer")
    parser.add_argument("--live", action="store_true",
                        help="also serve the walker to Foxglove over WebSocket (needs "
                        "foxglove-sdk; docs/simulator.md 'Live view')")
    parser.add_argument("--live-port", type=int, default=8765, metavar="PORT",
                        help="--live: WebSocket port (default 8765; 0 = a free one, printed)")
    parser.add_argument("--live-host", default="127.0.0.1", metavar="HOST",
                        help="--live: address to serve on (default 127.0.0.1)")
    parser.add_argument("--executor", choices=("single", "events"), default="single",
                        help="executor of the three nodes (default single: the policy "
                        "measured by bench/bench_executor.py, docs/nodes.md)")
    return parser


def controller_parser() -> argparse.ArgumentParser:
    """The own options of ``bslip-controller`` (ROS arguments follow ``--ros-args``)."""
    parser = argparse.ArgumentParser(prog="bslip-controller", description=TARGETS[
        "bslip-controller"][1], epilog="ROS arguments follow --ros-args")
    parser.add_argument("--controller", metavar="MODULE:CLASS",
                        help="run this controller class in the node (a PlacementController "
                             "subclass, a class with placement(leg, state), or a Node) "
                             "instead of the built-in policy; imported with the current "
                             "directory on sys.path (e.g. "
                             "examples.heading_controller:HeadingController)")
    return parser


#: the executables with options of their own
_PARSERS = {"bslip-bringup": bringup_parser, "bslip-controller": controller_parser}


def options_text(executable: str) -> str:
    """The executable's own options for ``--help`` ("" for the plain nodes)."""
    if executable not in _PARSERS:
        return ""
    text = _PARSERS[executable]().format_help()
    return text.split("options:", 1)[-1].split("ROS arguments")[0]


def run(executable: str) -> int:
    if handle_help(executable, TARGETS[executable][1], sys.argv, options_text(executable)):
        return 0
    return importlib.import_module(TARGETS[executable][0]).main()


def simulator() -> int:
    return run("bslip-simulator")


def controller() -> int:
    return run("bslip-controller")


def analyzer() -> int:
    return run("bslip-analyzer")


def heartbeat() -> int:
    return run("bslip-heartbeat")


def bringup() -> int:
    return run("bslip-bringup")
