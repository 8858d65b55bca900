"""Faults across nodes (issue 7), beyond what the node and analyzer tests already cover.

(Covered elsewhere: SIGINT/SIGTERM bag completeness and SIGKILL + ``bslip bag-reindex`` in
test_analyzer_node.py / test_bags.py; controller death in lockstep and the WO fall on
``diagnostics`` in test_simulator_node.py; unsafe bag names in test_analyzer_node.py.)

- A walker that falls is reported as a failure with its reason and model time in three places
  that agree: the simulator's log (stderr), its ``diagnostics`` (ERROR), and the analyzer's
  bag (the same DiagnosticArray, read back with rosbags); stepping stops, nothing non-finite is
  published or recorded. Two ways to fall: the WO policy left running on the straight gait
  (config/wo.yaml), and BO beyond the stability boundary (A, beta0 = 0.05, dk = 8000 N/m:
  a periodic gait with max |eigenvalue| ~4.4, so the rounding of the start state grows).
- The analyzer started after simulator + controller (lockstep), then stopped and restarted,
  recovers each time without restarting the others: each bag holds a contiguous stretch of
  the run, the measured radius service answers again, the walk never paused.
- No service or parameter makes any node write outside its output_dir: hostile bag names
  (``..``, ``/``, absolute paths, a symlink planted in output_dir), every Trigger service of
  every node; afterwards the only files anywhere under the nodes' working directory are bag
  directories inside output_dir.
"""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from ros_helpers import node_output, spin_until, stop, stop_all
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from std_srvs.srv import Trigger
from walker_probe import call, node_args, set_parameters

from bslip_ros.model import find_periodic, reference_walker, simulate

pytestmark = pytest.mark.ros

SIM, CTRL, ANA = "bslip_simulator", "bslip_controller", "bslip_analyzer"
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def _analyzer(out: Path, bag: str, config: str = "walker.yaml", **params: object) -> list[str]:
    return node_args("bslip-analyzer", ANA, config, output_dir=str(out), bag_name=bag,
                     **params)


def _bag_messages(bag: Path, topic: str) -> list[tuple[int, object]]:
    with AnyReader([bag], default_typestore=TYPESTORE) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [(t, reader.deserialize(raw, c.msgtype))
                for c, t, raw in reader.messages(connections=conns)]


def _trigger(ros_node, node: str, service: str, timeout: float = 30.0,
             reuse: bool = False) -> Trigger.Response:
    """``reuse``: keep the client for the next call (only while the node is not restarted:
    ros_helpers.call_service)."""
    return call(ros_node, Trigger, f"/{node}/{service}", Trigger.Request(), timeout=timeout,
                reuse=reuse)


# ------------------------------------------------------------------------------------------
FALLS = {
    # WO left running on the straight gait carried over from BO (paper: unstable under WO)
    "wo-left-running": ("wo.yaml", {"leg_placement": "wo"}, {}),
    # BO beyond the stability boundary: a periodic gait exists but is unstable
    "bo-beyond-stability-boundary": ("walker.yaml", {"leg_placement": "bo"}, {"dk": 8000.0}),
}


