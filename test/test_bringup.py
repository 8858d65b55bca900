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
    measured = lines["walking radius measured from 4 stride poses"]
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
