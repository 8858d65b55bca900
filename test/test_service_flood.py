"""Services that never leave a caller hanging (issue 14).

Bursts of concurrent requests from several client processes (each with many clients, all
sent at one signal) against a real analyzer: every request gets exactly one answer, a result
or ``busy: N requests queued``, well within 60 s. The bounded worker's queue and sharing are
checked without ROS.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import threading
import time

import pytest
from bag_checks import set_parameter
from ros_helpers import node_output

from bslip_ros.nodes.request_worker import BoundedWorker, Busy
from bslip_ros.nodes.service_qos import SERVICE_QUEUE_DEPTH

CALLER = textwrap.dedent("""
    import json, sys, time
    import rclpy
    from std_srvs.srv import Trigger
    from bslip_ros.nodes.service_qos import service_qos
    services, n = sys.argv[1].split(","), int(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node(f"flood_{sys.argv[3]}")
    # every client's response reader sees the answers to all clients of the service (DDS
    # filters by client afterwards): its queue must hold the whole burst (service_qos)
    qos = service_qos() if sys.argv[5] == "deep" else rclpy.qos.qos_profile_services_default
    clients = [node.create_client(Trigger, services[i % len(services)], qos_profile=qos)
               for i in range(n)]
    deadline = time.monotonic() + 30
    while not all(c.service_is_ready() for c in clients) and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    settle = time.monotonic() + float(sys.argv[4])  # response readers matched (ros_helpers)
    while time.monotonic() < settle:
        rclpy.spin_once(node, timeout_sec=0.05)
    print("ready", flush=True)
    sys.stdin.readline()
    t0 = time.monotonic()
    futures = [c.call_async(Trigger.Request()) for c in clients]
    answered_at = {}
    while len(answered_at) < n and time.monotonic() - t0 < 60:
        rclpy.spin_once(node, timeout_sec=0.05)
        for i, f in enumerate(futures):
            if f.done() and i not in answered_at:
                answered_at[i] = time.monotonic() - t0
    out = []
    for i, f in enumerate(futures):
        r = f.result() if f.done() else None
        out.append(None if r is None else [r.success, r.message[:120], answered_at[i]])
    print(json.dumps(out), flush=True)
""")


def _flood(services: list[str], per_process: list[int], during=None,  # noqa: ANN001
           settle: float = 2.0, client_qos: str = "deep") -> list:
    procs = [subprocess.Popen([sys.executable, "-c", CALLER, ",".join(services), str(n),
                               str(i), str(settle), client_qos], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for i, n in enumerate(per_process)]
    for p in procs:
        line = p.stdout.readline().strip()
        assert line == "ready", p.stderr.read()
    for p in procs:
        p.stdin.write("\n")
        p.stdin.flush()
    if during is not None:
        during()
    answers = []
    for p in procs:
        stdout, stderr = p.communicate(timeout=120)
        assert p.returncode == 0, stderr
        answers += json.loads(stdout.strip().splitlines()[-1])
    return answers


def _check(answers: list, n: int) -> tuple[int, int]:
    assert len(answers) == n
    missing = [i for i, a in enumerate(answers) if a is None]
    assert not missing, f"{len(missing)} of {n} requests never answered"
    results = [a for a in answers if a[0]]
    busy = [a for a in answers if not a[0] and a[1].startswith("busy: ")]
    for ok, msg, _ in answers:
        assert (ok and msg.startswith("{")) or msg.startswith(("busy: ", "not recording",
                                                                "need at least",
                                                                "already recording")), msg
    assert max(a[2] for a in answers) < 60.0
    return len(results), len(busy)


@pytest.mark.ros
def test_fifty_concurrent_solve_requests_all_answered(launch, ros_node, tmp_path):
    ana = launch(["bslip-analyzer", "--ros-args", "-p", "record:=false", "-p",
                  f"output_dir:={tmp_path}", "-p", "dk:=300.0"], "analyzer")
    node = "/bslip_analyzer"
    # 53 requests from 3 processes; the walker changes twice during the burst, so several
    # distinct solves are asked for at once (the worker shares equal ones, refuses beyond)
    def change() -> None:
        for dk in (310.0, 320.0):
            ok, reason = set_parameter(ros_node, node, "dk", dk)
            assert ok, reason

    t0 = time.monotonic()
    answers = _flood([f"{node}/find_periodic_solution", f"{node}/walking_radius"],
                     [17, 18, 18], during=change, settle=1.0)
    wall = time.monotonic() - t0
    ok, busy = _check(answers, 53)
    assert ok >= 1, answers
    for success, msg, _ in answers:
        if success and '"x_c"' in msg:
            assert '"walker"' in msg
    assert ana.poll() is None, node_output(ana)
    print(f"53 requests: {ok} results, {busy} busy, {wall:.1f} s wall")


@pytest.mark.ros
def test_rapid_start_stop_each_answered_once(launch, tmp_path):
    ana = launch(["bslip-analyzer", "--ros-args", "-p", "record:=false", "-p",
                  f"output_dir:={tmp_path / 'bags'}", "-p", "bag_name:=rapid"], "analyzer")
    node = "/bslip_analyzer"
    answers = _flood([f"{node}/start_recording", f"{node}/stop_recording"], [12, 14],
                     settle=1.0)
    _check(answers, 26)
    starts = [a for i, a in enumerate(answers) if a[0] and '"topics"' in a[1]]
    stops = [a for a in answers if a[0] and '"counts"' in a[1]]
    assert len(starts) - len(stops) in (0, 1) and starts  # alternate: never two bags open
    bags = sorted((tmp_path / "bags").iterdir())
    assert len(bags) == len(starts)  # one bag per successful start, none shared
    assert ana.poll() is None, node_output(ana)


def test_service_queue_depth_covers_the_documented_burst():
    assert SERVICE_QUEUE_DEPTH >= 1000


def test_bounded_worker_shares_equal_jobs_and_refuses_beyond_its_limit():
    gate = threading.Event()
    woken: list[int] = []
    worker = BoundedWorker(limit=3, wake=lambda: woken.append(1))
    calls: list[str] = []

    def job(name: str):  # noqa: ANN202
        def run() -> str:
            calls.append(name)
            gate.wait(10)
            return name
        return run

    shared = [worker.submit("a", job("a")) for _ in range(20)]  # one job, 20 waiters
    b = worker.submit("b", job("b"))
    c = worker.submit("c", job("c"))
    assert worker.queued == 22
    with pytest.raises(Busy, match=r"^busy: 22 requests queued"):
        worker.submit("d", job("d"))
    gate.set()
    assert {f.result(timeout=10) for f in shared} == {"a"}
    assert (b.result(timeout=10), c.result(timeout=10)) == ("b", "c")
    assert calls == ["a", "b", "c"] and worker.queued == 0 and len(woken) == 22
    assert worker.submit("d", job("d")).result(timeout=10) == "d"  # room again
    failing = worker.submit("e", lambda: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        failing.result(timeout=10)
    worker.shutdown()


@pytest.mark.ros
def test_rapid_resets_of_the_simulator_each_answered(launch, tmp_path):
    """30 ~/reset requests from 2 processes at once (issue 14: 10 of 20 answered)."""
    from walker_probe import node_args

    sim = launch(node_args("bslip-simulator", "bslip_simulator", "walker.yaml",
                           publish_rate=100.0, markers_rate=0.0), "sim")
    answers = _flood(["/bslip_simulator/reset"], [14, 16], settle=1.0)
    assert len(answers) == 30 and all(a is not None for a in answers), answers
    assert all(a[0] or a[1].startswith("busy: ") for a in answers), answers
    assert sim.poll() is None, node_output(sim)
