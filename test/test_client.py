"""``WalkerClient`` against real nodes over DDS (``bslip-bringup`` in its own process).

Every answer is typed and checked against the core (``bslip_ros.model``), not against the
node's own output: the periodic solution of the analyzer equals ``find_periodic`` for the
configured walker, the measured walking radius equals the core's, a walker parameter set
through the client changes what the analyzer solves for. A missing node gives a typed
UNAVAILABLE within its timeout, a server that never answers a typed TIMEOUT.
"""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from ros_helpers import node_output, start_node, stop
from std_srvs.srv import Trigger

from bslip_ros.client import Outcome, WalkerClient
from bslip_ros.model import find_periodic, reference_walker

pytestmark = pytest.mark.ros

CONFIG = Path(__file__).resolve().parents[1] / "config"


@pytest.fixture(scope="module")
def walker(tmp_path_factory):
    """A circling walker (config/circle.yaml) in one ``bslip-bringup`` process, 4x real
    time, analyzer not recording until asked; and a client."""
    tmp = tmp_path_factory.mktemp("client")
    argv = ["bslip-bringup", "--ros-args", "--params-file", str(CONFIG / "circle.yaml"),
            "-p", "bslip_simulator:real_time_factor:=4.0",
            "-p", "bslip_simulator:markers_rate:=0.0",
            "-p", "bslip_analyzer:record:=false",
            "-p", f"bslip_analyzer:output_dir:={tmp / 'bags'}"]
    proc = start_node(argv, "bringup", tmp / "nodes")
    client = WalkerClient(timeout=20.0)
    try:
        yield proc, client, tmp
    finally:
        client.close()
        stop(proc)
        print(node_output(proc))


def test_find_periodic_solution_is_typed_and_equals_the_core(walker):
    proc, client, _ = walker
    ready = client.wait_until_ready()
    assert ready.ok and ready.outcome is Outcome.SUCCEEDED, (ready.reason, node_output(proc))
    sol = client.find_periodic_solution()
    assert sol.outcome is Outcome.SUCCEEDED, (sol.reason, node_output(proc))
    core = find_periodic(reference_walker("A", 0.05, dbeta=math.radians(2.0)))
    assert isinstance(sol.x_c, np.ndarray) and sol.x_c.shape == (5,)
    assert np.abs(sol.x_c - core.xc).max() < 1e-9
    assert sol.radius == pytest.approx(core.metrics.radius, rel=1e-9)
    assert sol.curvature == pytest.approx(core.metrics.curvature, rel=1e-9)
    assert not sol.straight and sol.stable == bool(core.stable)
    assert len(sol.eigenvalues) == 4 and all(isinstance(e, complex) for e in sol.eigenvalues)
    assert sol.max_abs_eig == pytest.approx(max(abs(e) for e in sol.eigenvalues))
    assert sol.residual < 1e-9 and sol.policy == "bo"
    assert sol.walker["beta1"] == pytest.approx(0.05 + math.radians(1.0))


def test_walking_radius_measured_equals_the_core(walker):
    proc, client, _ = walker
    deadline = time.monotonic() + 40.0
    while True:
        r = client.walking_radius()
        if r.ok and r.n_strides >= 2 or time.monotonic() > deadline:
            break
        # fewer than 2 stride poses so far: a typed refusal ("need at least 2 stride poses"),
        # or (just 2 poses) a radius of one stride; ask again
        assert r.outcome in (Outcome.FAILED, Outcome.SUCCEEDED), r
        assert r.ok or "need at least 2 stride poses" in r.reason, r
        time.sleep(0.5)
    assert r.ok, (r.reason, node_output(proc))
    core = find_periodic(reference_walker("A", 0.05, dbeta=math.radians(2.0))).metrics.radius
    assert r.radius_mean == pytest.approx(core, rel=1e-5)
    assert r.model_radius == pytest.approx(core, rel=1e-9)
    assert abs(r.relative_difference) < 1e-5
    assert len(r.radius_per_stride) == r.n_strides == len(r.stride_stamps) - 1


def test_start_and_stop_recording(walker):
    proc, client, tmp = walker
    started = client.start_recording()
    assert started.ok, (started.reason, node_output(proc))
    assert Path(started.bag).parent == tmp / "bags" and "/odom" in started.topics
    again = client.start_recording()
    assert again.outcome is Outcome.FAILED and "already recording" in again.reason
    time.sleep(1.0)
    stopped = client.stop_recording()
    assert stopped.ok, stopped.reason
    assert stopped.bag == started.bag and (Path(stopped.bag) / "metadata.yaml").exists()
    assert stopped.counts["/odom"] > 0 and stopped.messages == sum(stopped.counts.values())
    not_recording = client.stop_recording()
    assert not_recording.outcome is Outcome.FAILED and not_recording.reason == "not recording"