@pytest.mark.parametrize("case", list(FALLS))
def test_fall_is_reported_in_log_diagnostics_and_bag(case, launch, ros_node, tmp_path):
    config, sim_params, walker = FALLS[case]
    out = tmp_path / "bags"
    ana = launch(_analyzer(out, "fall", config, **walker), "analyzer")
    statuses: list[DiagnosticStatus] = []
    ros_node.node.create_subscription(
        DiagnosticArray, "diagnostics", lambda m: statuses.extend(m.status), 100)
    sim = launch(node_args("bslip-simulator", SIM, config, real_time_factor=8.0,
                           publish_rate=100.0, markers_rate=0.0, wait_for_subscribers=1,
                           **sim_params, **walker), "sim")

    def failed() -> list[DiagnosticStatus]:
        return [s for s in statuses if s.level == DiagnosticStatus.ERROR]

    assert spin_until(ros_node.executor, failed, 60.0), node_output(sim) + node_output(ana)
    live = failed()[0]
    values = {kv.key: kv.value for kv in live.values}
    reason, t_fail = values["reason"], float(values["model_time"])
    assert values["state"] == "failed" and live.message == f"walker failed: {reason}"
    kind = reason.split(" at t = ")[0]
    assert kind in ("fall", "flight", "no_touchdown", "leading_leg_unloaded"), reason
    assert f"at t = {t_fail:.4f} s" in reason and t_fail > 3.0, reason  # several strides

    if walker:  # BO from the periodic start: the core's own multi-stride run falls alike
        params = reference_walker("A", 0.05, **walker)
        core = simulate(params, find_periodic(params).xc, n_strides=40, dt_out=0.01).failure
        assert core is not None and core.reason == kind and abs(core.t - t_fail) < 0.05, \
            (core, reason)
    time.sleep(1.0)  # stepping stopped: nothing more than diagnostics would come now
    assert sim.poll() is None and ana.poll() is None  # both alive after the fall
    assert stop(ana) == 0, node_output(ana)
    assert stop(sim) == 0, node_output(sim)
    log = sim.stderr_path.read_text()
    assert f"walker failed: {reason}; stepping stopped" in log, log[-2000:]
    assert "Traceback" not in log + ana.stderr_path.read_text()

    bag = out / "fall"
    recorded = [s for _, m in _bag_messages(bag, "/diagnostics") for s in m.status
                if s.level == DiagnosticStatus.ERROR[0]]
    assert recorded, "the failure diagnostic is not in the bag"
    rec_values = {kv.key: kv.value for kv in recorded[0].values}
    assert recorded[0].message == live.message and rec_values["reason"] == reason
    assert float(rec_values["model_time"]) == t_fail
    odom = _bag_messages(bag, "/odom")
    stamps = np.array([t for t, _ in odom])
    assert len(odom) > 100 and stamps.max() <= t_fail * 1e9 + 1000  # stepping stopped (1 us:
    # model_time is printed to 6 decimals)
    states = np.array([[m.pose.pose.position.x, m.pose.pose.position.z,
                        m.twist.twist.linear.x] for _, m in odom])
    assert np.all(np.isfinite(states))  # no garbage recorded before or at the fall


# ------------------------------------------------------------------------------------------
def test_analyzer_started_late_and_restarted_recovers_without_restarting_the_others(
        launch, ros_node, tmp_path):
    out = tmp_path / "bags"
    # no odom subscriber to wait for: the controller listens to the swing requests
    # (TRANSIENT_LOCAL: it gets the first one even when it starts after the simulator)
    sim = launch(node_args("bslip-simulator", SIM, "walker.yaml", real_time_factor=4.0,
                           publish_rate=100.0, markers_rate=0.0), "sim")
    ctrl = launch(node_args("bslip-controller", CTRL, "walker.yaml"), "ctrl")  # lockstep
    strides: list[PoseStamped] = []
    ros_node.node.create_subscription(PoseStamped, "stride", strides.append, 100)
    assert spin_until(ros_node.executor, lambda: len(strides) >= 3, 60.0), node_output(sim)

    bags = []
    for i, name in enumerate(("late", "restarted")):
        ana = launch(_analyzer(out, name, chunk_seconds=0.1), f"analyzer{i}")

        def radius_ok() -> bool:
            try:
                return _trigger(ros_node, ANA, "walking_radius", timeout=5.0).success
            except AssertionError:  # service not up yet
                return False

        deadline = time.monotonic() + 60.0
        while not radius_ok():  # >= 2 strides seen live by this analyzer
            assert time.monotonic() < deadline and ana.poll() is None, node_output(ana)
            spin_until(ros_node.executor, lambda: False, 0.3)
        assert stop(ana, signal.SIGINT) == 0, node_output(ana)
        bags.append(out / name)
    n_before = len(strides)
    assert spin_until(ros_node.executor, lambda: len(strides) >= n_before + 2, 30.0)
    assert sim.poll() is None and ctrl.poll() is None  # never restarted, still walking
    pids = (sim.pid, ctrl.pid)

    ranges = []
    for bag in bags:
        odom = np.array([t for t, _ in _bag_messages(bag, "/odom")])
        grid = odom[odom % 10_000_000 == 0]  # the 100 Hz sample grid (events are extra)
        assert len(grid) > 100, bag
        assert np.all(np.diff(grid) == 10_000_000), f"{bag}: gap in the recorded odom"
        recorded_strides = _bag_messages(bag, "/stride")
        assert len(recorded_strides) >= 2, bag
        ranges.append((odom.min(), odom.max()))
    assert ranges[0][0] > 0  # the first analyzer joined a walk that was under way
    assert ranges[1][0] > ranges[0][1]  # the second one recorded a later stretch
    assert (sim.pid, ctrl.pid) == pids and stop(ctrl) == 0 and stop(sim) == 0


