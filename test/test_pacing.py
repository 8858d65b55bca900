"""The ROS-free paced walk (pacing, stamps, holds, the one state), walker updates checked in a
worker, and the radius monitor: no DDS, a fake wall clock.

Properties, not copied numbers: released model time follows the wall clock at the factor
(and never bursts after a stall), stamps strictly grow, a missing placement is reported once
per hold and precisely, a refused answer is never applied twice, a walker update without a
periodic gait leaves the walker as it was, and the stride-pose radius of a circle is its
radius.
"""

from __future__ import annotations

import math
import time

import pytest

from bslip_ros.model import BO, find_periodic, reference_walker
from bslip_ros.parameters.walker import WALKER_PARAMS, walker_from_values
from bslip_ros.results import GaitMonitor
from bslip_ros.session import (
    FailureRecord,
    PlacementRecord,
    PlacementSource,
    Refusal,
    Sample,
    SessionState,
    StrideRecord,
    SwingRequest,
    WalkSession,
)
from bslip_ros.session.inbox import Answer
from bslip_ros.session.pacing import (
    MAX_LAG,
    SUBSCRIBER_SETTLE,
    Hold,
    HoldChange,
    HoldOverdue,
    PacedWalk,
    stamp_ns,
)
from bslip_ros.session.start import StartError, check_gait, start_walker
from bslip_ros.session.updates import WalkerUpdates

DT = 0.002


@pytest.fixture(scope="module")
def straight():
    return find_periodic(reference_walker("A", 0.05))


_BO = BO()


def _walk(sol, policy=_BO, **settings) -> PacedWalk:
    session = WalkSession.from_xc(sol.params, sol.xc, policy=policy, dt_out=DT,
                                  max_strides=settings.pop("max_strides", 0))
    return PacedWalk(session, settings)


def _samples(items) -> list[Sample]:
    return [i for i in items if isinstance(i, Sample)]


def test_released_model_time_follows_the_wall_clock_at_the_factor(straight):
    for rtf in (0.5, 1.0, 4.0):
        walk = _walk(straight, real_time_factor=rtf)
        t0 = _samples(walk.release(100.0))[-1].t
        released = []
        for i in range(1, 51):  # 50 turns of 10 ms wall
            released += _samples(walk.release(100.0 + 0.01 * i))
        model = released[-1].t - t0
        assert model == pytest.approx(rtf * 0.5, abs=DT + 1e-12), rtf
        stamps = [walk.stamp(s.t) for s in released]
        assert stamps == sorted(set(stamps))  # strictly growing


def test_a_stalled_front_end_is_not_bursted_but_reanchored(straight):
    walk = _walk(straight, real_time_factor=1.0)
    list(walk.release(0.0))
    late = _samples(walk.release(30.0))  # 30 s late: at most MAX_LAG of backlog, no burst
    assert len(late) <= 2
    after = _samples(walk.release(30.1))
    assert after[-1].t - late[-1].t == pytest.approx(0.1, abs=DT + 1e-12)
    assert MAX_LAG < 30.0


def test_free_running_releases_a_batch_per_turn(straight):
    walk = _walk(straight, real_time_factor=0.0, free_run_batch=7)
    for now in (0.0, 1.0, 2.0):
        assert len(_samples(walk.release(now))) == 7


def test_time_offset_only_grows_once_stamps_are_out(straight):
    walk = _walk(straight, time_offset=100.0)
    assert walk.offset_refusal(50.0) is None  # nothing released yet
    list(walk.release(0.0))
    reason = walk.offset_refusal(50.0)
    assert "backwards" in reason and "time_offset" in reason
    assert walk.offset_refusal(200.0) is None
    assert walk.last_ns == stamp_ns(walk.last_t, 100.0)


def test_time_offset_cannot_move_status_stamps_back_during_a_hold(straight):
    """Issue 24: a status published during the subscriber hold (nothing released yet) is
    stamped too; a lower time_offset afterwards would send /diagnostics back in time."""
    walk = _walk(straight, time_offset=100.0)
    walk.hold_for_subscribers("odom has 0 of 1 subscribers", 0.0)
    first = walk.status_stamp()
    assert first == stamp_ns(0.0, 100.0) and walk.last_ns < 0
    reason = walk.offset_refusal(50.0)
    assert reason is not None and "backwards" in reason and "100" in reason, reason
    assert walk.offset_refusal(150.0) is None
    walk.configure({"time_offset": 150.0})
    assert walk.status_stamp() > first  # and every later status stamp only grows