def test_reset(walker):
    _, client, _ = walker
    r = client.reset()
    assert r.ok and "reset to the start state" in r.message, r


def test_set_walker_parameters_reach_every_node(walker):
    proc, client, _ = walker
    refused = client.set_walker_parameters({"dbeta_deg": 99.0})
    assert refused.outcome is Outcome.FAILED and "dbeta_deg" in refused.reason, refused
    res = client.set_walker_parameters({"dbeta_deg": 1, "dk": 200})  # ints for doubles: ok
    assert res.ok, (res.reason, node_output(proc))
    assert set(res.per_node) == {"bslip_simulator", "bslip_controller", "bslip_analyzer"}
    for node in res.per_node:
        got = client.get_parameters(node, ["dbeta_deg", "dk"])
        assert got.ok and got.values == {"dbeta_deg": 1.0, "dk": 200.0}, got
    core = find_periodic(reference_walker("A", 0.05, dk=200.0, dbeta=math.radians(1.0)))
    sol = client.find_periodic_solution()
    assert sol.ok and np.abs(sol.x_c - core.xc).max() < 1e-9, sol
    missing = client.get_parameters("bslip_simulator", ["no_such_parameter"])
    assert missing.outcome is Outcome.FAILED and "no_such_parameter" in missing.reason


def test_a_missing_node_is_unavailable_within_the_timeout():
    with WalkerClient(namespace="/nobody_here", timeout=1.0) as client:
        t0 = time.monotonic()
        sol = client.find_periodic_solution()
        assert sol.outcome is Outcome.UNAVAILABLE and not sol and "/nobody_here" in sol.reason
        assert time.monotonic() - t0 < 3.0
        assert np.all(np.isnan(sol.x_c))
        params = client.set_walker_parameters({"dk": 1.0})
        assert params.outcome is Outcome.UNAVAILABLE
        ready = client.wait_until_ready(timeout=0.5)
        assert ready.outcome is Outcome.UNAVAILABLE
        assert "bslip_simulator, bslip_controller, bslip_analyzer" in ready.reason


def test_a_server_that_never_answers_times_out():
    """A Trigger service in a context nobody spins: discoverable, never answering."""
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("bslip_simulator", namespace="/mute", context=context)
        node.create_service(Trigger, "~/reset", lambda req, resp: resp)
        with WalkerClient(namespace="mute", timeout=6.0, resend=1.0) as client:
            t0 = time.monotonic()
            r = client.reset()
            assert r.outcome is Outcome.TIMEOUT, r
            assert 5.9 < time.monotonic() - t0 < 10.0
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_busy_and_unreadable_answers_are_typed():
    """A stand-in analyzer answering "busy: ..." and a JSON of the wrong shape."""
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    executor = SingleThreadedExecutor(context=context)
    stop_spin = threading.Event()
    try:
        node = rclpy.create_node("bslip_analyzer", namespace="/standin", context=context)

        calls = {"walking_radius": 0, "find_periodic_solution": 0}

        def answer(service: str, success: bool, message: str):  # noqa: ANN202
            def callback(request, response):  # noqa: ANN001, ANN202
                calls[service] += 1
                response.success, response.message = success, message
                return response
            node.create_service(Trigger, f"~/{service}", callback)

        answer("walking_radius", False, "busy: solving")
        answer("find_periodic_solution", True, '{"x_c": 1}')
        executor.add_node(node)
        spinner = threading.Thread(target=lambda: [executor.spin_once(timeout_sec=0.05)
                                                   for _ in iter(stop_spin.is_set, True)])
        spinner.start()
        with WalkerClient(namespace="standin", timeout=4.0) as client:
            t0 = time.monotonic()
            busy = client.walking_radius()  # asked again until the timeout, then BUSY
            assert busy.outcome is Outcome.BUSY and busy.reason == "busy: solving", busy
            assert 3.5 < time.monotonic() - t0 < 8.0 and busy.seconds < 4.5
            assert calls["walking_radius"] > 3
            bad = client.find_periodic_solution()
            assert bad.outcome is Outcome.INVALID and "unreadable answer" in bad.reason, bad
        stop_spin.set()
        spinner.join()
        executor.shutdown()
        node.destroy_node()
    finally:
        stop_spin.set()
        rclpy.try_shutdown(context=context)
