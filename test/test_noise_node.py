"""Motor noise in the walk session and the simulator node: for the same seed they walk the
same path as ``bslip veer`` (the noise is applied at the same swing starts, drawn from the
same streams)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ros_helpers import node_output, published_per_topic
from walker_probe import SIM, WalkerProbe, node_args, xyz, yaw

from bslip_ros.analysis.noise import LegNoise, NoiseSpec, walker_seed
from bslip_ros.analysis.veer import WalkTask, noisy_walk
from bslip_ros.model import BO, find_periodic, reference_walker
from bslip_ros.session import StrideRecord, WalkSession

NOISE = NoiseSpec({"k": 300.0, "alpha": math.radians(0.3)}, kind="fgn", hurst=0.8)
SEED = walker_seed(7, 1)  # walker 1 of `bslip veer --seed 7`


@pytest.fixture(scope="module")
def gait():
    params = reference_walker("A", 0.05)
    return params, tuple(float(v) for v in find_periodic(params).xc)


def test_session_with_the_noise_hook_walks_the_veer_path(gait):
    params, xc = gait
    strides = 8
    veer = noisy_walk(WalkTask(params, xc, strides, NOISE, SEED))
    session = WalkSession.from_xc(params, xc, policy=BO(),
                                  swing_hook=LegNoise(NOISE, SEED).apply)
    records = session.run(strides)
    sections = [r for r in records if isinstance(r, StrideRecord)]
    xy = np.array([r.y[:2] for r in sections])
    assert len(xy) == strides + 1
    assert np.abs(xy - veer.xy).max() < 1e-12
    assert abs(session.energy() - params.energy) < 1e-6  # noise at swing start: no energy
    straight = noisy_walk(WalkTask(params, xc, strides, NoiseSpec(), SEED))
    assert np.abs(xy - straight.xy).max() > 1e-4  # the noise does change the path


@pytest.mark.ros
def test_simulator_node_noise_block_walks_the_veer_path(launch, ros_node, gait):
    params, xc = gait
    strides = 5
    probe = WalkerProbe(ros_node)
    argv = node_args("bslip-simulator", SIM, "walker.yaml", leg_placement="bo",
                     max_strides=strides, shutdown_on_done=True, wait_for_subscribers=1,
                     real_time_factor=0.0, publish_clock=False, free_run_batch=50,
                     noise_k=300.0, noise_alpha_deg=0.3, noise_kind="fgn", noise_hurst=0.8,
                     noise_seed=SEED)
    proc = launch(argv, "sim")
    probe.spin_until(lambda: proc.poll() is not None, 90.0)
    assert proc.poll() == 0, node_output(proc)
    probe.receive_all(published_per_topic(proc))
    veer = noisy_walk(WalkTask(params, xc, strides, NOISE, SEED))
    got = np.array([xyz(p.pose.position)[:2] for p in probe.strides])
    assert got.shape == (strides + 1, 2)
    assert np.abs(got - veer.xy).max() < 1e-9
    yaws = np.array([yaw(p.pose.orientation) for p in probe.strides])
    assert np.abs(np.remainder(yaws - veer.heading + math.pi, 2 * math.pi) - math.pi
                  ).max() < 1e-9


def test_a_noise_draw_outside_the_valid_range_fails_the_walk_with_its_reason(gait):
    """Huge noise (k drawn <= 0): the session ends FAILED "invalid_parameter", as bslip
    veer's walk does, instead of raising out of the node's stepping."""
    from bslip_ros.session import FailureRecord, SessionState

    params, xc = gait
    huge = NoiseSpec({"k": 1e5})
    session = WalkSession.from_xc(params, xc, policy=BO(),
                                  swing_hook=LegNoise(huge, 3).apply)
    records = session.run(20)
    assert session.state is SessionState.FAILED
    failures = [r for r in records if isinstance(r, FailureRecord)]
    assert [f.reason for f in failures] == ["invalid_parameter"]
    assert noisy_walk(WalkTask(params, xc, 20, huge, 3)).failure == "invalid_parameter"
