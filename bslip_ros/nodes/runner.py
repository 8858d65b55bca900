"""Process entry for the bslip nodes: init, build, spin, clean shutdown, clear errors.

:func:`run_nodes` is what every ``main()`` here calls (simulator, controller, bringup): it
initialises rclpy with the command line (``--ros-args --params-file FILE -p name:=value``),
builds the nodes, spins them in one executor until SIGINT / SIGTERM / external shutdown
or until a node says it is finished (``node.finished`` true), and destroys everything in
``finally``. Exit status: 0 on a normal stop, 2 with one line on stderr for a
bad command line, parameter file or parameter value (never a traceback).

Executor: rclpy's ``EventsExecutor`` by default (one event per message, so a subscriber in
the same process takes every message of a burst, and a turn costs ~0.13 ms instead of the
``SingleThreadedExecutor``'s ~0.2 ms, which takes one message per subscription per turn).
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence

import rclpy
from rclpy.duration import Duration
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterException,
)
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from bslip_ros.nodes.parameters import NodeParameterError

NodeFactory = Callable[[], Node]

#: Errors that mean "bad configuration": exit status 2 with one line on stderr.
CONFIG_ERRORS = (
    NodeParameterError,
    ParameterException,
    InvalidParameterTypeException,
    InvalidParameterValueException,
)


#: longest wait for reliable subscribers to acknowledge the last messages when a node has
#: finished (s): a sample lost in transport is repaired after the writer's next heartbeat,
#: which can take seconds on a loaded machine; a normal exit waits only as long as it takes
LINGER_SECONDS = 10.0
#: the same after SIGINT / SIGTERM: whoever sends it wants the process gone soon (a dead
#: subscriber, e.g. a killed controller, never acknowledges and would cost the whole budget)
LINGER_ON_SIGNAL_SECONDS = 3.0


class StartupError(Exception):
    """A node cannot start with its configuration (e.g. no periodic gait); exit status 2."""


def make_executor(kind: str = "events") -> Executor:
    """``"events"`` (rclpy.experimental.EventsExecutor) or ``"single"``."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    return SingleThreadedExecutor()


def linger(executor: Executor, nodes: Sequence[Node], budget: float = LINGER_SECONDS) -> bool:
    """Before tearing down: wait (at most ``budget`` s in all) until every reliable
    subscriber has acknowledged what the nodes published, then spin briefly so subscribers
    in this process take it. Destroying a publisher drops what was not yet delivered.

    Returns whether everything was acknowledged in time; also set as ``node.all_acked`` on
    every node (the simulator prints it at exit)."""
    deadline = time.monotonic() + budget
    acked = True
    for node in nodes:
        for pub in node.publishers:
            remaining = max(0.0, deadline - time.monotonic())
            acked &= pub.wait_for_all_acked(Duration(nanoseconds=int(remaining * 1e9)))
    end = time.monotonic() + 0.3
    while time.monotonic() < end and rclpy.ok():
        executor.spin_once(timeout_sec=0.05)
    for node in nodes:
        node.all_acked = acked
    return acked


def run_nodes(
    factories: Sequence[NodeFactory],
    prog: str,
    args: list[str] | None = None,
    on_finished: Callable[[list[Node]], None] | None = None,
    on_exit: Callable[[list[Node]], None] | None = None,
    executor: str = "events",
) -> int:
    """Build the nodes from ``factories`` and spin them until shutdown (see module docstring).

    When any node has a true ``finished`` attribute (e.g. the simulator after ``max_strides``
    with ``shutdown_on_done``), the loop ends and ``on_finished(nodes)`` is called before the
    nodes are destroyed. ``on_exit(nodes)`` runs in ``finally`` on every exit (close files).
    """
    argv = sys.argv if args is None else args
    stop = threading.Event()

    def on_signal(signum: int, _frame: object) -> None:
        if stop.is_set():  # a second signal: the loop did not end, interrupt it
            raise KeyboardInterrupt
        stop.set()

    try:
        # rclpy's own handlers would raise KeyboardInterrupt inside whatever callback runs
        # (the EventsExecutor then logs it as a FATAL traceback); ours only ask the loop to end
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except RuntimeError as exc:  # RCLError: unreadable --params-file, bad --ros-args
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    nodes: list[Node] = []
    executor = make_executor(executor)
    status = 0
    try:
        for factory in factories:
            try:
                node = factory()
            except CONFIG_ERRORS + (StartupError, ValueError) as exc:
                # bad parameters, no periodic gait, ... (ValueError: the core's ParameterError)
                print(f"{prog}: error: {exc}", file=sys.stderr)
                return 2
            nodes.append(node)
            executor.add_node(node)
        while rclpy.ok() and not stop.is_set():
            executor.spin_once(timeout_sec=0.05)
            if any(getattr(node, "finished", False) for node in nodes):
                linger(executor, nodes)
                if on_finished is not None:
                    on_finished(nodes)
                break
        else:
            if stop.is_set() and rclpy.ok():  # SIGINT / SIGTERM: deliver what was published
                linger(executor, nodes, LINGER_ON_SIGNAL_SECONDS)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except CONFIG_ERRORS + (StartupError,) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        status = 2
    except RuntimeError:
        # A signal shuts the context down; if that lands while the executor builds its wait
        # set, rclpy raises RCLError ("context is not valid"): a normal shutdown.
        if rclpy.ok():
            raise
    finally:
        if on_exit is not None:
            try:
                on_exit(nodes)
            except Exception as exc:  # noqa: BLE001 - never lose the shutdown below
                print(f"{prog}: error while closing: {exc}", file=sys.stderr)
        executor.shutdown(timeout_sec=1.0)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return status
