"""``bslip replay``: a recorded run replayed into a fresh analyzer on sim time.

Live: simulator (circle gait, config/circle.yaml with in-process BO leg placement) ->
recording analyzer; its ``~/walking_radius`` is the live measurement. Replay: the bag is
published by ``bslip replay --rate 2`` (with /clock from the bag stamps) into a new analyzer
with ``use_sim_time``: it measures the same radius stride by stride, re-records every
message, and /clock follows the bag's stamps at twice the recorded pace.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest
import yaml
from bag_checks import BIN, call_trigger, check_bag, wait_radius
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_helpers import node_output, spin_until, stop, wait_text
from rosgraph_msgs.msg import Clock

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]
NODE = "/bslip_analyzer"


def test_replay_into_fresh_analyzer_gives_the_live_radius(launch, ros_node, tmp_path):
    cfg = yaml.safe_load((REPO / "config" / "circle.yaml").read_text())
    cfg["/**/bslip_simulator"]["ros__parameters"].update(
        leg_placement="bo", lockstep=False, max_strides=6, shutdown_on_done=True,
        real_time_factor=2.0, wait_for_subscribers=1)
    params = tmp_path / "run.yaml"
    params.write_text(yaml.safe_dump(cfg))

    live = launch(["bslip-analyzer", "--ros-args", "--params-file", str(params),
                   "-p", f"output_dir:={tmp_path / 'live'}", "-p", "bag_name:=run",
                   "-p", "radius_window:=100"], "live_analyzer")
    assert wait_text(live, "recording"), node_output(live)
    sim = launch(["bslip-simulator", "--ros-args", "--params-file", str(params)], "simulator")
    assert sim.wait(timeout=90) == 0, node_output(sim)
    live_radius = wait_radius(ros_node, 6)
    assert live_radius["n_strides"] == 6
    assert stop(live, signal.SIGINT) == 0, node_output(live)
    bag = tmp_path / "live" / "run"
    recorded = check_bag(bag)

    fresh = launch(["bslip-analyzer", "--ros-args", "--params-file", str(params),
                    "-p", "use_sim_time:=true", "-p", f"output_dir:={tmp_path / 'replayed'}",
                    "-p", "bag_name:=run", "-p", "radius_window:=100"], "fresh_analyzer")
    assert wait_text(fresh, "recording"), node_output(fresh)
    ok, msg = call_trigger(ros_node, f"{NODE}/walking_radius")
    assert not ok  # nothing replayed yet

    clocks: list[int] = []
    arrivals: list[float] = []

    def on_clock(m: Clock) -> None:
        clocks.append(m.clock.sec * 1_000_000_000 + m.clock.nanosec)
        arrivals.append(time.monotonic())

    # RELIABLE as the replay publishes it, and deeper than the whole replay (~1000 ticks per
    # second at --rate 2): a test process stalled for a second drops none of the oldest
    ros_node.node.create_subscription(
        Clock, "/clock", on_clock, QoSProfile(depth=50_000,
                                              reliability=ReliabilityPolicy.RELIABLE))
    replay = launch([str(BIN / "bslip"), "replay", str(bag), "--rate", "2",
                     "--wait-subscribers", "1",
                     # /clock: the fresh analyzer's time source and recorder, and this test
                     "--wait-clock-subscribers", "3", "--delay", "0.5"], "replay")
    assert spin_until(ros_node.executor, lambda: replay.poll() is not None, timeout=90)
    assert replay.returncode == 0, node_output(replay)

    replayed_radius = wait_radius(ros_node, 6)
    assert replayed_radius["n_strides"] == live_radius["n_strides"]
    assert replayed_radius["radius_per_stride"] == live_radius["radius_per_stride"]
    assert replayed_radius["radius_mean"] == live_radius["radius_mean"]
    assert replayed_radius["model_radius"] == pytest.approx(live_radius["radius_mean"],
                                                               rel=1e-3)
    assert stop(fresh, signal.SIGINT) == 0, node_output(fresh)

    # every replayed message was re-recorded with its original stamp
    again = check_bag(tmp_path / "replayed" / "run")
    for topic, n in recorded.items():
        if topic not in ("/clock", "/bslip/walker"):
            assert again[topic] == n, (topic, n, again[topic])
    # /clock followed the bag's stamps, at twice the recorded pace
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        start, end = reader.start_time, reader.end_time - 1
    assert clocks and clocks == sorted(clocks)
    assert start <= clocks[0] < start + 50_000_000 and end - 50_000_000 < clocks[-1] <= end
    duration = (end - start) * 1e-9
    wall = arrivals[-1] - arrivals[0]  # the replayed span, as seen by a subscriber
    # not faster than asked; slower only by scheduling delays on a loaded machine
    assert 0.45 * duration < wall < 0.5 * duration + 5.0, (wall, duration)
