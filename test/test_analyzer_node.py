"""The analyzer node over real DDS in separate processes.

Recording: a stand-in walker publisher (test/fake_walker.py, the simulator's topics and
types, 1 kHz) -> ``bslip-analyzer``: zero loss per topic, the bag complete after SIGINT and
SIGTERM, readable after SIGKILL + ``bslip bag-reindex`` (at most ~1 s lost), a restarted
analyzer records again, unsafe bag names refused. Services: ``~/find_periodic_solution``
against the core for straight, circling and unstable gaits, SetParameters, failures.
End to end: simulator + controller + analyzer, the bag read back by both readers and its
measured radius equal to ``bslip solve``'s.
"""

from __future__ import annotations

import json
import math
import os
import signal
import sys
import time
from pathlib import Path

import pytest
import yaml
from bag_checks import (
    assert_diagnostics_complete_after_start,
    bslip,
    bslip_json,
    call_trigger,
    check_bag,
    set_parameter,
    wait_radius,
)
from ros_helpers import node_output, published_per_topic, spin_until, stop
from std_msgs.msg import Float64MultiArray

from bslip_ros.bags.recorder import WALKER_INFO_TOPIC, WALKER_TOPIC_TYPES
from bslip_ros.results import Solution

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]
FAKE = [sys.executable, str(REPO / "test" / "fake_walker.py")]
NODE = "/bslip_analyzer"
ALL_TYPES = {("/" + k if not k.startswith("/") else k): v for k, v in WALKER_TOPIC_TYPES.items()}


def _analyzer(launch, out: Path, *params: str, name: str = "analyzer"):
    argv = ["bslip-analyzer", "--ros-args", "-p", f"output_dir:={out}"]
    for p in params:
        argv += ["-p", p]
    return launch(argv, name)


def _wait_text(proc, text: str, timeout: float = 30.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if text in proc.stderr_path.read_text(errors="replace") + \
                proc.stdout_path.read_text(errors="replace"):
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.05)
    return False


def _json_lines(proc) -> list[dict]:
    return [json.loads(line) for line in proc.stdout_path.read_text().splitlines()
            if line.startswith("{")]


def assert_no_loss(published: dict[str, int], recorded: dict[str, int],
                   bag: Path | None = None) -> None:
    """Every topic complete, /clock included (recorded RELIABLE).

    With ``bag`` (a simulator's run) ``/diagnostics`` is checked by its sequence numbers:
    complete from the start of the walk (see :func:`assert_diagnostics_complete_after_start`).
    """
    for topic, n in published.items():
        if topic == "/diagnostics" and bag is not None:
            assert_diagnostics_complete_after_start(bag, n)
        else:
            assert recorded[topic] == n, f"{topic}: published {n}, recorded {recorded[topic]}"


def _only_bag(out: Path) -> Path:
    bags = [p for p in out.iterdir() if p.is_dir()]
    assert len(bags) == 1, bags
    return bags[0]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["sigint", "sigterm"])
def test_records_1khz_without_loss_and_closes_on_signal(launch, ros_node, tmp_path, sig):
    out = tmp_path / "bags"
    analyzer = _analyzer(launch, out, "bag_name:=run", "radius_window:=4")
    assert _wait_text(analyzer, "recording"), node_output(analyzer)
    seconds = 3.0 if sig == signal.SIGINT else 2.0
    fake = launch([*FAKE, "--rate", "1000", "--duration", str(seconds), "--radius", "20"],
                  "fake")
    assert fake.wait(timeout=60) == 0, node_output(fake)
    assert _json_lines(fake)[-1]["acked"], node_output(fake)  # the recorder acked all
    published = _json_lines(fake)[-1]["counts"]

    radius = wait_radius(ros_node, min(4, published["/stride"] - 1))
    assert radius["window"] == 4
    assert math.isclose(radius["radius_mean"], 20.0, rel_tol=1e-9)  # the fake's circle
    assert radius["model_radius"] is None and radius["model_straight"]  # default walker

    assert stop(analyzer, sig) == 0, node_output(analyzer)
    assert "Traceback" not in node_output(analyzer)
    bag = _only_bag(out)
    assert bag.name == "run"
    counts = check_bag(bag, ALL_TYPES)
    assert_no_loss(published, counts)
    assert published["/odom"] == 1000 * seconds + 1
    assert counts["/leg1/placement"] == 0  # no controller here: present, with its type, empty
    assert counts[WALKER_INFO_TOPIC] == 1


