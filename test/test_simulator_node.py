"""The simulator node (and the controller with it) as real processes over DDS.

Each test starts ``bslip-simulator`` (and ``bslip-controller``) in separate processes on this
session's ROS_DOMAIN_ID and checks what a test node receives on the standard topics against
physics (energy conservation, push-only legs, event order) and the core's periodic solution
(``find_periodic``, the same numbers as ``bslip solve``), over the placement contract
(``leg{N}/swing`` -> ``leg{N}/placement``). The walk's logic itself (refusals, fallbacks,
strides) is tested without DDS in test_session.py. Free-running tests use
``real_time_factor: 0`` (sim time) so they are fast.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
from rclpy.parameter import Parameter
from ros_helpers import node_output, published_per_topic, stop
from rosgraph_msgs.msg import Clock as ClockMsg
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker
from walker_probe import (
    CTRL,
    SIM,
    ProbeController,
    WalkerProbe,
    call,
    describe_parameters,
    get_parameters,
    node_args,
    ns,
    set_parameters,
    xyz,
    yaw,
)

from bslip_ros.exit_codes import EXIT_WALK_FAILED
from bslip_ros.model import BO, find_periodic, reference_walker

pytestmark = pytest.mark.ros

M, G = 80.0, 9.81
DT_NS = 2_000_000  # publish_rate 500 Hz
FREE = dict(real_time_factor=0.0, publish_clock=False, free_run_batch=50)


def _sim(config: str, **params: object) -> list[str]:
    return node_args("bslip-simulator", SIM, config, **params)


def _ctrl(config: str, **params: object) -> list[str]:
    return node_args("bslip-controller", CTRL, config, **params)


def _wait_exit(proc, probe: WalkerProbe, timeout: float) -> None:
    """Wait for the simulator to exit (0), then until the probe has taken all it published."""
    probe.spin_until(lambda: proc.poll() is not None, timeout)
    assert proc.poll() == 0, node_output(proc)
    probe.receive_all(published_per_topic(proc), timeout)


def test_free_run_events_forces_energy_and_bo_stays_periodic(launch, ros_node):
    """BO in-process, 4 strides: event order, push-only legs, energy, sampling grid."""
    probe = WalkerProbe(ros_node)
    strides = 4
    proc = launch(_sim("walker.yaml", leg_placement="bo", max_strides=strides,
                       shutdown_on_done=True, wait_for_subscribers=1, **FREE), "sim")
    _wait_exit(proc, probe, 60.0)
    params = reference_walker("A", 0.05)

    # events alternate TD2, TO1, TD1, TO2, stride after stride
    events = probe.event_sequence()
    kinds = [(kind, leg) for _s, kind, leg, _p in events]
    pattern = [("touchdown", 2), ("takeoff", 1), ("touchdown", 1), ("takeoff", 2)]
    assert kinds == pattern * strides
    assert len(probe.strides) == strides + 1  # the start section and every stride
    # a swing request per takeoff (and leg 2's at the start), stamped at that instant
    takeoffs = {leg: [s for s, kind, lg, _p in events if kind == "takeoff" and lg == leg]
                for leg in (1, 2)}
    requests = {leg: [ns(o.header.stamp) for o in probe.swing[leg]] for leg in (1, 2)}
    assert requests[1] == takeoffs[1]
    assert requests[2] == [0] + takeoffs[2][:-1]  # (none after the last stride: done)
    assert len(requests[1]) + len(requests[2]) == 2 * strides
    # the holds are logged once when they start and once when they end
    err = proc.stderr_path.read_text()
    assert err.count("waiting: ") == 1, err  # (odom has 0 of 1 subscribers / settling)
    assert err.count("subscribers matched after") == 1, err

    # odom: stamps start at 0, grid of 1/publish_rate plus the event instants, nothing lost
    stamps = [ns(o.header.stamp) for o in probe.odom]
    for topic, kept in probe.received.items():  # no stamp is ever published twice
        got = [ns(msg.header.stamp) for msg in kept if hasattr(msg, "header")]
        if topic not in ("/diagnostics", "/markers"):
            assert len(got) == len(set(got)), topic
    event_stamps = {s for s, *_ in events}
    assert stamps[0] == 0 and stamps == sorted(set(stamps))
    grid = [s for s in stamps if s % DT_NS == 0]
    assert set(stamps) - set(grid) <= event_stamps
    assert event_stamps <= set(stamps)  # the exact event states are published
    assert np.all(np.diff(grid) == DT_NS)
    assert len(grid) == stamps[-1] // DT_NS + 1

    # legs: zero force in swing; in stance along the leg, pushing (foot -> CoM)
    wrench = {leg: {ns(w.header.stamp): xyz(w.wrench.force) for w in probe.wrench[leg]}
              for leg in (1, 2)}
    # leg 1 stands at the start (foot known from its first touchdown on), leg 2 swings
    foot: dict[int, object] = {1: None, 2: "swing"}
    states = probe.odom_by_stamp()
    pending = list(events)
    energies, checked = [], 0
    for s in stamps:
        y = states[s]
        while pending and pending[0][0] < s:
            _s, kind, leg, p = pending.pop(0)
            foot[leg] = p if kind == "touchdown" else "swing"
        e = 0.5 * M * float(y[3:] @ y[3:]) + M * G * y[2]
        for leg in (1, 2):
            f = wrench[leg][s]
            e += float(f @ f) / (2.0 * params.k[leg - 1])  # spring energy F^2 / (2 k)
            if isinstance(foot[leg], str):
                assert np.all(f == 0.0), f"leg {leg} pushes in swing at {s} ns"
            elif foot[leg] is not None and np.linalg.norm(f) > 1e-6:
                d = y[:3] - foot[leg]
                cos = float(f @ d) / (np.linalg.norm(f) * np.linalg.norm(d))
                assert cos > 1.0 - 1e-12, f"leg {leg} force not along the leg, pushing"
                checked += 1
        energies.append(e)
    assert checked > len(stamps) // 2
    rel = np.abs(np.array(energies) - params.energy) / params.energy
    assert rel.max() < 1e-6, f"energy drift {rel.max():.2e}"

    # com_pose: same position, yaw = heading of the horizontal velocity
    poses = {ns(p.header.stamp): p for p in probe.com_pose}
    assert set(poses) == set(stamps)
    for s in stamps[::50]:
        y, pose = states[s], poses[s]
        assert np.array_equal(xyz(pose.pose.position), y[:3])
        assert yaw(pose.pose.orientation) == pytest.approx(math.atan2(y[4], y[3]), abs=1e-12)
    # markers in `world`: the CoM sphere sits on the CoM of that instant
    assert len(probe.markers) >= 10
    for array in probe.markers[::5]:
        sphere = next(mk for mk in array.markers if mk.type == Marker.SPHERE)
        assert sphere.header.frame_id == "world"
        assert np.array_equal(xyz(sphere.pose.position), states[ns(sphere.header.stamp)][:3])

    # BO keeps the straight gait on its periodic solution: heading constant, x_c fixed
    solution = find_periodic(params)
    xcs = probe.section_xcs()
    assert len(xcs) == strides
    assert max(np.abs(xc - solution.xc).max() for xc in xcs) < 1e-8
    yaws = [yaw(p.pose.orientation) for p in probe.strides]
    assert max(yaws) - min(yaws) < 1e-9


def _radius_from_strides(poses) -> float:
    """1 / mean curvature from stride poses (docs/model.md: kappa = 2 sin(gamma/2) / d)."""
    kappas = []
    for a, b in zip(poses[:-1], poses[1:], strict=True):
        gamma = math.remainder(yaw(b.pose.orientation) - yaw(a.pose.orientation), 2 * math.pi)
        d = float(np.linalg.norm((xyz(b.pose.position) - xyz(a.pose.position))[:2]))
        kappas.append(2.0 * math.sin(0.5 * gamma) / d)
    kappa = float(np.mean(kappas))
    return math.inf if kappa == 0.0 else 1.0 / kappa


def _bslip_solve(*args: str) -> dict:
    out = subprocess.run([str(Path(sys.executable).parent / "bslip"), "solve", *args, "--json"],
                         capture_output=True, text=True, timeout=60, check=True).stdout
    return json.loads(out)


@pytest.mark.parametrize(
    ("config", "solve_args"),
    [("circle.yaml", ("--dbeta", "2")), ("walker.yaml", ())],
    ids=["asymmetric-circle", "symmetric-straight"],
)
def test_lockstep_with_controller_reproduces_the_stride_map(launch, ros_node, config,
                                                            solve_args):
    """Issue 11: simulator + our controller over leg{N}/swing -> leg{N}/placement in
    lockstep = ``bslip solve`` (x_c to 1e-8 after 5 strides), 2 requests per stride."""
    probe = WalkerProbe(ros_node)
    strides = 6
    ctrl = launch(_ctrl(config), "controller")
    solution = _bslip_solve("--config", "A", "--beta0", "0.05", *solve_args)  # meanwhile
    assert probe.sees_a_controller(), node_output(ctrl)  # (to count its answers)
    sim = launch(_sim(config, max_strides=strides, shutdown_on_done=True,
                      wait_for_subscribers=1, command_timeout=5.0, **FREE), "sim")
    _wait_exit(sim, probe, 90.0)
    assert ctrl.poll() is None, node_output(ctrl)
    xc_solve = np.array([solution["x_c"][k] for k in ("z", "zdot", "v", "l1", "zeta")])

    xcs = probe.section_xcs()
    assert len(xcs) == strides
    assert np.abs(xcs[4] - xc_solve).max() < 1e-8  # after 5 strides
    assert max(np.abs(xc - xc_solve).max() for xc in xcs) < 1e-8
    radius = _radius_from_strides(probe.strides)
    if solution["radius"] is None:  # straight
        yaws = [yaw(p.pose.orientation) for p in probe.strides]
        assert max(yaws) - min(yaws) < 1e-9  # walks straight
        assert abs(1.0 / radius) < 1e-9
    else:
        assert 2.0 < abs(solution["radius"]) < 50.0  # a visible circle
        assert radius == pytest.approx(solution["radius"], rel=1e-6)
    # 2 requests per stride, each answered once with its own stamp, in the heading frame (BO)
    requests = sorted(ns(o.header.stamp) for leg in (1, 2) for o in probe.swing[leg])
    assert len(requests) == 2 * strides
    probe.spin_until(lambda: sum(map(len, probe.placement.values())) >= 2 * strides, 10.0)
    answers = [a for leg in (1, 2) for a in probe.placement[leg]]
    assert sorted(ns(a.header.stamp) for a in answers) == requests
    assert {a.header.frame_id for a in answers} == {"heading"}
    assert stop(ctrl, signal.SIGINT) == 0, node_output(ctrl)


def _bo_answer(params, offset_ns: int = 0, bad: set[int] = frozenset()):
    """A test controller's answer: the kernel's BO placement for the request (stamped
    ``offset_ns`` later), or pointing up for the ``bad`` request numbers (0, 1, ...)."""
    count = [0]

    def answer(leg: int, msg):
        k, count[0] = count[0], count[0] + 1
        stamp = ns(msg.header.stamp) + offset_ns
        if k in bad:
            return (0.3, 0.0, math.sqrt(1.0 - 0.09)), "world", stamp
        y = np.concatenate([xyz(msg.pose.pose.position), xyz(msg.twist.twist.linear)])
        placement = BO()(leg, stamp * 1e-9, y, params)
        return placement.direction, str(placement.frame), stamp

    return answer


def test_an_impossible_placement_is_refused_with_its_reason_while_the_walk_goes_on(
        launch, ros_node):
    probe = WalkerProbe(ros_node)
    params = reference_walker("A", 0.05)
    controller = ProbeController(ros_node, _bo_answer(params, bad={2, 5}))
    strides = 4
    sim = launch(_sim("walker.yaml", max_strides=strides, shutdown_on_done=True,
                      wait_for_subscribers=1, **FREE), "sim")
    _wait_exit(sim, probe, 60.0)
    assert sum(map(len, controller.requests.values())) == 2 * strides
    refused = [s for s in probe.diagnostic_statuses()
               if s.level == s.WARN and "refused" in s.message]
    assert len(refused) == 2, [s.message for s in probe.diagnostic_statuses()]
    assert all("does not point down" in s.message and "used the previous one" in s.message
               for s in refused), refused[0].message
    assert sim.stderr_path.read_text().count("does not point down") == 2
    # the previous valid placement (BO's, in the heading frame) replaced it: still periodic
    solution = find_periodic(params)
    xcs = probe.section_xcs()
    assert len(xcs) == strides
    assert max(np.abs(xc - solution.xc).max() for xc in xcs) < 1e-8


def test_a_placement_with_the_wrong_stamp_is_diagnosed_precisely(launch, ros_node):
    """Issue 11: a controller stamping with now() made the simulator hold with only "no
    command for leg 2 within 1 s". Now the hold says what arrives and what was asked, on the
    console every command_timeout while it lasts (issue 19: no silent wait), and never
    re-publishes a stamp."""
    probe = WalkerProbe(ros_node)
    ProbeController(ros_node, _bo_answer(reference_walker("A", 0.05), 12_301_000_000))
    sim = launch(_sim("walker.yaml", wait_for_subscribers=1, command_timeout=1.0, **FREE),
                 "sim")
    text = "placements for leg 2 arrive stamped 12.301 s, the request was 0.000 s"

    def diagnosed() -> bool:
        return any(s.level == s.ERROR and text in s.message
                   for s in probe.diagnostic_statuses())

    assert probe.spin_until(diagnosed, 30.0), [s.message for s in probe.diagnostic_statuses()]
    probe.drain(3.0)  # several command_timeouts
    err = sim.stderr_path.read_text()
    holds = [x for x in err.splitlines() if "holding: no placement for the leg-2 swing request "
             "stamped 0.000 s" in x]
    assert len(holds) >= 2 and all(text in x for x in holds), err  # while it lasts
    assert len(probe.swing[2]) == 1 and not probe.swing[1]  # the request, once
    stamps = [ns(o.header.stamp) for o in probe.odom]
    assert stamps == [0]  # the start sample, then holding: nothing re-published
    assert sim.poll() is None
    assert stop(sim) == 0, node_output(sim)


def test_a_failed_walk_under_shutdown_on_done_exits_with_the_walk_failed_status(launch):
    sim = launch(_sim("wo.yaml", leg_placement="wo", shutdown_on_done=True, **FREE), "sim")
    sim.wait(timeout=120)
    err = sim.stderr_path.read_text()
    assert sim.returncode == EXIT_WALK_FAILED, node_output(sim)
    assert "walk failed: " in err and " at t = " in err and "Traceback" not in err, err


def test_wo_drifts_away_and_the_fall_is_reported(launch, ros_node):
    """WO on the straight gait carried over from BO (config/wo.yaml): x_c leaves the
    periodic solution (BO keeps it, see the first test) until the walker fails; the failure
    is reported with reason and model time, and the node stays up. (100 Hz, not the file's
    500: the ~15 strides to the fall are 5x fewer samples for the probe to take; x_c is read
    at the stride sections, which are published at their exact instants at any rate.)"""
    probe = WalkerProbe(ros_node)
    sim = launch(_sim("wo.yaml", leg_placement="wo", wait_for_subscribers=1, publish_rate=100.0,
                      **FREE), "sim")

    def failed() -> bool:
        return any(s.level == s.ERROR and "walker failed" in s.message
                   for s in probe.diagnostic_statuses())

    assert probe.spin_until(failed, 90.0), node_output(sim)
    probe.drain_until_quiet()
    solution = find_periodic(reference_walker("A", 0.05))
    dev = [float(np.abs(xc - solution.xc).max()) for xc in probe.section_xcs()]
    yaws = np.array([yaw(p.pose.orientation) for p in probe.strides])
    drift = np.abs(yaws - yaws[0])
    assert dev[0] < 1e-9 and drift[1] < 1e-9  # the transfer starts on the BO gait ...
    assert dev[-1] > 1e4 * dev[0] and drift.max() > 1e-3, (dev, drift)  # ... WO drifts off
    status = next(s for s in probe.diagnostic_statuses() if "walker failed" in s.message)
    values = {kv.key: kv.value for kv in status.values}
    assert values["state"] == "failed"
    assert "at t = " in status.message and float(values["model_time"]) > 1.0
    probe.drain_until_quiet()
    t_fail = int(round(float(values["model_time"]) * 1e9))
    # (model_time is printed to 1 us)
    assert max(ns(o.header.stamp) for o in probe.odom) <= t_fail + 1000  # stepping stopped ...
    assert all(np.all(np.isfinite(xyz(o.pose.pose.position))) for o in probe.odom)
    assert sim.poll() is None, node_output(sim)  # ... the node lives on
    assert get_parameters(ros_node, SIM, "leg_placement")[0].string_value == "wo"
    # ~/reset: back to the start state (model time goes on), walking again
    response = call(ros_node, Trigger, f"/{SIM}/reset", Trigger.Request())
    assert response.success, response.message
    n = len(probe.odom)
    assert probe.spin_until(lambda: len(probe.odom) > n + 100, 20.0), node_output(sim)
    assert ns(probe.odom[n].header.stamp) >= t_fail - 1000
    assert stop(sim) == 0
    assert "walker failed: " in sim.stderr_path.read_text()  # and the log says it


def test_real_time_rate_and_bad_parameter_updates(launch, ros_node):
    probe = WalkerProbe(ros_node, topics=("odom",))  # odom alone: the probe keeps up
    sim = launch(_sim("walker.yaml", leg_placement="bo", real_time_factor=1.0,
                      publish_rate=500.0, time_offset=100.0), "sim")
    assert probe.spin_until(lambda: len(probe.odom) > 50, 30.0), node_output(sim)

    # odom at the configured rate: 500 per model second, and model time paced by the wall
    # clock: never ahead of it, and with it whenever the machine leaves the simulator the
    # CPU it needs (~0.5 core at 500 Hz); on a machine too busy for that it re-anchors
    # instead of bursting (simulator.MAX_LAG), so model time then advances slower. A loaded
    # test process takes messages late and in bursts, so the pacing is measured on the
    # least-delayed arrivals (min of arrival - stamp) at both ends of a window of >= 2 s of
    # model time; the idle CPU of the machine over the window says which case this is.
    n0 = len(probe.odom)
    idle0, t0 = psutil.cpu_times().idle, time.monotonic()
    probe.spin_until(lambda: len(probe.odom) > n0 and ns(probe.odom[-1].header.stamp)
                     - ns(probe.odom[n0].header.stamp) > 2_500_000_000, 120.0)
    idle_cores = (psutil.cpu_times().idle - idle0) / (time.monotonic() - t0)
    got, arrival = probe.odom[n0:], np.array(probe.odom_arrival[n0:])
    stamp = np.array([ns(o.header.stamp) for o in got]) * 1e-9
    lag = arrival - stamp
    head, tail = stamp < stamp[0] + 1.0, stamp > stamp[-1] - 1.0
    model = stamp[-1] - stamp[0]
    wall = model + lag[tail].min() - lag[head].min()
    assert model > 2.0, (model, wall)  # it walks on, however busy the machine
    assert model / wall < 1.1, (model, wall)  # never ahead of the wall clock
    if idle_cores > 0.5:  # the simulator could have had the CPU: then it kept pace
        assert model / wall == pytest.approx(1.0, abs=0.1), (model, wall, idle_cores)
    grid = [ns(o.header.stamp) for o in got if ns(o.header.stamp) % DT_NS == 0]
    assert len(grid) == pytest.approx(500.0 * model, abs=2)
    assert np.all(np.diff(grid) == DT_NS)
    # /clock (model time) drives a node with use_sim_time (rclpy's best-effort subscriber):
    # once it is live, the node's clock advances with the model time of the odom received
    ros_node.node.set_parameters([Parameter("use_sim_time", value=True)])
    clock = ros_node.node.get_clock()
    assert probe.spin_until(lambda: clock.now().nanoseconds > 0, 10.0), "no /clock in 10 s"
    live, n = ns(probe.odom[-1].header.stamp), len(probe.odom)

    def clock_at_odom() -> bool:
        """An odom 0.5 s of model time on, and the clock not behind it. (Not "within 0.1 s
        of it" both ways: on a busy machine the probe takes the 500 Hz odom seconds late,
        while /clock, best effort and depth 1, is always the latest.)"""
        if len(probe.odom) == n:
            return False
        stamp = ns(probe.odom[-1].header.stamp)
        return stamp > live + 500_000_000 and clock.now().nanoseconds > stamp - 100_000_000

    assert probe.spin_until(clock_at_odom, 60.0), \
        (live, clock.now().nanoseconds, ns(probe.odom[-1].header.stamp))

    # every parameter is described, with its range
    names = ("dk", "publish_rate", "max_strides", "leg_placement", "k1")
    described = describe_parameters(ros_node, SIM, *names)
    for name, d in zip(names, described, strict=True):
        assert d.name == name and d.description and d.additional_constraints, d
    assert (described[0].floating_point_range[0].from_value,
            described[0].floating_point_range[0].to_value) == (-40000.0, 40000.0)
    assert described[2].integer_range[0].from_value == 0
    assert "bo, wo, external" in described[3].additional_constraints

    # bad updates are refused with a reason naming the parameter; the node keeps its values
    bad = {
        "dk": 1.0e6, "k1": -5.0, "config": "D", "dbeta_deg": "abc", "energy": 100.0,
        "alpha1_deg": 95.0, "beta0": math.nan, "publish_rate": 0.0,
        "leg_placement": "xyz", "max_strides": -1, "start_xc": [1.0, 2.0],
        "real_time_factor": math.inf,
    }
    for name, value in bad.items():
        (result,) = set_parameters(ros_node, SIM, **{name: value})
        assert not result.successful, f"{name} = {value!r} was accepted"
        assert name in result.reason, result.reason
    values = get_parameters(ros_node, SIM, "dk", "k1", "config", "energy", "publish_rate",
                            "leg_placement")
    assert values[0].double_value == 0.0 and math.isnan(values[1].double_value)
    assert values[2].string_value == "A" and values[3].double_value == 816.0
    assert values[4].double_value == 500.0 and values[5].string_value == "bo"
    # ... and keeps walking; a valid update is taken (publish_rate from the next phase on)
    for name, value in {"publish_rate": 250.0, "dk": 200, "leg_placement": "wo"}.items():
        (result,) = set_parameters(ros_node, SIM, **{name: value})
        assert result.successful, (name, result.reason)
    assert get_parameters(ros_node, SIM, "dk")[0].double_value == 200.0  # int -> double
    (result,) = set_parameters(ros_node, SIM, leg_placement="bo")
    assert result.successful, result.reason
    # stamps only move forward (issue 14): a lower time_offset is refused with its reason ...
    (result,) = set_parameters(ros_node, SIM, time_offset=50.0)
    assert not result.successful and "backwards" in result.reason, result.reason
    assert "time_offset" in result.reason
    n = len(probe.odom)
    assert probe.spin_until(lambda: len(probe.odom) > n + 50, 60.0), node_output(sim)
    # ... and a larger one is taken at once: the stamps jump forward and go on (the waits
    # bound a probe that is seconds behind on a busy machine, they time nothing)
    (result,) = set_parameters(ros_node, SIM, time_offset=300.0)
    assert result.successful, result.reason
    assert probe.spin_until(lambda: ns(probe.odom[-1].header.stamp) > 300_000_000_000, 120.0)
    stamps = [ns(o.header.stamp) for o in probe.odom]
    assert stamps == sorted(set(stamps))

    def at_250_hz() -> bool:  # (a loaded probe may still be taking older messages)
        late = [ns(o.header.stamp) for o in probe.odom[-3:]]
        return len(late) == 3 and bool(np.all(np.diff(late) == 2 * DT_NS))

    assert probe.spin_until(at_250_hz, 120.0), node_output(sim)
    assert sim.poll() is None
    assert stop(sim, signal.SIGTERM) == 0, node_output(sim)
    err = sim.stderr_path.read_text()
    assert "Traceback" not in err and "FATAL" not in err, err


def test_without_lockstep_the_latest_placement_is_used(launch, ros_node):
    """Real time, no lockstep: each request takes the latest placement of its leg (the
    first ones are waited for). BO's heading-frame placement is the same at every step, so
    even the previous step's answer gives the stride map exactly."""
    probe = WalkerProbe(ros_node)
    # the walk starts only when every topic has its subscriber (/clock: this one), so no
    # message can go out before the probe matched it, however slow discovery is on a busy
    # machine (with odom alone, CI once started before the probe matched the other topics:
    # "probe still behind" for ever)
    ros_node.node.create_subscription(ClockMsg, "/clock", lambda _m: None, 10)
    from bslip_ros import interfaces as io
    from bslip_ros.nodes.simulator_publish import MESSAGE_CLASSES

    for topic, kind in io.SIMULATOR_TOPICS.items():  # those the probe does not read
        if ros_node.node.resolve_topic_name(topic) not in probe.received:
            ros_node.node.create_subscription(MESSAGE_CLASSES[kind], topic, lambda _m: None, 10)
    sim = launch(_sim("walker.yaml", lockstep=False, real_time_factor=1.0, max_strides=3,
                      shutdown_on_done=True, wait_for_subscribers=1, wait_for_all_topics=True,
                      command_timeout=5.0), "sim")
    ctrl = launch(_ctrl("walker.yaml"), "controller")
    _wait_exit(sim, probe, 120.0)
    solution = find_periodic(reference_walker("A", 0.05))
    xcs = probe.section_xcs()
    assert len(xcs) == 3, node_output(sim)
    assert max(np.abs(xc - solution.xc).max() for xc in xcs) < 1e-8
    assert stop(ctrl) == 0


