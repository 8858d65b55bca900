"""Every executable's ``--help``: exits 0 within 2 s, lists its parameters, touches no DDS.

"No DDS" is proven with a bogus ``RMW_IMPLEMENTATION``: loading rclpy (librcl) with it
aborts the process with status 102, so a help that exits 0 never loaded rclpy.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bslip_ros.spec.nodes import EXECUTABLES, node_params

BIN = Path(sys.executable).parent


@pytest.mark.parametrize("exe", sorted(EXECUTABLES))
def test_help_lists_the_parameters_without_ros(exe, tmp_path):
    env = {**os.environ, "RMW_IMPLEMENTATION": "rmw_bogus_for_help_cpp"}
    start = time.monotonic()
    proc = subprocess.run([str(BIN / exe), "--help"], capture_output=True, text=True,
                          timeout=30, env=env, cwd=tmp_path, stdin=subprocess.DEVNULL)
    elapsed = time.monotonic() - start
    assert proc.returncode == 0, proc.stderr
    assert elapsed < 2.0, f"{exe} --help took {elapsed:.2f} s"
    out = proc.stdout
    assert out.startswith(f"usage: {exe}"), out[:200]
    for node in EXECUTABLES[exe]:
        for p in node_params(node):
            line = next((x for x in out.splitlines() if x.startswith(f"  {p.name} ")), None)
            assert line is not None, f"{exe}: {p.name} missing"
            assert p.type_name in line and p.default_text() in line, line
            if p.range_text():
                assert p.range_text() in line, line
            if p.unit:
                assert p.unit in line, line
    assert "exit status" in out and list(tmp_path.iterdir()) == []  # nothing written
    if exe == "bslip-bringup":
        assert "--strides N" in out


def test_help_after_ros_args_is_not_ours():
    """``--help`` belongs to us only before ``--ros-args`` (after it, it is a ROS argument)."""
    from bslip_ros.spec.help import wants_help

    assert wants_help(["x", "--help"]) and wants_help(["x", "-h", "--ros-args"])
    assert not wants_help(["x", "--ros-args", "--help"])
