"""``bslip-bringup``: simulator + controller + analyzer in one process from one params file."""

from __future__ import annotations

import math
import re
import signal

import numpy as np
import pytest
from ros_helpers import node_output, stop
from walker_probe import SIM, WalkerProbe, node_args

from bslip_ros.model import find_periodic, reference_walker

pytestmark = pytest.mark.ros


def _bringup(tmp_path, config: str, *extra: str, **sim_params: object) -> list[str]:
    argv = node_args("bslip-bringup", SIM, config, **sim_params)
    return [argv[0], *extra, *argv[1:], "-p", f"bslip_analyzer:output_dir:={tmp_path / 'bags'}"]


def _numbers(text: str) -> list[float]:
    return [float(x) for x in re.findall(r"-?\d+\.\d+(?:e[-+]?\d+)?", text)]


def test_bringup_walks_n_strides_and_prints_the_result(launch, tmp_path):
    proc = launch(_bringup(tmp_path, "circle.yaml", "--strides", "4", real_time_factor=0.0),
                  "bringup")
    assert proc.wait(timeout=120) == 0, node_output(proc)
    out = proc.stdout_path.read_text()
    lines = {line.split(":")[0]: line for line in out.splitlines() if ":" in line}
    solution = find_periodic(reference_walker("A", 0.05, dbeta=math.radians(2.0)))
    xc = np.array(_numbers(lines["periodic solution (core)"].split("= [")[-1])[:5])
    assert np.abs(xc - solution.xc).max() < 1e-9
    model_r = _numbers(lines["walking radius (core)"])[-1]
    measured = lines["walking radius measured over 4 strides (the estimator of ~/walking_radius)"]
    assert model_r == pytest.approx(solution.metrics.radius, rel=1e-5)
    assert _numbers(measured)[-1] == pytest.approx(model_r, rel=1e-5)
    assert "done: max_strides = 4" in out
    bags = list((tmp_path / "bags").glob("*/metadata.yaml"))
    assert len(bags) == 1, node_output(proc)  # the analyzer ran and closed its bag


def test_bringup_stops_cleanly_on_sigterm(launch, ros_node, tmp_path):
    probe = WalkerProbe(ros_node)
    proc = launch(_bringup(tmp_path, "walker.yaml"), "bringup")
    assert probe.spin_until(lambda: len(probe.strides) >= 2, 60.0), node_output(proc)
    assert stop(proc, signal.SIGTERM) == 0, node_output(proc)
    err = proc.stderr_path.read_text()
    assert "Traceback" not in err and "FATAL" not in err, err
    assert list((tmp_path / "bags").glob("*/metadata.yaml")), node_output(proc)


def test_a_fall_under_strides_exits_walk_failed_with_the_reason(launch, tmp_path):
    """A start state that falls (slow and low: leg 1 unloads in single support in the first
    stride): exit status EXIT_WALK_FAILED, the reason on stderr, the summary on stdout, the
    bag closed, no traceback. (The CoM rises at the start, so leg 2's placement is valid.)"""
    from bslip_ros.exit_codes import EXIT_WALK_FAILED

    proc = launch(_bringup(tmp_path, "walker.yaml", "--strides", "10", real_time_factor=0.0,
                           start="xc", start_xc=[0.93, 0.05, 0.4, 0.95, 0.11]), "bringup")
    assert proc.wait(timeout=120) == EXIT_WALK_FAILED, node_output(proc)
    err, out = proc.stderr_path.read_text(), proc.stdout_path.read_text()
    assert "bslip-bringup: the walk failed: flight at t = " in err, err
    assert "Traceback" not in err + out
    assert "simulator: failed: flight" in out, out
    assert out.rstrip().splitlines()[-1].startswith("walking radius measured"), out
    bags = list((tmp_path / "bags").glob("*/metadata.yaml"))
    assert len(bags) == 1, node_output(proc)
    # the bag of a failed walk (no radius for the last strides) analyses to strict JSON
    import json
    import subprocess
    import sys
    from pathlib import Path

    report = subprocess.run([str(Path(sys.executable).parent / "bslip"), "analyze-bag",
                             str(bags[0].parent), "--json"], capture_output=True, text=True,
                            timeout=120, stdin=subprocess.DEVNULL)
    assert report.returncode == 0, report.stderr

    def refuse(constant: str) -> None:
        raise ValueError(f"non-strict JSON: {constant}")

    json.loads(report.stdout, parse_constant=refuse)


