"""Bags say who walked and what went wrong (issue 19).

``bslip-bringup --controller steep_controller:Steep`` (a user's class next to the test:
the walker's BO placement, but alpha = 80 deg at its 6th answer, an unreachable placement)
on config/circle.yaml with the recorder: the walk fails (exit 3) and

- ``bslip analyze-bag`` starts with that failure, naming the placement (leg, alpha), then
  who walked (the controller's module:Class and node), before the gait summary;
- metadata.yaml's custom_data and /bslip/walker name the controller, lockstep, the noise
  seed (none) and the package version;
- the controller's own debug topic (published through ``self.node``) is in the bag via the
  recorder's ``extra_topics``, next to the default topics.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
import yaml
from bag_checks import BIN, bslip, check_bag
from ros_helpers import node_output

import bslip_ros
from bslip_ros.bags.walk_log import PROVENANCE_KEY, PROVENANCE_SCHEMA

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]

STEEP = '''
import math

from std_msgs.msg import Float64

from bslip_ros.model import heading_direction
from bslip_ros.nodes.controller import PlacementController


class Steep(PlacementController):
    def __init__(self):
        self.n = 0
        self.debug = None

    def placement(self, leg, state):
        if self.debug is None:  # the controller's own debug topic, through its node
            self.debug = self.node.create_publisher(Float64, "steep/alpha", 100)
        self.n += 1
        alpha = math.radians(80.0) if self.n == 6 else self.params.alpha[leg - 1]
        self.debug.publish(Float64(data=alpha))
        return heading_direction(alpha, self.params.beta[leg - 1]), "heading"
'''


def test_a_failed_external_walk_is_named_in_its_bag(launch, tmp_path):
    (tmp_path / "steep_controller.py").write_text(STEEP)
    out = tmp_path / "bags"
    extra = tmp_path / "recorder.yaml"
    extra.write_text(yaml.safe_dump({"/**/bslip_analyzer": {"ros__parameters": {
        "output_dir": str(out), "bag_name": "steep",
        "extra_topics": ["steep/alpha:std_msgs/msg/Float64"]}}}))
    env = {"PYTHONPATH": os.pathsep.join(filter(None, [str(tmp_path), str(REPO),
                                                       os.environ.get("PYTHONPATH")]))}
    proc = launch([str(BIN / "bslip-bringup"), "--controller", "steep_controller:Steep",
                   "--strides", "20", "--ros-args", "--params-file",
                   str(REPO / "config" / "circle.yaml"), "--params-file", str(extra),
                   "-p", "bslip_simulator:real_time_factor:=0.0",
                   "-p", "bslip_simulator:markers_rate:=0.0"], "bringup", env)
    assert proc.wait(timeout=180) == 3, node_output(proc)
    bag = out / "steep"
    counts = check_bag(bag)
    assert counts.get("/steep/alpha", 0) == 6, counts  # extra_topics, and the defaults too
    assert counts.get("/odom", 0) > 0

    report = bslip("analyze-bag", str(bag))
    assert report.returncode == 0, report.stdout + report.stderr
    lines = report.stdout.splitlines()
    assert lines[0].startswith("walk failed (model time "), report.stdout
    assert "placement α = 80.0°" in lines[0] and "flight" in lines[0], lines[0]
    assert lines[1].startswith("walked by: external controller steep_controller:Steep (node "
                               "/bslip_controller"), lines[1]
    assert "lockstep true; noise seed none; bslip_ros " + bslip_ros.__version__ in lines[1]
    assert lines.index(next(x for x in lines if x.startswith("bag: "))) > 1

    meta = yaml.safe_load((bag / "metadata.yaml").read_text())
    who = json.loads(meta["rosbag2_bagfile_information"]["custom_data"][PROVENANCE_KEY])
    assert who["schema"] == PROVENANCE_SCHEMA and who["placement_source"] == "external"
    assert who["controller"]["source"] == "steep_controller:Steep"
    assert who["controller"]["node"] == "/bslip_controller"
    assert who["lockstep"] is True and who["noise_seed"] is None
    assert who["package_version"] == bslip_ros.__version__
    assert who["walker"]["beta1"] != who["walker"]["beta2"]  # circle.yaml's walker
    report_json = json.loads(bslip("analyze-bag", str(bag), "--json").stdout)
    # (--json writes the NaN "derived" walker parameters as null)
    for shown in (report_json["walk"]["who_walked"], report_json["walker"]["who_walked"]):
        assert {k: v for k, v in shown.items() if k != "controller"} == \
            {k: v for k, v in who.items() if k != "controller"}  # the walker topic too
        assert shown["controller"]["source"] == "steep_controller:Steep"
    assert report_json["walk"]["failure"]["text"].startswith("flight at t = ")
