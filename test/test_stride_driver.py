"""One stride driver (``Walker.step``) behind every "place the swing leg, run the phase" loop:
the trajectory, the stride map, the gait panels, the mirror section and the noisy walk give
the same numbers as the explicit loop they replaced (bit for bit: the same operations), for
a few walkers off the reference points too.
"""

from __future__ import annotations

import numpy as np
import pytest

from bslip_ros.analysis.noise import NoiseSpec
from bslip_ros.analysis.veer import WalkTask, noisy_walk
from bslip_ros.figures.gait_panels import simulate_gait
from bslip_ros.model import BO, WO, Walker, find_periodic, reference_walker, simulate
from bslip_ros.model.coords import state_to_xc
from bslip_ros.model.mirror import mirror_section

WALKERS = {  # straight, circling (dk), circling with a rest-length difference, config C
    "A straight": reference_walker("A", 0.05),
    "A dk": reference_walker("A", 0.05, dk=400.0),
    "B dl0": reference_walker("B", 0.05, dl0=0.01),
    "C": reference_walker("C", 0.1),
}


def _explicit(params, xc, policy, phases: int, dt_out=None, heading=0.0):
    """The loop as it was written five times: place with the policy, run the phase."""
    walker = Walker.from_xc(params, xc, heading=heading)
    out = []
    for _ in range(phases):
        leg = walker.needs_placement
        if leg is not None:
            walker.place(leg, policy(leg, walker.t, walker.y.copy(), params))
        phase = walker.run_phase(dt_out)
        out.append(phase)
        if phase.failure is not None:
            break
    return walker, out


@pytest.fixture(scope="module", params=list(WALKERS))
def gait(request):
    return find_periodic(WALKERS[request.param])


def test_step_is_the_explicit_loop(gait):
    for policy in (BO(), WO(0.3)):
        ref, phases = _explicit(gait.params, gait.xc, policy, 8, dt_out=0.005, heading=0.2)
        walker = Walker.from_xc(gait.params, gait.xc, heading=0.2)
        for expected in phases:
            got = walker.step(policy, 0.005)
            np.testing.assert_array_equal(got.t, expected.t)
            np.testing.assert_array_equal(got.y, expected.y)
            np.testing.assert_array_equal(got.forces, expected.forces)
        np.testing.assert_array_equal(walker.y, ref.y)
        assert walker.t == ref.t


def test_the_drivers_give_the_previous_stride_end_states(gait):
    ref, _ = _explicit(gait.params, gait.xc, BO(), 4 * 3, dt_out=0.002)
    trajectory = simulate(gait.params, gait.xc, n_strides=3, dt_out=0.002)
    np.testing.assert_allclose(trajectory.sections[-1], ref.y, rtol=0, atol=1e-12)
    walker = Walker.from_xc(gait.params, gait.xc)
    for _ in range(3):
        stride = walker.run_stride(BO())
    np.testing.assert_allclose(stride.y, ref.y, rtol=0, atol=1e-12)
    run = simulate_gait(gait.params, strides=3, guess=gait.xc)
    np.testing.assert_allclose(run.y[-1], ref.y, rtol=0, atol=1e-12)
    # periodic: the end state is the start's x_c (the property behind all of them)
    xc = state_to_xc(ref.y, ref.feet[1])
    np.testing.assert_allclose(xc, gait.xc, atol=1e-8)


def test_the_mirror_section_is_the_explicit_half_stride(gait):
    ref, _ = _explicit(gait.params, gait.xc, BO(), 2)
    (leg,) = ref.feet
    y, foot = ref.y.copy(), ref.feet[leg].copy()
    y[1], y[4], foot[1] = -y[1], -y[4], -foot[1]
    np.testing.assert_allclose(mirror_section(gait.params, gait.xc), state_to_xc(y, foot),
                               rtol=0, atol=1e-12)


def test_a_noiseless_noisy_walk_is_the_explicit_walk(gait):
    ref, _ = _explicit(gait.params, gait.xc, BO(), 4 * 3)
    walk = noisy_walk(WalkTask(gait.params, tuple(gait.xc), 3, NoiseSpec(), 0))
    assert walk.failure is None
    np.testing.assert_allclose(walk.xy[-1], ref.y[:2], rtol=0, atol=1e-12)
