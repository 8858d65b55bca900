"""A failed step names its cause (issue 19), and the session's one-call half stride is the
per-phase walk to the bit.

ROS-free. An unreachable placement (alpha = 80 deg: the touchdown height l0 sin(alpha) =
0.985 m lies above the CoM's reach before the stance leg unloads) is accepted - it points
down - and the walk then fails: the failure must name that placement (leg, request stamp,
alpha, beta, frame) and what went wrong (the stance leg unloaded before it touched down);
a placement that touches down and fails later names its touchdown. Both stepping paths
(``dt_out`` None: one compiled call per step; ``dt_out`` 0: one kernel call per phase) give
the same records and the same failure.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from bslip_ros.envs import WalkerEnv, load_walker
from bslip_ros.model import find_periodic, heading_direction
from bslip_ros.session import (
    TERMINATIONS,
    EventRecord,
    FailureRecord,
    Sample,
    SessionState,
    StrideRecord,
    SwingRequest,
    WalkSession,
)

CIRCLE = Path(__file__).resolve().parents[1] / "config" / "circle.yaml"


@pytest.fixture(scope="module")
def gait():
    return find_periodic(load_walker(CIRCLE))


def _walk(gait, dt_out, placements: dict[int, float] | None = None, steps: int = 12):
    """External answers: BO angles, except alpha (deg) at the request numbers given."""
    p = gait.params
    session = WalkSession.from_xc(p, gait.xc, dt_out=dt_out)
    records = session.run_until_request()
    for n in range(steps):
        if session.state is not SessionState.AWAITING_PLACEMENT:
            break
        leg = session.request.leg
        alpha = math.radians((placements or {}).get(n, math.degrees(p.alpha[leg - 1])))
        session.answer(heading_direction(alpha, p.beta[leg - 1]), "heading")
        records += session.run_until_request()
    return session, records


def _same(a, b) -> None:
    assert type(a) is type(b)
    for name in a.__dataclass_fields__:
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y)
        elif hasattr(x, "__dataclass_fields__"):
            _same(x, y)
        elif isinstance(x, dict):
            assert x.keys() == y.keys()
            for key in x:
                np.testing.assert_array_equal(x[key], y[key])
        else:
            assert x == y or (x != x and y != y), (name, x, y)


@pytest.mark.parametrize("placements", [None, {5: 80.0}, {4: 20.0}])
def test_one_call_half_stride_is_the_per_phase_walk(gait, placements):
    fast, fast_records = _walk(gait, None, placements)
    slow, slow_records = _walk(gait, 0.0, placements)
    kinds = (Sample, EventRecord, StrideRecord, SwingRequest, FailureRecord)
    fast_records = [r for r in fast_records if isinstance(r, kinds)]
    slow_records = [r for r in slow_records if isinstance(r, kinds)]
    assert len(fast_records) == len(slow_records)
    for a, b in zip(fast_records, slow_records, strict=True):
        _same(a, b)
    assert fast.state is slow.state
    assert str(fast.failure) == str(slow.failure)


def test_unreachable_placement_failure_names_it(gait):
    session, records = _walk(gait, None, {5: 80.0})
    assert session.state is SessionState.FAILED
    failure = session.failure
    leg = failure.placement.leg
    request = [r for r in records if isinstance(r, SwingRequest)][5]
    assert leg == request.leg
    assert failure.placement.t == request.t and math.isnan(failure.touchdown_t)  # had not
    assert math.degrees(failure.placement.alpha) == pytest.approx(80.0, abs=1e-9)
    beta = math.degrees(gait.params.beta[leg - 1])
    assert math.degrees(failure.placement.beta) == pytest.approx(beta, abs=1e-9)
    text = str(failure)
    assert text.startswith(f"flight at t = {failure.t:.4f} s: stance leg {3 - leg} unloaded")
    assert f"after the leg-{leg} placement α = 80.0°, β = {beta:.1f}° (heading frame, " \
           f"request stamped {request.t:.4f} s" in text, text
    assert "before it touched down (touchdown height l0 sin α = 0.985 m)" in text, text
    assert failure.termination == "flight" and failure.termination in TERMINATIONS
    # the time it names is the model's: the stance leg unloaded that long after the request
    assert f"{failure.t - request.t:.2f} s after the leg-{leg}" in text


def test_a_placement_that_touched_down_is_named_with_its_touchdown(gait):
    """A placement far behind the CoM (alpha = 126 deg in the heading frame is alpha = 54 deg
    pointing backwards: it points down, so the session takes it) touches down, then the
    walk fails in double support: named with its touchdown time."""
    session, records = _walk(gait, None, {3: 126.0})
    failure = session.failure
    assert failure is not None and not math.isnan(failure.touchdown_t), failure
    touchdowns = [r for r in records if isinstance(r, EventRecord)
                  and r.leg == failure.placement.leg]
    assert touchdowns[-1].t == failure.touchdown_t
    assert math.degrees(failure.placement.alpha) == pytest.approx(54.0, abs=1e-9)
    assert f"touched down at {failure.touchdown_t:.4f} s" in str(failure)


def test_the_env_refuses_what_docs_gym_md_refuses_and_names_what_fails():
    env = WalkerEnv(config=CIRCLE)
    obs, _ = env.reset(seed=0)
    for _ in range(4):
        obs, *_ = env.step(env.bo_action(int(obs[0])))
    leg = int(obs[0])
    dalpha = math.radians(80.0) - env.params.alpha[leg - 1]
    obs, reward, terminated, truncated, info = env.step(np.array([dalpha, env.params.beta[
        leg - 1]]))
    assert terminated and info["termination"] == "flight"
    assert f"leg-{leg} placement α = 80.0°" in info["failure"], info["failure"]