def test_sigkill_then_reindex_and_restarted_analyzer_records_again(launch, ros_node, tmp_path):
    out = tmp_path / "bags"
    first = _analyzer(launch, out, "bag_name:=run", "chunk_seconds:=0.25", name="first")
    assert _wait_text(first, "recording"), node_output(first)
    # the fake's KEEP_LAST 5000 (the simulator's default) lets its writer repair samples the
    # late-joining second analyzer missed while matching; with 1000 (a 1 s repair window at
    # 1 kHz) 5 of 60 rejoins after a SIGKILL lost samples early on (bench/bench_rejoin.py)
    fake = launch([*FAKE, "--rate", "1000", "--duration", "10"], "fake")
    assert _wait_text(fake, "start_wall"), node_output(fake)
    start_wall = _json_lines(fake)[0]["start_wall"]
    time.sleep(2.0)
    killed_at = time.time() - start_wall  # sim seconds published by now (speed 1)
    assert stop(first, signal.SIGKILL) == -9
    second = _analyzer(launch, out, "bag_name:=run", name="second")  # publisher keeps going
    assert _wait_text(second, "recording"), node_output(second)
    assert fake.wait(timeout=60) == 0, node_output(fake)
    assert stop(second, signal.SIGINT) == 0, node_output(second)

    torn, again = out / "run", out / "run_1"
    assert not (torn / "metadata.yaml").exists()
    r = bslip("bag-reindex", str(torn))
    assert r.returncode == 0, r.stderr
    counts = check_bag(torn, ALL_TYPES)
    # everything but the chunk in flight: contiguous stamps from 0, at most ~1 s missing
    from rosbags.highlevel import AnyReader

    with AnyReader([torn]) as reader:
        odom = [t for c, t, _ in reader.messages() if c.topic == "/odom"]
    assert odom == [i * 1_000_000 for i in range(len(odom))]
    # lost: the chunk in flight (0.25 s) + the recorder's lag behind the publisher at the kill
    assert counts["/odom"] * 1e-3 > killed_at - 2.0, (counts["/odom"], killed_at)
    # the restarted analyzer recorded the rest of the run without restarting the publisher
    later = check_bag(again, ALL_TYPES)
    with AnyReader([again]) as reader:
        odom = [t for c, t, _ in reader.messages() if c.topic == "/odom"]
    assert len(odom) > 500 and odom[-1] == 10_000_000_000  # up to the publisher's last sample
    missing = sorted(set(range(odom[0], odom[-1] + 1, 1_000_000)) - set(odom))
    ms = [(t - odom[0]) // 1_000_000 for t in missing]
    assert not missing, f"{len(missing)} missing, ms after the first: {ms[:5]} .. {ms[-5:]}"
    assert later["/stride"] >= 2


def test_unsafe_bag_names_refused(launch, ros_node, tmp_path):
    out = tmp_path / "sub" / "bags"
    bad = _analyzer(launch, out, "bag_name:=../escape", name="bad")
    assert bad.wait(timeout=30) == 2, node_output(bad)
    err = bad.stderr_path.read_text()
    assert "bag_name" in err and "Traceback" not in err
    assert not (tmp_path / "sub" / "escape").exists() and not out.exists()

    analyzer = _analyzer(launch, out, "record:=false", "bag_name:=ok")
    for name in ("../x", "a/b", "/tmp/abs", ".."):
        ok, reason = set_parameter(ros_node, NODE, "bag_name", name)
        assert not ok and "bag_name" in reason, (name, reason)
    ok, msg = call_trigger(ros_node, f"{NODE}/stop_recording")
    assert not ok and "not recording" in msg
    ok, msg = call_trigger(ros_node, f"{NODE}/start_recording")
    assert ok, msg
    assert json.loads(msg)["bag"] == str((out / "ok").resolve())
    ok, msg = call_trigger(ros_node, f"{NODE}/start_recording")
    assert not ok and "already recording" in msg
    ok, msg = call_trigger(ros_node, f"{NODE}/stop_recording")
    assert ok, msg
    assert sorted(p.name for p in out.iterdir()) == ["ok"]
    assert {p.name for p in tmp_path.iterdir()} == {"nodes", "sub"}  # nodes: process logs
    assert [p.name for p in (tmp_path / "sub").iterdir()] == ["bags"]
    assert (out / "ok" / "metadata.yaml").exists()
    assert analyzer.poll() is None, node_output(analyzer)


# ---------------------------------------------------------------------------------------------
GAITS = {  # name: (analyzer parameters, core reference_walker kwargs)
    "A straight": ({}, {}),
    "A circle dbeta=2deg": ({"dbeta_deg": 2.0}, {"dbeta": math.radians(2.0)}),
    "A dk=3000 (unstable)": ({"dk": 3000.0}, {"dk": 3000.0}),
    "A E=800 J (unstable)": ({"energy": 800.0}, {"energy": 800.0}),
}


def _solve(answer: str) -> dict:
    return json.loads(answer)


def test_find_periodic_solution_agrees_with_core(launch, ros_node, tmp_path):
    from bslip_ros.model import find_periodic, reference_walker

    analyzer = _analyzer(launch, tmp_path, "record:=false")
    latest: list[Float64MultiArray] = []
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    ros_node.node.create_subscription(Float64MultiArray, f"{NODE}/periodic_solution",
                                      latest.append, latched)
    # solved at start-up without a request: the reference walker, straight (radius inf)
    assert spin_until(ros_node.executor, lambda: latest, timeout=30), node_output(analyzer)
    assert latest[-1].data[16] == math.inf and latest[-1].data[14] == 1.0
    for name, (params, kwargs) in GAITS.items():
        for key in ("dbeta_deg", "dk", "energy"):  # back to the reference, then this gait
            ok, reason = set_parameter(ros_node, NODE, key, float(params.get(
                key, {"energy": 816.0}.get(key, 0.0))))
            assert ok, (name, key, reason)
        ok, msg = call_trigger(ros_node, f"{NODE}/find_periodic_solution")
        assert ok, (name, msg)
        got = _solve(msg)
        ref = find_periodic(reference_walker(**kwargs))
        assert got["stable"] == ref.stable, name
        assert got["x_c"]["z"] == pytest.approx(ref.xc[0], abs=1e-9)
        assert [got["x_c"][k] for k in ("z", "zdot", "v", "l1", "zeta")] == \
            pytest.approx(list(ref.xc), abs=1e-8)
        key = (lambda z: (round(abs(z), 6), round(z.imag, 6)))  # noqa: E731
        eig = sorted((complex(*e) for e in got["eigenvalues"]), key=key)
        want = sorted((complex(e) for e in ref.eigenvalues), key=key)
        assert max(abs(a - b) for a, b in zip(eig, want, strict=True)) < 1e-6, (eig, want)
        assert got["max_abs_eig"] == pytest.approx(ref.max_abs_eigenvalue, abs=1e-6)
        assert got["curvature"] == pytest.approx(ref.metrics.curvature, abs=1e-9)
        if math.isinf(ref.metrics.radius):
            assert got["radius"] is None and got["straight"]
        else:
            assert got["radius"] == pytest.approx(ref.metrics.radius, rel=1e-6)
        assert spin_until(ros_node.executor, lambda g=got: latest and Solution.from_array(
            [d.label for d in latest[-1].layout.dim], latest[-1].data).radius ==
            pytest.approx(g["radius"] if g["radius"] is not None else math.inf),
            timeout=10), name
        labels = [d.label for d in latest[-1].layout.dim]
        assert labels[:5] == ["z", "zdot", "v", "l1", "zeta"]
        assert latest[-1].data[labels.index("stable")] == float(got["stable"])
    # physical checks independent of the code: docs/model.md's typical x_c of A(0.05), stability
    # of the straight reference (paper: stable under BO), dbeta = 2 deg turns right (ROS < 0)
    ok, msg = call_trigger(ros_node, f"{NODE}/find_periodic_solution")
    assert _solve(msg)["stable"] is False  # the last gait, E = 800 J
    set_parameter(ros_node, NODE, "energy", 816.0)
    ok, msg = call_trigger(ros_node, f"{NODE}/find_periodic_solution")
    ref = _solve(msg)
    assert [ref["x_c"][k] for k in ("z", "zdot", "v", "l1", "zeta")] == pytest.approx(
        [0.934, 0.438, 1.258, 0.947, 0.110], abs=2e-3)
    assert ref["stable"] and ref["straight"]

    # bad updates refused with a reason naming the parameter; the node keeps its values
    for key, value in (("dk", math.nan), ("k1", -5.0), ("alpha1_deg", 95.0),
                       ("energy", "abc"), ("config", "Z")):
        ok, reason = set_parameter(ros_node, NODE, key, value)
        assert not ok and key in reason, (key, reason)
    ok, msg = call_trigger(ros_node, f"{NODE}/find_periodic_solution")
    assert ok and _solve(msg)["x_c"] == ref["x_c"]
    # a valid walker without a periodic gait: success false with the reason, node alive
    ok, reason = set_parameter(ros_node, NODE, "dbeta_deg", 30.0)
    assert ok, reason
    ok, msg = call_trigger(ros_node, f"{NODE}/find_periodic_solution")
    assert not ok and "no periodic solution" in msg
    ok, msg = call_trigger(ros_node, f"{NODE}/walking_radius")
    assert not ok and "stride" in msg  # no strides recorded
    assert analyzer.poll() is None, node_output(analyzer)


# ---------------------------------------------------------------------------------------------
CIRCLE = REPO / "config" / "circle.yaml"
#: extra analyzer parameters for the end-to-end test, e.g. E2E_EXTRA="executor:=events" to
#: compare executors (README "Analyzer and bags")
E2E_EXTRA = [a for p in os.environ.get("E2E_EXTRA", "").split() for a in ("-p", p)]


def test_end_to_end_simulator_controller_analyzer(launch, ros_node, tmp_path):
    """Asymmetric circle gait (config/circle.yaml: dbeta = 2 deg, lockstep external
    controller): N strides recorded; both readers agree with metadata.yaml; the radius of
    ``bslip analyze-bag`` equals ``bslip solve``'s within 0.1 %."""
    out = tmp_path / "bags"
    n_strides = 8
    analyzer = launch(["bslip-analyzer", "--ros-args", "--params-file", str(CIRCLE),
                       "-p", f"output_dir:={out}", "-p", "bag_name:=circle",
                       *E2E_EXTRA], "analyzer")
    assert _wait_text(analyzer, "recording"), node_output(analyzer)
    controller = launch(["bslip-controller", "--ros-args", "--params-file", str(CIRCLE)],
                        "controller")
    # no wait for the recorder to match the controller: the simulator's hold covers only its
    # own topics, but placements are TRANSIENT_LOCAL (docs/placement.md), so a recorder that
    # matches the controller late still records the first ones (CI once lost the first 3 of
    # 8 placements to that discovery race when they were VOLATILE)
    # the file's node block would win over -p: write the run's settings into a copy
    cfg = yaml.safe_load(CIRCLE.read_text())
    cfg["/**/bslip_simulator"]["ros__parameters"].update(
        max_strides=n_strides, shutdown_on_done=True, real_time_factor=1.0,
        wait_for_subscribers=1, wait_for_all_topics=True)
    run_yaml = tmp_path / "run.yaml"
    run_yaml.write_text(yaml.safe_dump(cfg))
    sim = launch(["bslip-simulator", "--ros-args", "--params-file", str(run_yaml)], "simulator")
    assert sim.wait(timeout=90) == 0, node_output(sim)
    published = published_per_topic(sim)
    # the simulator exited only after the recorder had acknowledged every sample
    assert "all acknowledged: true" in sim.stderr_path.read_text(), node_output(sim)
    # the controller first: its exit waits until the recorder acknowledged its placements
    # (the simulator's waited for its own topics only)
    assert stop(controller) == 0, node_output(controller)
    assert stop(analyzer, signal.SIGINT) == 0, node_output(analyzer)

    bag = out / "circle"
    counts = check_bag(bag, ALL_TYPES)
    assert_no_loss(published, counts, bag)
    assert counts["/stride"] >= n_strides + 1, counts  # start pose + one per stride
    for topic in ("/odom", "/com_pose", "/leg1/wrench", "/leg2/wrench", "/leg1/touchdown",
                  "/leg2/touchdown", "/leg1/swing", "/leg2/swing", "/leg1/placement",
                  "/leg2/placement", "/markers",
                  "/diagnostics", "/clock"):
        assert counts[topic] > 0, topic
    # the controller's topics lose nothing either: one recorded answer per request
    for leg in (1, 2):
        assert counts[f"/leg{leg}/placement"] == counts[f"/leg{leg}/swing"] \
            == published[f"/leg{leg}/swing"], counts
    report = bslip_json("analyze-bag", str(bag))
    solve = bslip_json("solve", "--dbeta", "2")
    model_radius = solve["radius"]
    measured = report["radius"]["radius_mean"]
    assert report["strides"]["n"] == counts["/stride"] - 1
    assert measured == pytest.approx(model_radius, rel=1e-3), (measured, model_radius)
    assert report["energy"]["relative_max_abs_deviation"] < 1e-6
    # step width in the core's convention, from the recorded touchdown points and strides
    # (the first stride's leg-1 foothold is the start state's, never a touchdown event)
    assert report["step_width"]["n"] == report["strides"]["n"] - 1
    assert report["step_width"]["mean"] == pytest.approx(solve["step_width"], rel=1e-6)
    assert report["step_width"]["std"] < 1e-6 * solve["step_width"]
