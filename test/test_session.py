"""The ROS-free walk session: physics of the placement contract, refusals, bookkeeping.

No DDS here: the session runs on the kernel (``bslip_ros.model.Walker``) and is checked
against the kernel's periodic solution (``find_periodic``, what ``bslip solve`` prints),
energy conservation and the geometry of a touchdown (the foot lands at rest length).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bslip_ros.model import BO, WO, find_periodic, reference_walker
from bslip_ros.session import (
    EventKind,
    EventRecord,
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
from bslip_ros.session.inbox import Answer, PlacementInbox

DT = 0.002


@pytest.fixture(scope="module")
def straight():
    return find_periodic(reference_walker("A", 0.05))


def _of(records, kind):
    return [r for r in records if isinstance(r, kind)]


def _energy(sample: Sample, params) -> float:
    """E = 1/2 m |v|^2 + m g z + sum F^2 / (2 k) (docs/model.md), from a sample alone."""
    y, f = sample.y, sample.forces
    e = 0.5 * params.m * float(y[3:] @ y[3:]) + params.m * params.g * y[2]
    return e + sum(float(f[i] @ f[i]) / (2.0 * params.k[i]) for i in range(2))


def test_bo_session_reproduces_the_periodic_gait_and_conserves_energy(straight):
    session = WalkSession.from_xc(straight.params, straight.xc, policy=BO(), dt_out=DT)
    records = session.run(strides=5)
    strides = _of(records, StrideRecord)
    assert [s.index for s in strides] == list(range(6))  # the start and 5 strides
    assert np.abs(strides[5].xc - straight.xc).max() < 1e-8
    assert max(np.abs(s.xc - straight.xc).max() for s in strides) < 1e-8
    assert max(abs(s.heading - strides[0].heading) for s in strides) < 1e-9  # straight

    samples = _of(records, Sample)
    t = np.array([s.t for s in samples])
    assert np.all(np.diff(t) >= 0.0)
    energies = np.array([_energy(s, straight.params) for s in samples])
    rel = np.abs(energies - straight.params.energy) / straight.params.energy
    assert rel.max() < 1e-8, rel.max()
    assert session.energy() == pytest.approx(straight.params.energy, rel=1e-8)

    # two requests per stride, each answered in-process, events alternate TD2 TO1 TD1 TO2
    requests = _of(records, SwingRequest)
    assert [r.leg for r in requests] == [2, 1] * 5 + [2]
    assert session.requests == len(requests)
    assert all(p.source is PlacementSource.POLICY for p in _of(records, PlacementRecord))
    events = [(e.kind, e.leg) for e in _of(records, EventRecord)]
    assert events == [(EventKind.TOUCHDOWN, 2), (EventKind.TAKEOFF, 1),
                      (EventKind.TOUCHDOWN, 1), (EventKind.TAKEOFF, 2)] * 5


def test_external_answers_in_lockstep_are_the_stride_map(straight):
    """No policy: every request waits for its answer (here the BO placement, given from
    outside as a direction and a frame name): the same gait, 2 requests per stride."""
    session = WalkSession.from_xc(straight.params, straight.xc, dt_out=None, max_strides=5)
    bo = BO()
    answered = 0
    records = session.run_until_request()
    while session.state is SessionState.AWAITING_PLACEMENT:
        request = session.request
        placement = bo(request.leg, request.t, request.y.copy(), session.params)
        frame = getattr(placement.frame, "value", placement.frame)
        record = session.answer(list(placement.direction), frame)
        assert record.source is PlacementSource.EXTERNAL and record.frame == frame
        answered += 1
        records += session.run_until_request()
    assert session.state is SessionState.DONE and session.strides == 5
    assert answered == 2 * 5
    strides = _of(records, StrideRecord)
    assert np.abs(strides[-1].xc - straight.xc).max() < 1e-8
    with pytest.raises(RuntimeError, match="no swing request"):
        session.answer([0.0, 0.0, -1.0], "world")
    session.set_max_strides(6)  # walks on to the new limit
    assert session.state is SessionState.AWAITING_PLACEMENT


def _steeper(session: WalkSession, extra: float) -> tuple[np.ndarray, str]:
    """The BO placement of the open request with its elevation raised by ``extra`` rad."""
    request = session.request
    placement = BO()(request.leg, request.t, request.y.copy(), session.params)
    u = np.asarray(placement.direction, dtype=float)
    horizontal = u[:2] / np.linalg.norm(u[:2])
    alpha = math.asin(-u[2]) + extra
    out = np.array([*(math.cos(alpha) * horizontal), -math.sin(alpha)])
    return out, getattr(placement.frame, "value", placement.frame)


@pytest.mark.parametrize("extra_deg", [3.0, 5.0, -5.0])
def test_an_angle_other_than_alpha_touches_down_at_rest_length_without_energy(straight,
                                                                            extra_deg):
    """Issue 11: a leg angle different from ``alpha`` used to land pre-compressed (27.7 J
    injected). Now the leg lands when its foot point reaches the ground: at rest length,
    and the energy of the whole step is conserved."""
    params = straight.params
    session = WalkSession.from_xc(params, straight.xc, dt_out=DT)
    start = session.run_until_request()
    direction, frame = _steeper(session, math.radians(extra_deg))
    session.answer(direction, frame)
    step = start + session.run_until_request()  # SS(1) -> TD(2) -> DS -> TO(1)
    (touchdown,) = [e for e in _of(step, EventRecord) if e.kind is EventKind.TOUCHDOWN]
    assert touchdown.leg == 2
    assert np.linalg.norm(touchdown.y[:3] - touchdown.point) == pytest.approx(params.l0[1],
                                                                             abs=1e-9)
    assert touchdown.point[2] == 0.0
    energies = np.array([_energy(s, params) for s in _of(step, Sample)])
    assert np.abs(energies - params.energy).max() / params.energy < 1e-6
    assert session.state is SessionState.AWAITING_PLACEMENT and session.request.leg == 1


IMPOSSIBLE = {
    "points up": ([0.3, 0.0, math.sqrt(1.0 - 0.09)], "world", "u_z"),
    "horizontal": ([1.0, 0.0, 0.0], "heading", "u_z"),
    "nan": ([math.nan, 0.0, -1.0], "world", "nan"),
    "not unit": ([0.0, 0.0, -2.0], "world", "unit"),
    "unknown frame": ([0.3, 0.0, -0.954], "map", "frame"),
}


@pytest.mark.parametrize("case", list(IMPOSSIBLE))
def test_an_impossible_placement_is_refused_with_its_reason_and_replaced(straight, case):
    direction, frame, word = IMPOSSIBLE[case]
    session = WalkSession.from_xc(straight.params, straight.xc, fallback=BO(), dt_out=None)
    records = session.run_until_request()
    # the first request has no previous placement: the fallback policy is used
    record = session.answer(direction, frame)
    assert record is not None and record.source is PlacementSource.FALLBACK
    refusal = session.last_refusal
    assert refusal.leg == 2 and refusal.frame == frame and refusal.used is record.source
    assert word in refusal.reason.lower(), refusal.reason
    records += session.run_until_request()
    # the next request of leg 1 answered well, then leg 2 again impossibly: its previous
    # valid placement (the fallback's) is used
    bo = BO()
    for _ in range(3):
        request = session.request
        if request.leg == 2:
            record = session.answer(direction, frame)
            assert record.source is PlacementSource.PREVIOUS
        else:
            placement = bo(request.leg, request.t, request.y.copy(), session.params)
            session.answer(placement.direction, placement.frame)
        records += session.run_until_request()
    assert session.refusals == 2
    refusals = _of(records, Refusal)
    assert len(refusals) == 2 and all(word in r.reason.lower() for r in refusals)
    # every refusal comes right before the placement that replaced it
    for refusal in refusals:
        i = records.index(refusal)
        assert isinstance(records[i + 1], PlacementRecord) and records[i + 1].t == refusal.t
    # ... and the walk went on, on the periodic gait (BO is what replaced them)
    assert session.state is SessionState.AWAITING_PLACEMENT and session.strides == 2
    assert np.abs(_of(records, StrideRecord)[-1].xc - straight.xc).max() < 1e-8


def test_a_touchdown_height_above_a_descending_com_is_refused(straight):
    """The CoM already below the touchdown height -l0 u_z while it descends: the foot
    could never reach the ground. (While the CoM still rises the kernel accepts it.)"""
    xc = straight.xc.copy()
    xc[:2] = 0.94, -abs(xc[1])  # descending at the start of leg 2's swing, above BO's
    # touchdown height l0 sin(alpha) = 0.934 m
    session = WalkSession.from_xc(straight.params, xc, fallback=BO())
    session.run_until_request()
    record = session.answer([0.0, 0.01, -math.sqrt(1.0 - 1e-4)], "heading")
    assert record.source is PlacementSource.FALLBACK
    assert "height" in session.last_refusal.reason and "CoM" in session.last_refusal.reason


def test_nothing_valid_left_is_a_failure_with_the_reasons(straight):
    session = WalkSession.from_xc(straight.params, straight.xc)  # no fallback
    session.run_until_request()
    assert session.answer([0.0, 0.0, 1.0], "world") is None
    assert session.state is SessionState.FAILED
    failure = session.failure
    assert failure.reason == "no_valid_placement" and "leg 2" in failure.detail
    assert "u_z" in failure.detail.lower()
    records = session.advance()
    assert isinstance(records[-1], FailureRecord) and isinstance(records[-2], Refusal)


def test_wo_world_frame_session_and_parameter_updates_at_the_section(straight):
    """WO answers in the world frame; new walker parameters apply at the next section."""
    session = WalkSession.from_xc(straight.params, straight.xc, policy=WO(0.0), dt_out=None)
    records = session.run(strides=1)
    assert {p.frame for p in _of(records, PlacementRecord)} == {"world"}
    stiffer = straight.params.replace(k1=straight.params.k1 + 500.0)
    session.set_params(stiffer)
    assert session.params != stiffer  # not in the middle of a stride ...
    session.run(strides=1)
    assert session.params == stiffer  # ... at the next section


@pytest.mark.parametrize("dbeta_deg", [2.0, -2.0])
def test_a_positive_dbeta_steers_the_way_docs_placement_md_says(dbeta_deg):
    """docs/placement.md: the sign of the turn for a positive dbeta (measured here on the
    periodic gait with BO; docs/model.md: leg 1 right, beta towards the right)."""
    solution = find_periodic(reference_walker("A", 0.05, dbeta=math.radians(dbeta_deg)))
    session = WalkSession.from_xc(solution.params, solution.xc, policy=BO(), dt_out=None)
    strides = _of(session.run(strides=3), StrideRecord)
    turn = math.remainder(strides[-1].heading - strides[0].heading, 2 * math.pi)
    # positive dbeta: counter-clockwise seen from above (a left turn, towards leg 2)
    assert math.copysign(1.0, turn) == math.copysign(1.0, dbeta_deg)
    assert abs(turn) > 1e-3


def test_inbox_matches_stamps_and_says_why_nothing_fits():
    inbox = PlacementInbox(memory=3)
    assert inbox.take(2, 274_000_000, lockstep=True) is None
    assert inbox.diagnose(2, 274_000_000) == "no placement for leg 2 has arrived yet"
    for k in range(5):
        inbox.put(2, Answer(12_301_000_000 + k, (0.0, 0.0, -1.0), "world"))
    assert inbox.diagnose(2, 274_000_000) == \
        "placements for leg 2 arrive stamped 12.301000004 s, the request was 0.274 s"
    assert inbox.take(2, 12_301_000_000, lockstep=True) is None  # forgotten (memory 3)
    assert inbox.take(2, 12_301_000_003, lockstep=True).stamp_ns == 12_301_000_003
    assert inbox.take(2, 12_301_000_003, lockstep=True) is None  # consumed
    assert inbox.take(2, 0, lockstep=False).stamp_ns == 12_301_000_004  # the latest, kept
    assert inbox.take(2, 1, lockstep=False).stamp_ns == 12_301_000_004
    inbox.forget_latest(2)
    assert inbox.take(2, 1, lockstep=False) is None and inbox.take(1, 1, False) is None
    inbox.put(1, Answer(12_301_000_000, (0.0, 0.0, -1.0), "world"))
    assert inbox.diagnose(1, 274_000_000) == \
        "placements for leg 1 arrive stamped 12.301 s, the request was 0.274 s"


def test_the_swing_hook_sets_each_steps_parameters_from_the_nominal_ones(straight):
    """The seam for motor noise: called once per swing start, before its request, with the
    nominal parameters; the step then walks with what it set (energy unchanged: in swing)."""
    calls = []

    def hook(walker, leg, nominal):
        calls.append((walker.t, leg, nominal))
        walker.params = nominal.replace(**{f"k{leg}": nominal.k[leg - 1] + 100.0 * len(calls)})

    session = WalkSession.from_xc(straight.params, straight.xc, policy=BO(), max_strides=2,
                                  swing_hook=hook)
    records = session.run()
    requests = _of(records, SwingRequest)
    assert [(t, leg) for t, leg, _ in calls] == [(r.t, r.leg) for r in requests]
    assert all(nominal is straight.params for *_, nominal in calls)
    last_leg = calls[-1][1]
    assert session.params.k[last_leg - 1] == straight.params.k[last_leg - 1] + 100.0 * len(calls)
    session.set_max_strides(3)  # walking on from DONE: the next swing's draw, once
    session.set_max_strides(3)
    requests += _of(session.run(), SwingRequest)
    assert [(t, leg) for t, leg, _ in calls] == [(r.t, r.leg) for r in requests]
    assert len(requests) == 2 * 3