def test_a_missing_placement_is_held_and_reported_precisely_while_it_lasts(straight):
    walk = _walk(straight, policy=None, command_timeout=1.0, lockstep=True)
    items = list(walk.release(0.0))
    request = next(i for i in items if isinstance(i, SwingRequest))
    assert HoldChange(Hold.PLACEMENT, True) in items
    assert walk.hold is Hold.PLACEMENT and walk.label == Hold.PLACEMENT.value
    assert not [i for i in walk.release(0.5) if isinstance(i, HoldOverdue)]
    overdue = [i for i in walk.release(1.5) if isinstance(i, HoldOverdue)]
    assert len(overdue) == 1 and "has arrived yet" in overdue[0].why
    # the leg, the request's own stamp, how long it has waited, the last answer
    assert str(overdue[0]) == (f"no placement for the leg-2 swing request stamped 0.000 s "
                               f"(model time t = {request.t:.4f} s) after 1.5 s; last "
                               "answer: no placement for leg 2 has arrived yet")
    assert walk.reason == str(overdue[0])
    assert not list(walk.release(2.0))  # every command_timeout s while it lasts
    again = [i for i in walk.release(3.0) if isinstance(i, HoldOverdue)]
    assert len(again) == 1 and again[0].waited == pytest.approx(3.0)
    assert walk.holding_text(3.2).endswith("after 3.2 s; last answer: no placement for leg 2 "
                                           "has arrived yet")
    # an answer with another stamp: diagnosed with both stamps
    walk.put(2, Answer(walk.request_ns + 1_000_000, (0.0, 0.0, -1.0), "heading"))
    list(walk.release(3.5))
    assert "arrive stamped" in walk.placement_diagnosis()
    assert walk.request_ns == walk.stamp(request.t)
    # the answer stamped with the request ends the hold (reported: it was overdue)
    u = BO()(request.leg, request.t, request.y, straight.params)
    walk.put(2, Answer(walk.request_ns, tuple(u.direction), u.frame.value))
    items = list(walk.release(4.0))
    ended = [i for i in items if isinstance(i, HoldChange) and not i.started]
    assert ended and ended[0].waited == pytest.approx(4.0)
    assert walk.hold is Hold.NONE and walk.reason == ""


def test_a_hold_past_the_placement_deadline_ends_the_walk_naming_the_request(straight):
    walk = _walk(straight, policy=None, command_timeout=1.0, placement_deadline=10.0)
    list(walk.release(0.0))
    assert not [i for i in walk.release(9.9) if isinstance(i, FailureRecord)]
    failures = [i for i in walk.release(10.0) if isinstance(i, FailureRecord)]
    assert len(failures) == 1 and failures[0].termination == "no_placement"
    assert walk.state is SessionState.FAILED
    assert str(failures[0]) == walk.reason == (
        "no_placement at t = 0.0000 s: no placement for the leg-2 swing request stamped "
        "0.000 s (model time t = 0.0000 s) after 10.0 s; last answer: no placement for leg 2 "
        "has arrived yet (placement_deadline 10 s)")
    assert not list(walk.release(11.0))  # ended: nothing more
    assert walk.held == pytest.approx(10.0)


def test_achieved_rate_shows_a_slow_lockstep_controller(straight):
    """Answers that take 0.5 wall s each: the model time released per wall second (the
    real-time factor achieved) drops below the factor asked for."""
    walk = _walk(straight, policy=None, real_time_factor=1.0, command_timeout=5.0)
    now = 0.0
    for _ in range(6):
        list(walk.release(now))
        request = walk.session.request
        now += 0.5  # the controller thinks
        u = BO()(request.leg, request.t, request.y, straight.params)
        walk.put(request.leg, Answer(walk.request_ns, tuple(u.direction), u.frame.value))
        for _ in range(100):  # release what is due as wall time passes
            list(walk.release(now))
            if walk.session.request is not None and walk.hold is Hold.PLACEMENT:
                break
            now += 0.01
    rate = walk.achieved_rate()
    assert rate is not None and rate < 0.8, rate
    assert walk.held > 2.5


def test_a_refused_answer_comes_back_from_answer_and_is_not_applied_again(straight):
    session = WalkSession.from_xc(straight.params, straight.xc, dt_out=None, fallback=BO())
    session.run_until_request()
    placed = session.answer([0.0, 0.0, 1.0], "world")  # points up: refused
    assert isinstance(placed, PlacementRecord) and placed.source is PlacementSource.FALLBACK
    assert isinstance(placed.refusal, Refusal) and placed.refusal.used is PlacementSource.FALLBACK
    session.run_until_request()
    ok = session.answer(list(placed.direction), placed.frame)
    assert ok.refusal is None and ok.source is PlacementSource.EXTERNAL

    walk = PacedWalk(WalkSession.from_xc(straight.params, straight.xc, dt_out=DT,
                                         fallback=BO()), lockstep=False)
    list(walk.release(0.0))
    walk.put(2, Answer(0, (0.0, 0.0, 1.0), "world"))  # not lockstep: the latest answer
    items = list(walk.release(0.001))
    assert [i for i in items if isinstance(i, Refusal)]
    assert walk.inbox.take(2, 0, lockstep=False) is None  # forgotten


