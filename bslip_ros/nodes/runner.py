"""Process entry for the bslip nodes: init, build, spin, clean shutdown, clear errors.

:func:`run_nodes` is what every ``main()`` here calls (simulator, controller, bringup): it
initialises rclpy with the command line (``--ros-args --params-file FILE -p name:=value``),
builds the nodes, spins them in one executor until SIGINT / SIGTERM / external shutdown
or until a node says it is finished (``node.finished`` true), and destroys everything in
``finally``. Before ``rclpy.init`` (so without touching DDS), :func:`preflight` answers
``--help`` from the spec and refuses unknown parameters and bad params files
(:mod:`bslip_ros.parameters.ros_args`).

Exit status (:mod:`bslip_ros.exit_codes`): 0 on a normal stop, 2 with one line on stderr for
a bad command line, parameter file or parameter value (never a traceback), 3 when a node
finished because its walk failed (``node.failed`` true; the reason is printed).

Signals: the first SIGINT / SIGTERM asks the loop to end (the nodes then deliver what they
published and close their files); further signals are counted and ignored, so no number of
them prints a traceback.

Executor: one policy for every executable, :data:`EXECUTOR` (chosen by
``bench/bench_executor.py``; figures in docs/nodes.md).
"""

from __future__ import annotations

import atexit
import os
import signal
import sys
import tempfile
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

from bslip_ros.exit_codes import EXIT_OK, EXIT_USAGE, EXIT_WALK_FAILED
from bslip_ros.nodes.parameters import NodeParameterError
from bslip_ros.parameters.entry import EARLY_SIGNALS
from bslip_ros.parameters.help import handle_help
from bslip_ros.parameters.nodes import EXECUTABLES
from bslip_ros.parameters.ros_args import (
    RosArgsError,
    check_ros_args,
    namespaced_node_params,
    with_walker_clock,
)

#: The executor of every bslip executable: ``"single"`` (rclpy's SingleThreadedExecutor, the
#: analyzer draining its subscription queues in its callbacks). Measured against the
#: EventsExecutor by bench/bench_executor.py (published == recorded over repeated runs;
#: docs/nodes.md).
EXECUTOR = "single"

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


#: the params-file notes printed so far (each once per process)
_NOTED: set[str] = set()


def preflight(prog: str, argv: Sequence[str], description: str, options: str = "") -> int | None:
    """``--help`` (print the parameters, return 0) and the ``--ros-args`` check (print why,
    return 2; its notes once on stderr) for executable ``prog``; None = go on. Touches no DDS."""
    if handle_help(prog, description, argv, options):
        return EXIT_OK
    try:
        notes = check_ros_args(argv, EXECUTABLES[prog])
    except RosArgsError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    for note in notes:
        if note not in _NOTED:  # bslip-bringup checks twice: each note once
            _NOTED.add(note)
            print(f"{prog}: note: {note}", file=sys.stderr)
    return None


def ros_init_args(prog: str, argv: Sequence[str]) -> list[str]:
    """The arguments for ``rclpy.init``: a namespaced walker's clock is its own
    (``-r /clock:=clock``, :func:`~bslip_ros.parameters.ros_args.with_walker_clock`), and
    ``-p <our node>:name:=value`` still reaches that node in a namespace (moved into a params
    file, :func:`~bslip_ros.parameters.ros_args.namespaced_node_params`; removed at exit)."""
    args, text = namespaced_node_params(argv, EXECUTABLES[prog])
    return with_walker_clock(args + generated_params_file(text))


def generated_params_file(text: str, prefix: str = "bslip_node_params_") -> list[str]:
    """``["--ros-args", "--params-file", <path>]`` of a temporary params file holding
    ``text`` (removed at exit); ``[]`` when ``text`` is empty."""
    if not text:
        return []
    fd, path = tempfile.mkstemp(prefix=prefix, suffix=".yaml")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    atexit.register(lambda: os.path.exists(path) and os.unlink(path))
    return ["--ros-args", "--params-file", path]


