"""``bslip-fleet``: several namespaced walkers in one process, stepped by one timer.

Three walkers at 100 Hz in real time for a short window: each publishes on its own
namespace (``/robotN/odom``, its own ``/robotN/clock``), a ``-p bslip_simulator:...`` rule
reaches all of them, and the report (schema ``bslip_fleet_report`` 1) has one real-time
factor per walker, never ahead of the wall clock. (How close to 1 the factors are depends on
the machine's load: bench/bench_table.py measures it.)
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from nav_msgs.msg import Odometry
from ros_helpers import node_output, spin_until
from rosgraph_msgs.msg import Clock

pytestmark = pytest.mark.ros

N = 3
CONFIG = Path(__file__).resolve().parents[1] / "config" / "walker.yaml"


def test_three_walkers_in_one_process_on_their_own_namespaces(launch, ros_node, tmp_path):
    node = ros_node.node
    odom: dict[int, list[Odometry]] = {i: [] for i in range(1, N + 1)}
    clock: dict[int, list[Clock]] = {i: [] for i in range(1, N + 1)}
    for i in odom:
        node.create_subscription(Odometry, f"/robot{i}/odom", odom[i].append, 1000)
        node.create_subscription(Clock, f"/robot{i}/clock", clock[i].append, 10)
    report = tmp_path / "fleet.json"
    fleet = launch(["bslip-fleet", "--walkers", str(N), "--rate", "100", "--duration", "3",
                    "--warmup", "1", "--report", str(report), "--ros-args", "--params-file",
                    str(CONFIG), "-p", "bslip_simulator:time_offset:=50.0", "-p",
                    "bslip_simulator:leg_placement:=bo"], "fleet")
    assert spin_until(ros_node.executor, lambda: fleet.poll() is not None, 120.0), \
        node_output(fleet)
    assert fleet.returncode == 0, node_output(fleet)
    doc = json.loads(report.read_text())
    assert doc["schema"] == "bslip_fleet_report" and doc["version"] == 1
    assert doc["walkers"] == N and doc["publish_rate"] == 100.0
    assert len(doc["real_time_factors"]) == N
    assert 0.0 < doc["real_time_factor"] == min(doc["real_time_factors"])
    assert max(doc["real_time_factors"]) < 1.1  # paced: never ahead of the wall clock
    assert doc["published"] > 0 and doc["cpu_percent"] > 0.0
    spin_until(ros_node.executor, lambda: all(odom.values()) and all(clock.values()), 10.0)
    for i in odom:
        assert odom[i], f"nothing on /robot{i}/odom\n" + node_output(fleet)
        assert clock[i], f"nothing on /robot{i}/clock"
        # the -p rules reached every namespaced walker (BO in-process: it walks without a
        # controller), stamps = model time + 50 s
        assert odom[i][0].header.stamp.sec >= 50
