"""``make run``'s measured radius (the bringup summary) and the gait service's
``~/walking_radius`` are one estimator: the same stride poses give the same numbers.

ROS-free (no DDS): the messages are built in memory and handed to the two code paths."""

from __future__ import annotations

import math
import types

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped

from bslip_ros.nodes import messages as m
from bslip_ros.nodes.bringup import measured_radius
from bslip_ros.nodes.gait_service import GaitServiceNode
from bslip_ros.results import GaitMonitor


def _poses(radius: float, n: int, noise: float, seed: int = 3) -> list[PoseStamped]:
    """Stride poses on a circle of ``radius`` (CCW for > 0), heading tangent, with heading
    noise ``noise`` (rad), 0.55 s apart (as the simulator's ``stride`` topic)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        phi = 0.06 * i
        msg = PoseStamped()
        msg.header.stamp = m.time_msg(int(0.55e9 * i))
        msg.pose.position.x = abs(radius) * math.sin(phi)
        msg.pose.position.y = radius * (1.0 - math.cos(phi))
        msg.pose.orientation = m.yaw_quaternion(math.copysign(phi, radius)
                                                + noise * rng.standard_normal())
        out.append(msg)
    return out


@pytest.mark.parametrize(("radius", "noise"), [(11.6, 0.0), (-40.0, 1e-3), (1e6, 1e-4)])
def test_bringup_summary_and_walking_radius_are_one_estimator(radius, noise):
    poses = _poses(radius, 9, noise)
    service = types.SimpleNamespace(monitor=GaitMonitor())  # the node's stride callback alone
    for msg in poses:
        GaitServiceNode._on_stride(service, msg)
    answer = service.monitor.walking_radius(window=len(poses) - 1)
    summary = measured_radius(poses)
    flat = answer.to_json()
    for key, value in summary.to_json().items():
        assert flat[key] == value, key  # bit for bit
    if noise == 0.0:
        assert summary.radius_of_mean_curvature == pytest.approx(radius, rel=1e-9)
    assert summary.n_strides == answer.n_strides == len(poses) - 1