def test_the_subscriber_hold_waits_until_the_counts_settle(straight):
    walk = _walk(straight)
    change = walk.hold_for_subscribers("odom has 0 of 1 subscribers", 0.0)
    assert change == HoldChange(Hold.SUBSCRIBERS, True)
    assert walk.reason == "waiting: odom has 0 of 1 subscribers"
    assert not list(walk.release(1.0))  # nothing released while held
    assert walk.subscribers_settled("odom has 0 of 1 subscribers", (0,), 1.0) is None
    assert walk.subscribers_settled("", (1, 1), 2.0) is None
    assert walk.subscribers_settled("", (1, 1), 2.0 + SUBSCRIBER_SETTLE / 2) is None
    ended = walk.subscribers_settled("", (1, 1), 2.0 + 1.01 * SUBSCRIBER_SETTLE)
    assert ended is not None and not ended.started and walk.hold is Hold.NONE
    assert _samples(walk.release(2.5))


def test_done_and_failed_are_one_state_as_released(straight):
    walk = _walk(straight, real_time_factor=0.0, free_run_batch=10**6, max_strides=2)
    items = []
    for now in range(50):
        items += list(walk.release(float(now)))
        if walk.state is SessionState.DONE:
            break
    assert walk.state is SessionState.DONE and "max_strides = 2" in walk.reason
    assert [i.index for i in items if isinstance(i, StrideRecord)][-1] == 2 == walk.strides
    walk.session.set_max_strides(3)
    walk.walk_on()
    assert walk.state is not SessionState.DONE and walk.reason == ""
    # nothing valid for the first request (no previous placement, no fallback): FAILED,
    # once the failure record is released
    walk = _walk(straight, policy=None)
    list(walk.release(0.0))
    walk.put(2, Answer(walk.request_ns, (0.0, 0.0, 1.0), "world"))
    items = list(walk.release(0.001))
    failures = [i for i in items if isinstance(i, FailureRecord)]
    assert len(failures) == 1 and walk.state is SessionState.FAILED
    assert walk.reason == str(failures[0]) and "no_valid_placement" in walk.reason


def test_a_walker_update_without_a_gait_leaves_the_walker_as_it_was(straight):
    values = {p.name: p.default for p in WALKER_PARAMS}
    updates = WalkerUpdates(values)
    bad = {**values, "energy": 2000.0}
    updates.check(walker_from_values(bad), bad, straight)
    good = {**values, "dk": 200.0}
    updates.check(walker_from_values(good), good, straight)
    assert updates.pending
    outcomes = []
    for _ in range(1200):  # at most a minute on a loaded machine
        outcomes += updates.done()
        if len(outcomes) == 2:
            break
        time.sleep(0.05)
    (first, _), (second, _) = outcomes
    assert not first.ok and "no periodic gait" in first.error and updates.refused == 1
    assert second.ok and second.solution.params == walker_from_values(good)
    assert updates.walking == good
    # set back to the walker that walks: only the values that differ
    assert updates.set_back({**good, "energy": 2000.0}) == {"energy": 816.0}
    assert updates.set_back(good) == {}
    updates.shutdown()


def test_the_gait_check_never_raises_and_the_start_names_its_reason(straight):
    result = check_gait(walker_from_values({"energy": 100000.0, "l01": 3.0}))
    assert not result.ok and "no periodic gait" in result.error
    with pytest.raises(StartError, match="start = periodic"):
        start_walker(walker_from_values({"energy": 2000.0}), "periodic", ())
    with pytest.raises(StartError, match="start_xc"):
        start_walker(straight.params, "xc", (5.0, 0.44, 1.26, 0.95, 0.11))
    walker, solution = start_walker(straight.params, "periodic", (), periodic=straight)
    assert solution is straight and walker.t == 0.0


def test_the_stride_pose_radius_of_a_circle_is_its_radius():
    radius, n = 7.5, 12
    monitor = GaitMonitor()
    for i in range(n):  # poses on a CCW circle, heading tangent
        phi = 0.3 * i
        monitor.add(float(i), radius * math.sin(phi), radius * (1 - math.cos(phi)), phi)
    out = monitor.walking_radius(window=5)
    assert out.n_strides == 5 and out.window == 5
    assert out.radius_of_mean_curvature == pytest.approx(radius, rel=1e-12)
    assert out.stride_stamps == pytest.approx([6.0, 7.0, 8.0, 9.0, 10.0, 11.0])
    monitor.add(0.0, 0.0, 0.0, 0.0)  # sim time went backwards: a new run
    with pytest.raises(ValueError, match="at least 2 stride poses"):
        monitor.walking_radius(window=5)
