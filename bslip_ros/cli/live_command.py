"""``bslip live``: serve a running walker to Foxglove over WebSocket (foxglove-sdk).

``bslip live [--namespace /robot1] [--host 127.0.0.1] [--port 8765] [--rate 30]`` starts the
``bslip_live`` node (:mod:`bslip_ros.nodes.live`) next to a running walker (bslip-bringup,
the launch files) and serves it until SIGINT / SIGTERM; then open Foxglove, "Open
connection", Foxglove WebSocket, ``ws://127.0.0.1:8765`` (docs/simulator.md "Live view").
``--port 0`` picks a free port; the URL is printed on stdout. Without foxglove-sdk: exit 2
with the pip line.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys

from bslip_ros.cli.errors import UsageError
from bslip_ros.live.view import DEFAULT_PORT, LiveUnavailable, require_foxglove


def add_live_options(p: argparse.ArgumentParser) -> None:
    """--host, --port, --rate (shared by ``bslip live`` and ``bslip-bringup --live``)."""
    p.add_argument("--host", default="127.0.0.1",
                   help="address to serve on (default 127.0.0.1; 0.0.0.0 for other machines)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT,
                   help=f"WebSocket port (default {DEFAULT_PORT}; 0 = a free one)")
    p.add_argument("--rate", type=float, default=30.0,
                   help="view updates per second of wall time (default 30, in (0, 1000])")


def check_live_options(args: argparse.Namespace) -> None:
    if not 0 <= args.port <= 65535:
        raise UsageError(f"--port = {args.port} is out of range: must be in [0, 65535]")
    if not (math.isfinite(args.rate) and 0 < args.rate <= 1000):
        raise UsageError(f"--rate = {args.rate} is out of range: must be in (0, 1000] Hz")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("live", help="serve a running walker to Foxglove (WebSocket)")
    p.add_argument("--namespace", default="/",
                   help="the walker's namespace (default /; e.g. /robot1)")
    add_live_options(p)
    p.set_defaults(func=cmd_live)


def cmd_live(args: argparse.Namespace) -> int:
    check_live_options(args)
    try:
        require_foxglove()
    except LiveUnavailable as exc:
        raise UsageError(str(exc)) from None
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from bslip_ros.nodes.live import LiveNode

    stop = []
    rclpy.init(args=[sys.argv[0]], signal_handler_options=SignalHandlerOptions.NO)
    previous = {sig: signal.signal(sig, lambda *_: stop.append(1))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    node = None
    executor = SingleThreadedExecutor()
    try:
        try:
            node = LiveNode(host=args.host, port=args.port, rate=args.rate,
                            namespace=args.namespace)
        except RuntimeError as exc:  # the port is taken, a bad namespace
            raise UsageError(str(exc).splitlines()[0]) from None
        executor.add_node(node)
        while rclpy.ok() and not stop:
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown(timeout_sec=1.0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0