# ------------------------------------------------------------------------------------------
def test_no_service_or_parameter_writes_outside_output_dir(launch, ros_node, tmp_path):
    work = tmp_path / "work"  # every node's working directory
    out = work / "out"
    out.mkdir(parents=True)
    outside = tmp_path / "outside"
    outside.mkdir()
    (out / "trap").symlink_to(outside, target_is_directory=True)  # planted in output_dir
    absolute = tmp_path / "absolute_target"
    here = os.getcwd()
    os.chdir(work)  # the children inherit it as their working directory
    try:
        sim = launch(node_args("bslip-simulator", SIM, "walker.yaml", leg_placement="bo",
                               publish_rate=50.0, markers_rate=0.0), "sim")
        ctrl = launch(node_args("bslip-controller", CTRL, "walker.yaml"), "ctrl")
        ana = launch(_analyzer(out, "first", record=False), "ana")
    finally:
        os.chdir(here)
    hostile = ["../escape", "..", str(absolute), "a/b", "x/../../y", "..\\x", "~", ".",
               "../out/../outside", "first/../../outside", "%2e%2e"]
    for name in hostile:
        (r,) = set_parameters(ros_node, ANA, bag_name=name)
        if r.successful:  # a plain name (e.g. '%2e%2e') is fine: it stays inside
            assert "/" not in name and ".." not in name, name
        else:
            assert "bag_name" in r.reason, (name, r.reason)
        a = _trigger(ros_node, ANA, "start_recording", reuse=True)  # (one analyzer throughout)
        assert a.success, a.message
        assert Path(json.loads(a.message)["bag"]).parent == out.resolve(), a.message
        assert _trigger(ros_node, ANA, "stop_recording", reuse=True).success
    (r,) = set_parameters(ros_node, ANA, bag_name="trap")  # the symlinked name is taken
    assert r.successful
    a = _trigger(ros_node, ANA, "start_recording")
    assert a.success and Path(json.loads(a.message)["bag"]).name == "trap_1", a.message
    for service in ("find_periodic_solution", "walking_radius", "stop_recording"):
        _trigger(ros_node, ANA, service)
    assert _trigger(ros_node, SIM, "reset").success
    for proc in (sim, ctrl, ana):
        assert proc.poll() is None, node_output(proc)
    for proc, status in zip((sim, ctrl, ana), stop_all((sim, ctrl, ana)), strict=True):
        assert status == 0, node_output(proc)

    assert list(outside.iterdir()) == [] and not absolute.exists()
    assert {p.name for p in tmp_path.iterdir()} == {"work", "outside", "nodes"}  # nodes: logs
    assert [p.name for p in work.iterdir()] == ["out"]
    for entry in out.iterdir():
        if entry.name == "trap":
            assert entry.is_symlink()
            continue
        assert entry.is_dir() and not entry.is_symlink(), entry
        assert {p.suffix for p in entry.iterdir()} <= {".yaml", ".mcap"}, list(entry.iterdir())
