"""Helpers for tests that run real rclpy nodes over real DDS.

- :func:`start_node` / :func:`stop`: run a package executable (a console script such as
  ``bslip-simulator``, or ``[sys.executable, "-m", "bslip_ros.nodes.x"]``) in its own process
  with the session's isolated environment (see conftest.py); its stdout/stderr go to files.
  :func:`stop` always reaps the process (SIGKILL after ``timeout``).
- :func:`node_output`: the child's stdout + stderr, for assertion messages.
- :func:`published_per_topic`: the ``published per topic: {...}`` counts a node (the
  simulator) prints on stderr at exit.
- :func:`ros_context`: an rclpy node + SingleThreadedExecutor in a private ``Context`` of the
  test process, shut down in ``finally``.
- :func:`spin_until`: spin an executor until a predicate holds or a timeout passes.
- Fixtures ``ros_node`` (a :class:`RosTestNode`) and ``launch`` (``launch(argv, name)`` ->
  Popen; every process stopped at teardown, outputs printed if the test failed).

Typical use::

    def test_x(launch, ros_node):
        proc = launch(["bslip-heartbeat", "--ros-args", "-p", "rate:=20.0"], "hb")
        got = []
        ros_node.node.create_subscription(Header, "heartbeat", got.append, 10)
        assert spin_until(ros_node.executor, lambda: got, timeout=10), node_output(proc)
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

#: Directory of this interpreter's scripts (the venv's bin/), searched first for executables.
VENV_BIN = Path(sys.executable).parent


def _resolve(executable: str) -> str:
    """Path of ``executable``: as given if it contains a '/', else from VENV_BIN, else PATH."""
    if "/" in executable:
        return executable
    candidate = VENV_BIN / executable
    if candidate.exists():
        return str(candidate)
    found = shutil.which(executable)
    if found is None:
        raise FileNotFoundError(f"executable {executable!r} not in {VENV_BIN} nor on PATH")
    return found


def start_node(
    argv: list[str],
    name: str,
    log_dir: Path,
    env: dict[str, str] | None = None,
) -> subprocess.Popen:
    """Start ``argv`` as a separate process; stdout/stderr to ``log_dir/<name>.out|.err``.

    The child inherits ``os.environ`` (the session's ROS_DOMAIN_ID etc.) updated with ``env``;
    its stdin is closed. The returned Popen has ``.name``, ``.stdout_path``, ``.stderr_path``.
    """
    log_dir = Path(log_dir)
    log_dir.mkdir(parents=True, exist_ok=True)
    child_env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}
    stdout_path = log_dir / f"{name}.out"
    stderr_path = log_dir / f"{name}.err"
    with open(stdout_path, "wb") as out, open(stderr_path, "wb") as err:
        proc = subprocess.Popen(
            [_resolve(argv[0]), *argv[1:]],
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=err,
            env=child_env,
        )
    proc.name = name
    proc.stdout_path = stdout_path
    proc.stderr_path = stderr_path
    return proc


def stop(proc: subprocess.Popen, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
    """Send ``sig``, wait up to ``timeout`` s, then SIGKILL; always reaps. Returns the exit code.

    A process killed by a signal returns ``-signum`` (subprocess convention); a process that
    had to be SIGKILLed after the timeout returns ``-9``.
    """
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            proc.send_signal(sig)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                proc.kill()
            proc.wait()
    return proc.returncode


def stop_all(procs, sig: int = signal.SIGINT, timeout: float = 10.0) -> list[int]:
    """:func:`stop` for several processes at once: ``sig`` goes to all of them first, then
    each is waited for (``timeout`` s each, then SIGKILL). A node's exit waits (<= 3 s,
    runner.linger) until its reliable subscribers acknowledged its last samples, which
    FastDDS's readers do at the writer's next heartbeat (every 3 s): in parallel those waits
    overlap. Returns the exit codes in order."""
    procs = list(procs)
    for proc in procs:
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(sig)
    return [stop(proc, sig, timeout) for proc in procs]


def wait_text(proc: subprocess.Popen, text: str, timeout: float = 60.0) -> bool:
    """Wait until ``text`` is in the child's stderr (False if it exits or ``timeout`` s pass)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if text in proc.stderr_path.read_text(errors="replace"):
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.05)
    return False


def node_output(proc: subprocess.Popen) -> str:
    """The child's exit status, stdout and stderr as one string (for assertion messages)."""
    parts = [f"--- {getattr(proc, 'name', proc.args)}: exit status {proc.poll()}"]
    for label in ("stdout", "stderr"):
        path = getattr(proc, f"{label}_path", None)
        text = path.read_text(errors="replace") if path and path.exists() else "<none>"
        parts.append(f"--- {label}:\n{text}")
    return "\n".join(parts)


