"""No silent wait (issue 19): a walk bounded by ``--strides`` whose controller never answers
ends within its placement deadline, with exit status 3 and the reason naming the request.

``bslip-bringup --no-controller --strides 10`` on config/circle.yaml (external placement,
lockstep): nobody answers leg 2's first swing request. The hold is logged while it lasts
(the leg, the request's stamp, the wait) and after the automatic deadline (10 s wall) the
process exits 3 naming the request; wall time is measured from the first hold report, so a
slow start-up on a loaded machine does not count.
"""

from __future__ import annotations

import re
import sys
import time
from pathlib import Path

import pytest
from ros_helpers import node_output

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def test_silent_controller_under_strides_exits_3_within_its_deadline(launch):
    proc = launch([str(BIN / "bslip-bringup"), "--no-controller", "--no-analyzer",
                   "--strides", "10", "--ros-args", "--params-file",
                   str(REPO / "config" / "circle.yaml"),
                   "-p", "bslip_simulator:real_time_factor:=0.0",
                   "-p", "bslip_simulator:markers_rate:=0.0"], "bringup")
    first = None
    deadline = time.monotonic() + 120.0
    while proc.poll() is None and time.monotonic() < deadline:
        if first is None and "holding: no placement" in proc.stderr_path.read_text():
            first = time.monotonic()
        time.sleep(0.05)
    assert proc.wait(timeout=30) == 3, node_output(proc)
    ended = time.monotonic()
    err = proc.stderr_path.read_text()
    holds = [x for x in err.splitlines() if "holding: no placement for the leg-2 swing request "
             "stamped 0.000 s" in x]
    assert len(holds) >= 5, err  # every command_timeout (1 s) while it lasted
    waited = [float(w) for w in re.findall(r"after (\d+\.\d) s; last answer", "\n".join(holds))]
    assert waited == sorted(waited) and waited[0] >= 1.0, holds
    line = [x for x in err.splitlines() if x.startswith("bslip-bringup: the walk failed")]
    assert len(line) == 1, err
    assert ("no_placement at t = 0.0000 s: no placement for the leg-2 swing request stamped "
            "0.000 s (model time t = 0.0000 s) after 10.0 s; last answer: no placement for "
            "leg 2 has arrived yet (placement_deadline 10 s)") in line[0], line
    assert first is not None and ended - first < 9.0 + 20.0, (ended - first)