def test_repeated_signals_never_print_a_traceback(launch, ros_node, tmp_path):
    """20 signals, SIGINT and SIGTERM mixed, 10 ms apart, while bringup walks: it stops once,
    cleanly (status 0, bag closed), and nothing reaches the console as a traceback."""
    import time

    probe = WalkerProbe(ros_node)
    proc = launch(_bringup(tmp_path, "walker.yaml"), "bringup")
    assert probe.spin_until(lambda: len(probe.strides) >= 1, 60.0), node_output(proc)
    for i in range(20):
        if proc.poll() is not None:
            break
        proc.send_signal(signal.SIGTERM if i % 3 == 1 else signal.SIGINT)
        time.sleep(0.01)
    assert proc.wait(timeout=30) == 0, node_output(proc)
    text = proc.stderr_path.read_text() + proc.stdout_path.read_text()
    assert "Traceback" not in text and "KeyboardInterrupt" not in text, text
    assert list((tmp_path / "bags").glob("*/metadata.yaml")), node_output(proc)


def test_executor_policy_records_everything_published(tmp_path):
    """The policy executor (bench/bench_executor.py, short): one bringup run at 1 kHz in
    real time, published == recorded on every simulator topic."""
    import os
    import sys
    from pathlib import Path

    from bslip_ros.nodes.runner import EXECUTOR

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
    from bench_executor import run_once

    result = run_once(EXECUTOR, strides=3, rate=1000.0,
                      domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    assert result["status"] == 0 and result["lossless"], result


def test_standalone_simulator_shutdown_on_done_after_a_fall_exits_walk_failed(launch):
    """The same for ``bslip-simulator`` alone (BO in-process) with ``shutdown_on_done`` (the
    CoM rises at the start, so leg 2's placement is valid and the walk ends in flight)."""
    from bslip_ros.exit_codes import EXIT_WALK_FAILED

    proc = launch(node_args("bslip-simulator", SIM, "walker.yaml", leg_placement="bo",
                            real_time_factor=0.0, max_strides=10, shutdown_on_done=True,
                            start="xc", start_xc=[0.93, 0.05, 0.4, 0.95, 0.11]), "sim")
    assert proc.wait(timeout=120) == EXIT_WALK_FAILED, node_output(proc)
    err = proc.stderr_path.read_text()
    assert "bslip-simulator: the walk failed: flight at t = " in err, err
    assert "Traceback" not in err


def test_signals_while_the_nodes_are_built_stop_quietly(launch, tmp_path):
    """20 mixed signals as soon as the analyzer (the first node) has created its bag, while
    the controller and the simulator (which solves for the periodic gait) are still being
    built: bringup stops, status 0, the bag is closed, no traceback."""
    import time

    proc = launch(_bringup(tmp_path, "walker.yaml"), "bringup")
    deadline = time.monotonic() + 60.0
    while not list((tmp_path / "bags").glob("*")) and time.monotonic() < deadline:
        assert proc.poll() is None, node_output(proc)
        time.sleep(0.005)
    for i in range(20):
        if proc.poll() is not None:
            break
        proc.send_signal(signal.SIGTERM if i % 2 else signal.SIGINT)
        time.sleep(0.01)
    assert proc.wait(timeout=60) == 0, node_output(proc)
    text = proc.stderr_path.read_text() + proc.stdout_path.read_text()
    assert "Traceback" not in text and "KeyboardInterrupt" not in text, text
    assert list((tmp_path / "bags").glob("*/metadata.yaml")), node_output(proc)
