"""Applied disturbances in a bag: the simulator's messages (bslip_ros.nodes.messages
.disturbance) written by the recorder's writer, read back by analyze-bag in order, with each
ground step's dh against the stance foot. ROS serialization only, no DDS."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from bslip_ros import interfaces as io
from bslip_ros.bags.analysis import analyze
from bslip_ros.bags.reader import read_walker_bag
from bslip_ros.bags.recorder import BagRecorder
from bslip_ros.cli.bag_commands import format_report
from bslip_ros.model import (
    BO,
    GroundProfile,
    GroundStep,
    Push,
    Schedule,
    Walker,
    reference_solution,
)
from bslip_ros.nodes import messages as m
from bslip_ros.session import DisturbanceRecord, EventRecord, WalkSession


def test_applied_disturbances_are_listed_by_analyze_bag(tmp_path):
    gait = reference_solution("A", 0.05)
    schedule = Schedule(pushes=(Push.along("left", 0.05, t=0.3),),
                        ground=GroundProfile(steps=(GroundStep(-0.008, 2),)))
    session = WalkSession(Walker.from_xc(gait.params, gait.xc), policy=BO(), max_strides=3,
                          disturbances=schedule)
    records = session.run(3)
    applied = [r for r in records if isinstance(r, DisturbanceRecord)]
    assert [r.kind.value for r in applied] == ["push", "ground_step"]
    path = tmp_path / "disturbed"
    with BagRecorder(path) as rec:
        for leg in io.LEGS:
            rec.add_topic(f"/{io.touchdown_topic(leg)}", io.POINT)
        rec.add_topic(f"/{io.PUSH_APPLIED}", io.VECTOR)
        rec.add_topic(f"/{io.GROUND_STEP_APPLIED}", io.POINT)
        for r in records:
            if isinstance(r, EventRecord) and r.kind.value == "touchdown":
                ns = m.stamp_ns(r.t)
                rec.write(f"/{io.touchdown_topic(r.leg)}", ns,
                          serialize_message(m.point_stamped(ns, r.point)))
            elif isinstance(r, DisturbanceRecord):
                topic, msg = m.disturbance(r)
                rec.write(f"/{topic}", m.stamp_ns(r.t), serialize_message(msg))
    report = analyze(read_walker_bag(path))
    listed = report["disturbances"]
    assert [d["kind"] for d in listed] == ["push", "ground_step"]
    push, step = listed
    assert push["t"] == pytest.approx(applied[0].t, abs=1e-9)
    assert np.allclose(push["dv"], applied[0].dv)
    assert step["leg"] == applied[1].leg and step["height"] == pytest.approx(-0.008)
    assert step["dh"] == pytest.approx(-0.008)
    text = format_report(report)
    assert "disturbances: 2 (a push changes the energy)" in text
    assert "ground step at" in text and "dh = -8.0 mm" in text
