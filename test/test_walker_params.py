"""The shared walker parameters: config values -> the core's WalkerParams, and validation."""

from __future__ import annotations

import math

import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from bslip_ros.model import BO, WO, reference_walker
from bslip_ros.nodes.parameters import NodeParameterError, declare_node_parameters
from bslip_ros.nodes.walker_params import walker_from_parameters
from bslip_ros.parameters import Param
from bslip_ros.parameters.walker import check_walker_values, policy_from_values, walker_from_values


def test_defaults_are_the_reference_walker():
    assert walker_from_values({}) == reference_walker("A", 0.05)


def test_differences_in_degrees_and_per_leg_overrides():
    values = {"config": "B", "beta0": 0.1, "dk": 400.0, "dalpha_deg": 0.3, "dbeta_deg": -1.0,
              "dl0": 0.002, "energy": 820.0}
    expected = reference_walker("B", 0.1, dk=400.0, dalpha=math.radians(0.3),
                                dbeta=math.radians(-1.0), dl0=0.002, energy=820.0)
    assert walker_from_values(values) == expected
    # NaN = derived; a finite override replaces just that leg value (degrees -> radians)
    over = walker_from_values({**values, "k2": 15000.0, "alpha1_deg": 70.0,
                               "beta2_deg": math.nan})
    assert over == expected.replace(k2=15000.0, alpha1=math.radians(70.0))


def test_policy_values():
    assert isinstance(policy_from_values({"policy": "bo"}), BO)
    wo = policy_from_values({"policy": "wo", "psi0_deg": 90.0})
    assert isinstance(wo, WO) and wo.psi0 == pytest.approx(math.pi / 2)


@pytest.mark.parametrize(("values", "name"), [
    ({"k1": -5.0}, "k1"), ({"alpha2_deg": 90.0}, "alpha2"), ({"energy": 500.0}, "energy"),
    ({"dl0": 2.5}, "l02"), ({"config": "D"}, "config"),
])
def test_invalid_walkers_name_the_parameter(values, name):
    reason = check_walker_values(values)
    assert reason is not None and name in reason and "must be" in reason


@pytest.mark.parametrize(("spec", "value"), [
    (Param("x", 1.0, "", low=0.0, high=2.0), 3.0),
    (Param("x", 1.0, "", low=0.0, high=2.0), math.nan),
    (Param("x", 1.0, "", low=0.0, high=2.0), "abc"),
    (Param("x", 1.0, "", low=0.0, high=2.0), True),
    (Param("n", 1, "", low=0, high=9), 1.5),
    (Param("s", "a", "", choices=("a", "b")), "c"),
    (Param("v", (1.0, 2.0), "", length=2), [1.0]),
])
def test_param_spec_refuses_with_the_range(spec, value):
    with pytest.raises(NodeParameterError) as info:
        spec.coerce(value)
    assert info.value.parameter == spec.name
    assert str(info.value).startswith(f"{spec.name} = ") and "must be" in str(info.value)


def test_on_a_node_overrides_are_declared_and_bad_updates_refused():
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("walker_params_test", context=context, parameter_overrides=[
            Parameter("dk", value=400), Parameter("alpha1_deg", value=70.0)])
        declare_node_parameters(node, "bslip_controller")
        params = walker_from_parameters(node)
        assert params == reference_walker("A", 0.05, dk=400.0).replace(
            alpha1=math.radians(70.0))
        for name, value in [("dk", 1.0e6), ("dk", "abc"), ("k1", -1.0), ("policy", "xx"),
                            ("energy", 10.0)]:
            result = node.set_parameters([Parameter(name, value=value)])[0]
            assert not result.successful and name in result.reason, result.reason
        assert node.set_parameters([Parameter("dk", value=100)])[0].successful
        assert node.get_parameter("dk").value == 100.0
        node.destroy_node()

        bad = rclpy.create_node("walker_params_bad", context=context,
                                parameter_overrides=[Parameter("energy", value=100.0)])
        with pytest.raises(NodeParameterError, match="energy = 100 J is too low to walk"):
            declare_node_parameters(bad, "bslip_controller")
        bad.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