def make_executor(kind: str = EXECUTOR) -> Executor:
    """``"single"`` (SingleThreadedExecutor) or ``"events"`` (rclpy.experimental)."""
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
    executor: str | Callable[[list[Node]], str] = EXECUTOR,
    description: str = "",
    options: str = "",
) -> int:
    """Build the nodes from ``factories`` and spin them until shutdown (see module docstring).

    ``--help`` and the ``--ros-args`` check come first (:func:`preflight`, with
    ``description`` and the executable's own ``options`` text for the help). When any node
    has a true ``finished`` attribute (e.g. the simulator after ``max_strides`` with
    ``shutdown_on_done``), the loop ends and ``on_finished(nodes)`` is called before the
    nodes are destroyed; the status is :data:`EXIT_WALK_FAILED` when a node's ``failed``
    attribute is true (its ``reason`` is printed). ``on_exit(nodes)`` runs in ``finally`` on
    every exit (close files). ``executor`` is an executor kind (:func:`make_executor`) or
    a function of the built nodes that returns one (e.g. from a node's parameter).
    """
    argv = list(sys.argv if args is None else args)
    early = preflight(prog, argv, description, options)
    if early is not None:
        return early
    stop = threading.Event()

    def on_signal(signum: int, _frame: object) -> None:
        stop.set()  # the first asks the loop to end; repeats change nothing (never raise)

    if not _init_rclpy(prog, argv):
        return EXIT_USAGE
    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    if EARLY_SIGNALS:  # a signal while the executable was still loading
        stop.set()
    nodes: list[Node] = []
    spinner: Executor | None = None
    status = EXIT_OK
    try:
        for factory in factories:
            if stop.is_set():
                break
            try:
                nodes.append(factory())
            except CONFIG_ERRORS + (StartupError, ValueError) as exc:
                # bad parameters, no periodic gait, ... (ValueError: the core's ParameterError)
                print(f"{prog}: error: {exc}", file=sys.stderr)
                return EXIT_USAGE
        spinner = _spinner(executor, nodes)
        while rclpy.ok() and not stop.is_set():
            spinner.spin_once(timeout_sec=0.05)
            if any(getattr(node, "finished", False) for node in nodes):
                linger(spinner, nodes)
                if on_finished is not None:
                    on_finished(nodes)
                status = walk_status(prog, nodes)
                break
        else:
            if stop.is_set() and rclpy.ok():  # SIGINT / SIGTERM: deliver what was published
                linger(spinner, nodes, LINGER_ON_SIGNAL_SECONDS)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except CONFIG_ERRORS + (StartupError,) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        status = EXIT_USAGE
    except RuntimeError:
        # A signal shuts the context down; if that lands while the executor builds its wait
        # set, rclpy raises RCLError ("context is not valid"): a normal shutdown.
        if rclpy.ok():
            raise
    finally:
        _shut_down(prog, nodes, spinner, on_exit)
        for sig, handler in previous.items():
            # an executable keeps ignoring signals until it has exited (a late SIGINT under
            # Python's default handler would print a KeyboardInterrupt traceback)
            signal.signal(sig, signal.SIG_IGN if _is_main(argv) else handler)
    return status


def _init_rclpy(prog: str, argv: list[str]) -> bool:
    """rclpy.init with the command line and without rclpy's signal handlers (they would raise
    KeyboardInterrupt inside whatever callback runs; ours only ask the loop to end); False
    (and why on stderr) for an unreadable --params-file or bad --ros-args."""
    try:
        rclpy.init(args=ros_init_args(prog, argv),
                   signal_handler_options=SignalHandlerOptions.NO)
    except RuntimeError as exc:  # RCLError
        print(f"{prog}: error: {str(exc).splitlines()[0]}", file=sys.stderr)
        return False
    return True


def _shut_down(prog: str, nodes: list[Node], spinner: Executor | None,
               on_exit: Callable[[list[Node]], None] | None) -> None:
    """``on_exit(nodes)`` (close files; an error there is printed, never raised), then stop
    the executor, destroy the nodes and shut rclpy down."""
    if on_exit is not None:
        try:
            on_exit(nodes)
        except Exception as exc:  # noqa: BLE001 - never lose the shutdown below
            print(f"{prog}: error while closing: {exc}", file=sys.stderr)
    if spinner is not None:
        spinner.shutdown(timeout_sec=1.0)
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown()


def _spinner(executor: str | Callable[[list[Node]], str], nodes: list[Node]) -> Executor:
    """The executor of ``nodes`` (``executor``: a kind, or the kind the built nodes ask for),
    with every node that does not spin itself (``node.spins_itself``) added; in a
    SingleThreadedExecutor a node with a ``drain`` attribute may drain its queues."""
    kind = executor(nodes) if callable(executor) else executor
    spinner = make_executor(kind)
    for node in nodes:
        if getattr(node, "spins_itself", False):
            continue
        if kind == "single" and hasattr(node, "drain"):
            node.drain = True  # safe: every callback runs in this one thread
        spinner.add_node(node)
    return spinner


def _is_main(argv: Sequence[str]) -> bool:
    """Whether ``argv`` is this process's own command line (an executable, not a test)."""
    return list(argv) == list(sys.argv)


def walk_status(prog: str, nodes: Sequence[Node]) -> int:
    """:data:`EXIT_WALK_FAILED` (and the reason on stderr) when a node's walk failed."""
    for node in nodes:
        if getattr(node, "failed", False):
            reason = getattr(node, "reason", "") or "unknown reason"
            print(f"{prog}: the walk failed: {reason}", file=sys.stderr)
            return EXIT_WALK_FAILED
    return EXIT_OK