def test_controller_death_in_lockstep_holds_and_recovers(launch, ros_node):
    probe = WalkerProbe(ros_node)
    timeout = 0.5
    sim = launch(_sim("walker.yaml", command_timeout=timeout, wait_for_subscribers=1, **FREE),
                 "sim")
    ctrl = launch(_ctrl("walker.yaml"), "controller")
    assert probe.spin_until(lambda: len(probe.strides) >= 3, 60.0), node_output(sim)
    assert stop(ctrl, signal.SIGKILL) == -signal.SIGKILL
    killed = time.monotonic()
    logged_before = len(sim.stderr_path.read_text())  # (a start-up hold may be logged too)

    def holding() -> bool:
        return any(s.level == s.ERROR and "no placement for the leg-" in s.message
                   and "the request was" in s.message for s in probe.diagnostic_statuses())

    assert probe.spin_until(holding, 10.0), node_output(sim)
    reported_after = time.monotonic() - killed
    assert reported_after < timeout + 2.0
    # take what was queued before the hold (the latest stamp stops growing) ...
    held, end = -1, time.monotonic() + 20.0
    while time.monotonic() < end:
        probe.drain(1.0)
        latest = max(ns(o.header.stamp) for o in probe.odom)
        if latest == held:
            break
        held = latest
    n_strides = len(probe.strides)
    probe.drain(1.0)
    assert max(ns(o.header.stamp) for o in probe.odom) == held  # ... then it holds ...
    # ... at a takeoff, with its swing request open; nothing is re-published while holding
    stamps = [ns(o.header.stamp) for o in probe.odom]
    assert len(stamps) == len(set(stamps))
    last_request = max(ns(o.header.stamp) for leg in (1, 2) for o in probe.swing[leg])
    assert last_request == held
    assert sim.poll() is None, node_output(sim)
    hold_log = sim.stderr_path.read_text()[logged_before:]
    assert hold_log.count("holding: no placement for the leg-") >= 1, hold_log

    probe.diagnostics.clear()
    ctrl2 = launch(_ctrl("walker.yaml"), "controller2")
    assert probe.spin_until(lambda: len(probe.strides) >= n_strides + 3, 60.0), \
        node_output(sim) + node_output(ctrl2)
    assert any(s.level == s.OK for s in probe.diagnostic_statuses())
    assert "placement received after" in sim.stderr_path.read_text()[logged_before:]  # end
    # still the offline stride map: lockstep lost nothing while holding
    solution = find_periodic(reference_walker("A", 0.05))
    assert max(np.abs(xc - solution.xc).max() for xc in probe.section_xcs()) < 1e-8
    assert stop(sim) == 0 and stop(ctrl2) == 0


def test_bad_start_parameters_exit_2_with_one_line(launch, tmp_path):
    cases = {
        "dk": (_sim("walker.yaml", dk=1.0e6), "[-40000, 40000]"),
        "energy": (_sim("walker.yaml", energy=100.0), "too low"),
        "params-file": (["bslip-simulator", "--ros-args", "--params-file",
                         str(tmp_path / "missing.yaml")], "params"),
    }
    procs = {name: launch(argv, f"bad-{name}") for name, (argv, _) in cases.items()}
    for name, proc in procs.items():
        proc.wait(timeout=60)
        err = proc.stderr_path.read_text()
        assert proc.returncode == 2, node_output(proc)
        assert "Traceback" not in err
        assert cases[name][1] in err and (name in err or name == "params-file"), err
