"""Disturbances and robustness (docs/robustness.md): properties that follow from the model.

- a cut phase is the same motion (a zero push changes nothing), a push changes the energy
  by ½ m (|v + Δv|² - |v|²) and the walk conserves the new energy;
- ground: a walk on ground raised by h everywhere is the flat walk translated by h;
- small pushes decay at the rate of the eigenvalues, |λ|max^n;
- mirror: for the symmetric walker a left push at phase φ of leg 1's single support is the
  mirror image of a right push at φ of leg 2's, half a stride later;
- WO, unstable by its eigenvalues, never recovers; BO, stable, recovers from small pushes;
- the gait sensitivity norm of the linearisation matches the simulated one.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from bslip_ros.analysis.robustness import (
    CaseSpec,
    Outcome,
    build_case,
    largest,
    push_schedule,
    run_trial,
    step_schedule,
)
from bslip_ros.model import (
    BO,
    DisturbanceError,
    Frame,
    GroundProfile,
    GroundStep,
    Push,
    Schedule,
    Walker,
    reference_solution,
    reference_walker,
    wrap_angle,
)
from bslip_ros.session import (
    DisturbanceKind,
    DisturbanceRecord,
    EventRecord,
    StrideRecord,
    WalkSession,
)


@pytest.fixture(scope="module")
def gait():
    return reference_solution("A", 0.05)


@pytest.fixture(scope="module")
def bo_case():
    return build_case(CaseSpec(reference_walker("A", 0.05), "bo"))


@pytest.fixture(scope="module")
def wo_case():
    return build_case(CaseSpec(reference_walker("A", 0.05), "wo"))


def _walk(params, xc, schedule, strides, heading=0.0):
    session = WalkSession(Walker.from_xc(params, xc, heading=heading), policy=BO(),
                          disturbances=schedule, max_strides=strides)
    return session, session.run(strides)


def _sections(records):
    return [r for r in records if isinstance(r, StrideRecord)]


def test_push_validation():
    with pytest.raises(DisturbanceError, match="either t"):
        Push((0.1, 0, 0))
    with pytest.raises(DisturbanceError, match="phase = 1 is out of range"):
        Push((0.1, 0, 0), leg=1, phase=1.0)
    with pytest.raises(DisturbanceError, match="leg = 3"):
        Push((0.1, 0, 0), leg=3, phase=0.5)
    with pytest.raises(DisturbanceError, match="dv"):
        Push((math.nan, 0, 0), t=0.1)
    with pytest.raises(DisturbanceError, match="from_step"):
        GroundStep(0.01, -1)


def test_zero_push_is_the_uncut_walk(gait):
    _s, plain = _walk(gait.params, gait.xc, None, 2)
    _s, cut = _walk(gait.params, gait.xc, Schedule(pushes=(Push((0, 0, 0), t=0.21),
                                                           Push((0, 0, 0), t=0.55))), 2)
    a, b = _sections(plain)[-1], _sections(cut)[-1]
    assert np.allclose(a.y, b.y, atol=1e-9, rtol=0)
    assert abs(a.t - b.t) < 1e-9


def test_push_energy_and_record(gait):
    dv = np.array([0.05, -0.1, 0.02])
    session, records = _walk(gait.params, gait.xc, Schedule(pushes=(
        Push(dv, Frame.WORLD, t=0.3),)), 2)
    pushes = [r for r in records if isinstance(r, DisturbanceRecord)]
    assert len(pushes) == 1 and pushes[0].kind is DisturbanceKind.PUSH
    assert pushes[0].t == pytest.approx(0.3, abs=1e-15)
    assert np.allclose(pushes[0].dv, dv)
    # the state just before the push, from the samples
    before = [r for r in records if hasattr(r, "forces") and r.t == pushes[0].t][0]
    v = before.y[3:]
    gain = 0.5 * gait.params.m * (np.dot(v + dv, v + dv) - np.dot(v, v))
    assert session.energy() == pytest.approx(gait.params.energy + gain, abs=1e-6)


def test_phase_push_lands_at_its_fraction_of_single_support(gait):
    walker = Walker.from_xc(gait.params, gait.xc)
    ss2 = walker.run_stride(BO()).events  # TD2, TO1, TD1, TO2 of the undisturbed stride
    for leg, phase, (t0, t1) in ((1, 0.3, (0.0, ss2[0].t)), (2, 0.6, (ss2[1].t, ss2[2].t))):
        _s, records = _walk(gait.params, gait.xc,
                            Schedule(pushes=(Push((0, 0.01, 0), leg=leg, phase=phase),)), 1)
        push = next(r for r in records if isinstance(r, DisturbanceRecord))
        assert push.t == pytest.approx(t0 + phase * (t1 - t0), abs=1e-12)


def test_raised_ground_is_the_flat_walk_translated(gait):
    h = 0.037
    _s, flat = _walk(gait.params, gait.xc, None, 3)
    walker = Walker.from_xc(gait.params, gait.xc)
    walker.y[2] += h
    walker.feet[1][2] += h
    session = WalkSession(walker, policy=BO(), max_strides=3,
                          disturbances=Schedule(ground=GroundProfile(heights=(h,))))
    raised = session.run(3)
    a, b = _sections(flat)[-1], _sections(raised)[-1]
    assert np.allclose(b.y - a.y, [0, 0, h, 0, 0, 0], atol=1e-9, rtol=0)
    assert np.allclose(a.xc, b.xc, atol=1e-9)
    assert not any(isinstance(r, DisturbanceRecord) for r in raised)


def test_step_down_is_recorded_and_adds_m_g_dh(gait):
    dh = -0.01
    session, records = _walk(gait.params, gait.xc,
                             Schedule(ground=GroundProfile(steps=(GroundStep(dh, 1),))), 3)
    steps = [r for r in records if isinstance(r, DisturbanceRecord)]
    assert [(s.kind, s.step, s.leg) for s in steps] == [(DisturbanceKind.GROUND_STEP, 1, 1)]
    assert steps[0].dh == pytest.approx(dh) and steps[0].height == pytest.approx(dh)
    last = _sections(records)[-1]
    p = gait.params
    e_rel = session.energy() - p.m * p.g * last.foot1[2]
    assert e_rel == pytest.approx(p.energy - p.m * p.g * dh, abs=1e-6)


def test_small_push_decays_at_the_eigenvalue_rate(bo_case):
    """The section deviation in the dominant eigen-coordinate of the exact Jacobian (a
    complex pair for A(0.05): the max-norm of the deviation beats, its modulus does not)
    shrinks like |λ|max^n in the linear regime."""
    from bslip_ros.analysis.robustness import _sections
    from bslip_ros.model.periodic import ReducedMap
    from bslip_ros.model.sensitivity import section_regular, x4_to_regular

    lam = bo_case.max_abs_eigenvalue
    assert lam < 1.0
    sections, failure = _sections(bo_case, push_schedule(bo_case, "left", 0.3, 1e-4), 45)
    assert failure is None
    y, foot = sections[-1]
    p = bo_case.params
    xs = bo_case.target(bo_case.params.energy + _energy_gain(y, foot, p)).xc
    x4 = [xs[0], xs[1], xs[3], xs[4]]
    jac = ReducedMap(p.replace(energy=p.energy + _energy_gain(y, foot, p))).regular_jacobian(x4)
    eig, left = np.linalg.eig(jac.T)
    w = left[:, int(np.argmax(np.abs(eig)))]
    r_star = x4_to_regular(x4)
    c = np.array([abs(w @ (section_regular(y, f)[0] - r_star)) for y, f in sections])
    assert c[0] > 1e-7  # the push excites the slowest mode
    rate = (c[40] / c[5]) ** (1.0 / 35.0)
    assert rate == pytest.approx(lam, rel=2e-3)


def _energy_gain(y, foot, p):
    from bslip_ros.model.coords import energy

    return energy(y, {1: foot}, p) - p.energy


def _relative(event_y, foot, leg):
    """[z, ż, |v|, l, ζ] of the state at a takeoff relative to the stance foot, with ζ's
    sign flipped for leg 2 (the mirror image of leg 1's)."""
    d = event_y[:3] - foot
    zeta = wrap_angle(math.atan2(event_y[4], event_y[3]) - math.atan2(-d[1], -d[0]))
    sign = 1.0 if leg == 1 else -1.0
    return np.array([d[2], event_y[5], np.linalg.norm(event_y[3:]), np.linalg.norm(d),
                     sign * zeta])


def _takeoff_states(records):
    """The relative state at every takeoff (stance = the other leg)."""
    feet, out = {}, []
    for r in records:
        if isinstance(r, EventRecord):
            if r.kind.value == "touchdown":
                feet[r.leg] = r.point
            else:
                stance = 3 - r.leg
                out.append(_relative(r.y, feet[stance], stance))
    return out


def test_mirror_push_left_on_leg1_equals_right_on_leg2(gait):
    assert gait.params.is_symmetric
    walker0 = Walker.from_xc(gait.params, gait.xc)
    first = walker0.run_stride(BO()).events[0]  # TD2: leg 1's foot is known from the start
    phi = 0.4
    left = Schedule(pushes=(Push.along("left", 0.15, leg=1, phase=phi),))
    right = Schedule(pushes=(Push.along("right", 0.15, leg=2, phase=phi),))
    sessions = [WalkSession(Walker.from_xc(gait.params, gait.xc), policy=BO(),
                            disturbances=s, max_strides=6) for s in (left, right)]
    recs = [s.run(6) for s in sessions]
    feet1 = {1: np.array(walker0.feet.get(1, [0.0, 0.0, 0.0]))}
    assert first.leg == 2 and feet1
    a, b = (_takeoff_states(r) for r in recs)
    # a's takeoff k+1 (TO2 of stride.., stance leg 1 after the push on leg 1's support)
    # mirrors b's takeoff k+2: b's push comes half a stride later
    n = min(len(a) - 1, len(b) - 2)
    assert n >= 8
    for k in range(n):
        assert np.allclose(a[k], b[k + 1], atol=1e-8), k


def test_wo_unstable_never_recovers_bo_recovers(bo_case, wo_case):
    assert wo_case.max_abs_eigenvalue > 1.0  # the paper: unstable under WO
    for direction in ("forward", "left", "down"):
        for phase in (0.0, 0.45):
            for m in (0.002, 0.02, 0.2):
                out = run_trial(wo_case, push_schedule(wo_case, direction, phase, m))
                assert not out.recovered, (direction, phase, m, out.cause)
                out = run_trial(bo_case, push_schedule(bo_case, direction, phase, 0.02))
                assert out.recovered, (direction, phase, out.cause)
    assert run_trial(bo_case, step_schedule(-0.005)).recovered
    # and not by definition only: a small push grows by about |λ|max per stride under WO
    walk = run_trial(wo_case, push_schedule(wo_case, "left", 0.3, 1e-9), strides=8,
                     survive=True)
    d = np.array(walk.deviation)
    assert walk.recovered and d[7] > 1e-3  # survived 8 strides, far off the gait
    assert (d[7] / d[2]) ** 0.2 == pytest.approx(wo_case.max_abs_eigenvalue, rel=1e-3)


def test_undisturbed_gait_is_its_own_target(bo_case, wo_case):
    for case in (bo_case, wo_case):
        out = run_trial(case, Schedule(), strides=3, survive=True)
        assert out.recovered and len(out.deviation) == 3
        assert max(out.deviation) < 1e-8
    out = run_trial(bo_case, Schedule())
    assert out.recovered and out.strides == 1


def test_bisection_finds_a_known_threshold():
    calls = []

    def trial(m):
        calls.append(m)
        ok = m <= 0.337
        return Outcome(ok, "recovered" if ok else "fall", 3 if ok else None, (), 0.0)

    res = largest(trial, 0.1, 6.4, 0.005)
    assert res.value <= 0.337 < res.fails_at and res.fails_at - res.value <= 0.005
    assert res.cause == "fall" and res.trials == len(calls)


def test_gsn_linear_matches_simulated(bo_case):
    from bslip_ros.analysis.gait_sensitivity import linear_norm, linearise, simulated_norm

    lin = linearise(bo_case)
    assert lin.max_abs_eigenvalue == pytest.approx(bo_case.max_abs_eigenvalue, rel=1e-4)
    linear = linear_norm(lin)
    sim = simulated_norm(bo_case, sigma=1e-4, strides=600, seed=3)
    # 600 strides: the sample standard deviations carry a few % of sampling error
    assert sim.gsn == pytest.approx(linear.gsn, rel=0.1)
    for name, value in linear.parts.items():
        assert sim.parts[name] == pytest.approx(value, rel=0.15), name


def test_linearisation_state_block_matches_the_exact_jacobian(bo_case):
    from bslip_ros.analysis.gait_sensitivity import linearise
    from bslip_ros.model.periodic import ReducedMap

    lin = linearise(bo_case)
    exact = ReducedMap(bo_case.params).regular_jacobian(
        [bo_case.xc[0], bo_case.xc[1], bo_case.xc[3], bo_case.xc[4]])
    assert np.allclose(lin.A[:4, :4], exact, atol=1e-5)


def test_cli_robustness_json(capsys):
    from bslip_ros.cli.main import main

    code = main(["robustness", "--config", "A", "--beta0", "0.05", "--policy", "bo,wo",
                 "--perturb", "push", "--directions", "left", "--phases", "2",
                 "--strides", "20", "--workers", "1", "--json"])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["schema"] == "bslip_robustness/1"
    rows = doc["push"]
    assert {(r["policy"], r["direction"], r["phase"]) for r in rows} == {
        (p, "left", f) for p in ("bo", "wo") for f in (0.0, 0.5)}
    assert all(r["dv_max"] > 0.02 for r in rows if r["policy"] == "bo")
    assert all(r["dv_max"] < 0.005 for r in rows if r["policy"] == "wo")


def test_cli_robustness_bad_policy(capsys):
    from bslip_ros.cli.main import main

    assert main(["robustness", "--policy", "nope", "--json"]) == 2
    assert "--policy" in capsys.readouterr().err


def test_touchdowns_are_counted_on_both_session_paths(gait):
    """The compiled half stride (no disturbance) and the phase loop (a push pending) count
    the touchdowns the ground profile is indexed by."""
    for schedule in (None, Schedule(pushes=(Push((0, 0, 0), t=10.0),))):
        session, _ = _walk(gait.params, gait.xc, schedule, 2)
        assert session.walker.touchdowns == 4


def test_env_takes_disturbances_in_reset_and_between_steps(gait):
    from bslip_ros.envs.walker_env import WalkerEnv

    env = WalkerEnv(gait.params)
    obs, info = env.reset(options={"pushes": [{"dv": [0, 0.05, 0], "frame": "world",
                                               "t": 0.2}],
                                   "ground": {"steps": [[-0.004, 1]]}})
    assert info["disturbances"] == []
    seen = []
    for _ in range(4):
        obs, _r, terminated, _tr, info = env.step(env.bo_action(info["leg"]))
        assert not terminated
        seen += info["disturbances"]
        if len(seen) == 2:
            env.push([0.02, 0, 0], "heading", delay=0.1)
    kinds = [d["kind"] for d in seen]
    assert kinds == ["push", "ground_step", "push"], seen
    assert seen[0]["t"] == pytest.approx(0.2) and seen[0]["dv"] == [0.0, 0.05, 0.0]
    assert seen[1]["step"] == 1 and seen[1]["dh"] == pytest.approx(-0.004)
    # the same disturbances through the plain session give the same walk
    _s, records = _walk(gait.params, gait.xc, Schedule(
        pushes=(Push((0, 0.05, 0), Frame.WORLD, t=0.2),
                Push.along("forward", 0.02, t=seen[2]["t"])),
        ground=GroundProfile(steps=(GroundStep(-0.004, 1),))), 2)
    assert np.allclose(_sections(records)[-1].y, env.session.y, atol=1e-9)
    with pytest.raises(ValueError, match="reset option 'ground'"):
        env.reset(options={"ground": {"stairs": [1]}})
    with pytest.raises(ValueError, match="reset option 'pushes'"):
        env.reset(options={"pushes": [{"dv": [0, 1, 0]}]})


def test_vector_env_refuses_disturbances(gait):
    from bslip_ros.envs.vector_env import WalkerVectorEnv

    venv = WalkerVectorEnv(2, params=gait.params)
    with pytest.raises(ValueError, match="use WalkerEnv"):
        venv.reset(options={"pushes": [{"dv": [0, 1, 0], "t": 0.1}]})


def test_schedule_json_round_trip_and_refusals():
    from bslip_ros.model.disturbance import schedule_as_dict, schedule_from_dict

    schedule = Schedule(pushes=(Push((0.1, 0, 0), t=0.5),
                                Push.along("right", 0.2, leg=2, phase=0.25, stride=3)),
                        ground=GroundProfile(steps=(GroundStep(-0.01, 4),), heights=(0.0, 0.002)))
    text = json.dumps(schedule_as_dict(schedule))
    assert schedule_from_dict(json.loads(text)) == schedule
    for bad, name in (({"pushes": [{"dv": [0, 1]}]}, "dv"), ({"pushes": [{"t": 1}]}, "dv"),
                      ({"ground": {"stairs": 1}}, "ground"), ({"schema": "x/2"}, "schema"),
                      ({"ground": {"steps": [[0.01, -2]]}}, "from_step")):
        with pytest.raises(DisturbanceError) as err:
            schedule_from_dict(bad)
        assert err.value.parameter == name, bad


def test_ground_step_added_while_walking(gait):
    """A step added at run time lands the next touchdown on it: the same walk as the
    schedule's step from that touchdown on."""
    session = WalkSession(Walker.from_xc(gait.params, gait.xc), policy=BO(), max_strides=3)
    session.run(1)
    assert session.add_ground_step(-0.006) == 2
    records = session.run(2)
    steps = [r for r in records if isinstance(r, DisturbanceRecord)]
    assert [(s.step, s.dh) for s in steps] == [(2, pytest.approx(-0.006))]
    _s, planned = _walk(gait.params, gait.xc,
                        Schedule(ground=GroundProfile(steps=(GroundStep(-0.006, 2),))), 3)
    assert np.allclose(_sections(planned)[-1].y, session.y, atol=1e-9)
