"""No parameter update can kill a node (issue 24): absurd values of every physical parameter are
refused in the on-set callback with the parameter and its allowed range; an update that passes
those cheap checks but has no periodic gait is accepted, gait-checked in a worker, set back
with a report (log + diagnostics), and the walker walks on as it was. Over real DDS, against
the simulator and the analyzer processes; the walker is built once per update (in process).

On the main of 2026-12-21 ``k1 = 1e300`` killed the simulator (OverflowError in the gait
solve inside the on-set callback: no answer, exit status 1).
"""

from __future__ import annotations

import math
import signal

from ros_helpers import node_output, stop
from walker_probe import SIM, WalkerProbe, get_parameters, node_args, set_parameters

from bslip_ros.parameters.nodes import SIMULATOR_PARAMS
from bslip_ros.parameters.walker import WALKER_PARAMS

ANALYZER = "bslip_analyzer"

#: every physical (numeric) parameter of the simulator, walker included
PHYSICAL = [p for p in WALKER_PARAMS + SIMULATOR_PARAMS
            if p.kind is float and p.low is not None and p.high is not None]
ABSURD = (1e300, -1e300, math.inf, -math.inf, math.nan)


def _allowed_values(p) -> tuple[float, ...]:
    return tuple(v for v in ABSURD if not (p.nan_ok and math.isnan(v)))


def _refused_everywhere(ros_node, node: str, names: set[str]) -> None:
    for p in PHYSICAL:
        if p.name not in names:
            continue
        for value in _allowed_values(p):
            (result,) = set_parameters(ros_node, node, **{p.name: value})
            assert not result.successful, f"{node}: {p.name} = {value!r} was accepted"
            assert p.name in result.reason, result.reason
            assert p.allowed() in result.reason or (  # ours, or rclpy's descriptor check
                f"Min: {float(p.low)}, Max: {float(p.high)}" in result.reason), result.reason


def test_absurd_updates_are_refused_and_gaitless_ones_set_back(launch, ros_node):
    probe = WalkerProbe(ros_node)
    # (50 Hz, no markers: little traffic, so the services answer at once on a loaded machine)
    sim = launch(node_args("bslip-simulator", SIM, "walker.yaml", leg_placement="bo",
                           real_time_factor=1.0, publish_rate=50.0, markers_rate=0.0,
                           diagnostics_period=0.2), "sim")
    # (the analyzer reads only the stride poses: its parameter services answer at once even
    # on a loaded machine)
    analyzer = launch(["bslip-analyzer", "--ros-args", "-p", "record:=false",
                       "-p", "topics:=[stride]"], "analyzer")
    assert probe.spin_until(lambda: len(probe.odom) > 5, 60.0), node_output(sim)

    # the reproduction, then every physical parameter at absurd values
    (result,) = set_parameters(ros_node, SIM, k1=1e300)
    assert not result.successful and "k1" in result.reason and "[1000, 200000]" in result.reason
    _refused_everywhere(ros_node, SIM, {p.name for p in PHYSICAL})
    (result,) = set_parameters(ros_node, SIM, start_xc=[1e300] * 5)
    assert not result.successful and "start_xc" in result.reason, result.reason
    walker_names = {p.name for p in WALKER_PARAMS}
    assert probe.spin_until(lambda: "/bslip_analyzer/set_parameters" in dict(
        ros_node.node.get_service_names_and_types()), 30.0), node_output(analyzer)
    _refused_everywhere(ros_node, ANALYZER, walker_names)

    # accepted by the cheap checks, no periodic gait: accepted, then set back and reported
    gaitless = ({"energy": 2000.0}, {"k1": 200000.0, "k2": 1000.0})
    for update in gaitless:
        results = set_parameters(ros_node, SIM, **update)
        assert all(r.successful for r in results), [r.reason for r in results]
        names = list(update)

        def set_back(names=names) -> bool:
            values = get_parameters(ros_node, SIM, *names)
            return all(math.isnan(v.double_value) if n != "energy" else v.double_value == 816.0
                       for n, v in zip(names, values, strict=True))

        assert probe.spin_until(set_back, 60.0), node_output(sim)

    def reports() -> list:
        return [s for s in probe.diagnostic_statuses()
                if "refused after its gait check" in s.message]

    def refused_count() -> str:
        statuses = probe.diagnostic_statuses()
        return {kv.key: kv.value for kv in statuses[-1].values}.get("walker_updates_refused")

    assert probe.spin_until(lambda: len(reports()) >= 3, 20.0), node_output(sim)
    assert "the walker stays as it was" in reports()[0].message
    assert "no periodic gait" in reports()[0].message
    # three refused: energy, then k1 and k1 + k2 (SetParameters applies its items one by
    # one); the set-back itself is one atomic update of the walker that walks: no check
    assert probe.spin_until(lambda: refused_count() == "3", 20.0), refused_count()
    assert len(reports()) == 3
    (result,) = set_parameters(ros_node, ANALYZER, energy=2000.0)  # its solve fails: no crash
    assert result.successful, result.reason

    # ... and the walker walks on; a valid update is applied after its check
    (result,) = set_parameters(ros_node, SIM, dk=200.0)
    assert result.successful, result.reason
    assert probe.spin_until(lambda: "walker parameters changed" in node_output(sim), 60.0)
    assert get_parameters(ros_node, SIM, "dk")[0].double_value == 200.0
    n = len(probe.odom)
    assert probe.spin_until(lambda: len(probe.odom) > n + 10, 30.0), node_output(sim)
    assert sim.poll() is None and analyzer.poll() is None
    for proc in (sim, analyzer):
        assert stop(proc, signal.SIGTERM) == 0, node_output(proc)
        err = proc.stderr_path.read_text()
        assert "Traceback" not in err and "FATAL" not in err, err


def test_the_walker_is_built_once_per_update(ros_node, monkeypatch):
    """One build in the on-set check; the post-set callback and the gait check take it."""
    from rclpy.parameter import Parameter

    import bslip_ros.nodes.parameters as node_parameters
    import bslip_ros.nodes.simulator as simulator

    node = simulator.SimulatorNode(context=ros_node.context, parameter_overrides=[
        Parameter("leg_placement", value="bo"), Parameter("real_time_factor", value=0.0)])
    builds = []
    for module in (node_parameters, simulator):
        original = module.walker_from_values
        monkeypatch.setattr(module, "walker_from_values",
                            lambda values, original=original: builds.append(1)
                            or original(values))
    try:
        (result,) = node.set_parameters([Parameter("dk", value=200.0)])
        assert result.successful, result.reason
        assert len(builds) == 1
        assert node.updates.pending  # the gait check runs outside the callback
    finally:
        node.destroy_node()