def published_per_topic(proc: subprocess.Popen) -> dict[str, int]:
    """The per-topic publication counts an exited node printed on stderr (the simulator's
    ``[name] published per topic: {"/odom": n, ...}`` line at exit)."""
    marker = "published per topic:"
    for line in proc.stderr_path.read_text(errors="replace").splitlines():
        if marker in line:
            return json.loads(line.split(marker, 1)[1])
    raise AssertionError("no publication counts printed\n" + node_output(proc))


@dataclass
class RosTestNode:
    """An rclpy node with its private context and executor, living in the test process."""

    context: Context
    node: Node
    executor: SingleThreadedExecutor
    #: service clients kept for reuse by :func:`call_service` (``reuse``), by (type, name)
    clients: dict = field(default_factory=dict)


@contextlib.contextmanager
def ros_context(name: str = "bslip_test_probe") -> Iterator[RosTestNode]:
    """Yield a :class:`RosTestNode` in a fresh Context; everything is shut down in ``finally``.

    rclpy's signal handlers are not installed, so Ctrl-C still reaches pytest.
    """
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = executor = None
    try:
        node = rclpy.create_node(name, context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        yield RosTestNode(context, node, executor)
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def spin_until(
    executor: SingleThreadedExecutor,
    predicate: Callable[[], object],
    timeout: float,
    step: float = 0.05,
) -> bool:
    """Spin ``executor`` until ``predicate()`` is truthy or ``timeout`` s pass; returns it."""
    deadline = time.monotonic() + timeout
    while not predicate():
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return bool(predicate())
        executor.spin_once(timeout_sec=min(step, remaining))
    return True


#: After a service reports ready (its request reader matched our writer), the server may not
#: have matched our *response* reader yet; a request answered in that window is lost
#: (rmw_fastrtps: "failed to send response (timeout)"). Settle this long before calling.
SERVICE_SETTLE_SECONDS = 0.5


def call_service(handle: RosTestNode, srv_type, name: str, request, timeout: float = 20.0,
                 idempotent: bool = False, answer_timeout: float = 5.0,
                 reuse: bool | None = None):
    """Call service ``name`` from the test node and return its response.

    Waits until the service is ready, settles (SERVICE_SETTLE_SECONDS), calls, and waits up to
    ``timeout`` s for the answer. An ``idempotent`` request (parameters, queries) is re-sent
    every ``answer_timeout`` s without an answer, which recovers from a response lost in the
    discovery race above; others are sent once.

    ``reuse`` (default: ``idempotent``) keeps the client in ``handle.clients``: the next call
    of the same service, while it is still ready, skips the wait and the settle (the server
    matched this client's response reader already). Only a server restarted under the same
    name could miss a reused client's first request: the idempotent retry covers that, so a
    caller passes ``reuse=True`` for another request only while its server stays the same."""
    reuse = idempotent if reuse is None else reuse
    key = (srv_type, name)
    client = handle.clients.pop(key, None) if reuse else None
    if client is not None and client.service_is_ready():
        handle.clients[key] = client
        return _call(handle, client, name, request, timeout, idempotent, answer_timeout)
    client = client or handle.node.create_client(srv_type, name)
    kept = False
    try:
        assert spin_until(handle.executor, client.service_is_ready, timeout), \
            f"service {name} not available within {timeout} s"
        spin_until(handle.executor, lambda: False, SERVICE_SETTLE_SECONDS)
        response = _call(handle, client, name, request, timeout, idempotent, answer_timeout)
        if reuse:
            handle.clients[key] = client
            kept = True
        return response
    finally:
        if not kept:
            handle.node.destroy_client(client)


def _call(handle: RosTestNode, client, name: str, request, timeout: float, idempotent: bool,
          answer_timeout: float):
    """Send ``request`` on a ready ``client``; its answer (see :func:`call_service`)."""
    deadline = time.monotonic() + timeout
    while True:
        future = client.call_async(request)
        wait = min(answer_timeout if idempotent else timeout,
                   max(deadline - time.monotonic(), 0.1))
        if spin_until(handle.executor, future.done, wait):
            return future.result()
        client.remove_pending_request(future)
        assert idempotent and time.monotonic() < deadline, f"{name}: no answer in {timeout} s"


@pytest.fixture
def ros_node() -> Iterator[RosTestNode]:
    """An rclpy node + executor in the test process (private Context), for one test."""
    with ros_context() as handle:
        yield handle


@pytest.fixture
def launch(request: pytest.FixtureRequest, tmp_path: Path):
    """``launch(argv, name, env=None) -> Popen``: start processes, stopped at teardown.

    At teardown every still-running process gets SIGINT (SIGKILL after 10 s) and is reaped;
    if the test failed, each process's output is printed (shown in pytest's report).
    """
    procs: list[subprocess.Popen] = []

    def _launch(argv: list[str], name: str, env: dict[str, str] | None = None):
        proc = start_node(argv, name, tmp_path / "nodes", env)
        procs.append(proc)
        return proc

    yield _launch
    stop_all(procs)
    report = getattr(request.node, "rep_call", None)
    if report is None or report.failed:
        for proc in procs:
            print(node_output(proc))
