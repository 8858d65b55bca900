"""Every executable's ``--help``: exits 0 within 2 s (idle machine; scaled by the load, see
``import_seconds``), lists its parameters, touches no DDS.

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

from bslip_ros.parameters.nodes import EXECUTABLES, node_params

BIN = Path(sys.executable).parent


def _seconds(argv: list[str], **kwargs) -> tuple[float, subprocess.CompletedProcess]:
    start = time.monotonic()
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=30,
                          stdin=subprocess.DEVNULL, **kwargs)
    return time.monotonic() - start, proc


@pytest.fixture(scope="module")
def import_seconds() -> float:
    """Wall time, measured now, of an interpreter that imports what every help needs
    (``bslip_ros.parameters.help``: the parameter spec and the core it validates with): the
    machine's load at this moment, as a baseline for the 2 s limit."""
    return min(_seconds([sys.executable, "-c", "import bslip_ros.parameters.help"])[0]
               for _ in range(2))


@pytest.mark.parametrize("exe", sorted(EXECUTABLES))
def test_help_lists_the_parameters_without_ros(exe, tmp_path, import_seconds):
    env = {**os.environ, "RMW_IMPLEMENTATION": "rmw_bogus_for_help_cpp"}
    elapsed, proc = _seconds([str(BIN / exe), "--help"], env=env, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    # 2 s on an idle machine (~0.4 s measured); on a loaded one, as long as 2.5 imports of
    # the spec measured just before (idle ~0.5 s: the limit stays 2 s there)
    limit = max(2.0, 2.5 * import_seconds)
    assert elapsed < limit, f"{exe} --help took {elapsed:.2f} s (limit {limit:.2f} s)"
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
    from bslip_ros.parameters.help import wants_help

    assert wants_help(["x", "--help"]) and wants_help(["x", "-h", "--ros-args"])
    assert not wants_help(["x", "--ros-args", "--help"])
