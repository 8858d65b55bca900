"""Node-side reliability (issue 24): a stalled recorder's loss is counted and reported, and a
second walker with the same names on the graph is detected.

Real processes over DDS. The loss is provoked, not hoped for: the analyzer is SIGSTOPped
twice for much longer than its queues' slack (``qos_depth`` 50 at 1 kHz: 0.05 s), so the
simulator's KEEP_LAST writers overwrite samples it has not taken (what the transport had
already buffered for the stopped reader may still arrive: the loss varies, the count must
match it). The test compares the loss the
recorder reports (its "bag closed" summary, its WARN on ``diagnostics``, recorded into the
bag) and the loss ``analyze-bag`` computes from the bag with the truth: the simulator's own
published counts minus what the bag holds.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time

import pytest
from bag_checks import BIN, check_bag
from ros_helpers import node_output, published_per_topic, stop, wait_text
from walker_probe import SIM, node_args

pytestmark = pytest.mark.ros

STREAMS = ("/odom", "/com_pose", "/leg1/wrench", "/leg2/wrench", "/clock")


def _closed(proc) -> dict:  # noqa: ANN001
    for line in proc.stderr_path.read_text(errors="replace").splitlines():
        if "bag closed: {" in line:
            return json.loads(line.split("bag closed: ", 1)[1])
    raise AssertionError(node_output(proc))


@pytest.mark.parametrize("ending", ["cont-then-int", "term-while-stopped"])
def test_a_stalled_recorders_loss_is_counted_and_reported(launch, tmp_path, ending):
    """SIGSTOP 2.5 s (twice) at 1 kHz: the loss per topic in the bag's summary and in analyze-bag's
    report equals published - recorded exactly. ``term-while-stopped``: ``kill -STOP; kill
    -TERM; kill -CONT`` (bash's ``kill %1`` of a stopped job): the recorder takes what DDS
    still delivers before it closes, and what is missing is reported."""
    out = tmp_path / "bags"
    analyzer = launch(["bslip-analyzer", "--ros-args", "-p", f"output_dir:={out}",
                       "-p", "bag_name:=stall", "-p", "qos_depth:=50"], "analyzer")
    assert wait_text(analyzer, "recording"), node_output(analyzer)
    sim = launch(node_args("bslip-simulator", SIM, "walker.yaml", leg_placement="bo",
                           max_strides=9, shutdown_on_done=True, publish_rate=1000.0,
                           qos_depth=50, wait_for_subscribers=1, real_time_factor=1.0),
                 "simulator")
    assert wait_text(sim, "walking"), node_output(sim)
    time.sleep(1.0)
    os.kill(analyzer.pid, signal.SIGSTOP)
    time.sleep(2.5)
    if ending == "cont-then-int":
        os.kill(analyzer.pid, signal.SIGCONT)
        time.sleep(1.0)
        os.kill(analyzer.pid, signal.SIGSTOP)
        time.sleep(2.5)
        os.kill(analyzer.pid, signal.SIGCONT)
        assert sim.wait(timeout=120) == 0, node_output(sim)
        assert stop(analyzer, signal.SIGINT) == 0, node_output(analyzer)
    else:
        os.kill(analyzer.pid, signal.SIGTERM)
        os.kill(analyzer.pid, signal.SIGCONT)
        assert analyzer.wait(timeout=60) == 0, node_output(analyzer)
        sim.wait(timeout=120)
    published = published_per_topic(sim)
    counts = check_bag(out / "stall")
    closed = _closed(analyzer)
    truth = {t: published[t] - counts[t] for t in STREAMS}
    if ending == "cont-then-int":
        assert sum(truth.values()) > 0, truth  # the stalls did lose samples
        for t in STREAMS:
            assert closed["loss"]["lost"][t] == truth[t], (t, closed["loss"], truth)
        assert "messages LOST between the simulator and the recorder" in node_output(analyzer)
    else:  # the walk went on after the recorder stopped: covered up to its last checkpoint
        for t in STREAMS:
            assert 0 <= closed["loss"]["lost"][t] <= truth[t], (t, closed["loss"], truth)
    r = subprocess.run([str(BIN / "bslip"), "analyze-bag", str(out / "stall"), "--json"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    offline = json.loads(r.stdout)["loss"]
    for t in STREAMS:
        assert offline["lost"][t] == closed["loss"]["lost"][t], (t, offline, closed["loss"])


def test_a_second_walker_with_the_same_names_is_detected(launch, tmp_path):
    """Two simulators, same names, one domain, started together: each holds with an ERROR
    naming the other's topic; when one is stopped the other walks on to its end."""
    args = dict(leg_placement="bo", max_strides=25, shutdown_on_done=True,
                real_time_factor=1.0)
    first = launch(node_args("bslip-simulator", SIM, "walker.yaml", **args), "first")
    second = launch(node_args("bslip-simulator", SIM, "walker.yaml", **args), "second")
    for proc in (first, second):
        assert wait_text(proc, "another walker on this graph", 90.0), node_output(proc)
    log = second.stderr_path.read_text()
    assert "publishers on /odom" in log or "publishers on /leg" in log, log
    assert stop(second) == 0, node_output(second)
    assert wait_text(first, "walking on", 30.0), node_output(first)
    assert first.wait(timeout=120) == 0, node_output(first)
    assert "done: max_strides = 25" in first.stderr_path.read_text(), node_output(first)
