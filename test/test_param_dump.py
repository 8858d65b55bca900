"""A ``ros2 param dump`` of our running nodes loads back unchanged (issue 20), over DDS.

The nodes (simulator, controller and analyzer of ``bslip-bringup``, under the namespace
``/robot1`` with config/circle.yaml) are asked for every parameter through their standard
``~/list_parameters`` and ``~/get_parameters`` services, as ``ros2 param dump`` does; the
dump is written the way ros2param writes it (one ``<fully qualified node name>:
ros__parameters:`` block per node, dotted names nested); then the nodes are started again
from that file alone and answer the same values (rclpy's own ``use_sim_time``,
``start_type_description_service`` and every ``qos_overrides`` parameter included).
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters, ListParameters
from ros_helpers import call_service, node_output

from bslip_ros.parameters.nodes import EXECUTABLES

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]
NAMESPACE = "/robot1"
NODES = EXECUTABLES["bslip-bringup"]


def _value(v):
    """The Python value of an rcl_interfaces/ParameterValue (as ros2param dumps it)."""
    return {
        ParameterType.PARAMETER_BOOL: lambda: v.bool_value,
        ParameterType.PARAMETER_INTEGER: lambda: v.integer_value,
        ParameterType.PARAMETER_DOUBLE: lambda: v.double_value,
        ParameterType.PARAMETER_STRING: lambda: v.string_value,
        ParameterType.PARAMETER_BOOL_ARRAY: lambda: list(v.bool_array_value),
        ParameterType.PARAMETER_INTEGER_ARRAY: lambda: list(v.integer_array_value),
        ParameterType.PARAMETER_DOUBLE_ARRAY: lambda: list(v.double_array_value),
        ParameterType.PARAMETER_STRING_ARRAY: lambda: list(v.string_array_value),
    }[v.type]()


def _insert(tree: dict, name: str, value) -> None:
    """ros2param's insert_dict: ``a.b.c`` -> {a: {b: {c: value}}} (split at the first dot)."""
    head, dot, rest = name.partition(".")
    if dot:
        _insert(tree.setdefault(head, {}), rest, value)
    else:
        tree[name] = value


def dump(handle, fqn: str) -> dict:
    """name -> value of every parameter of node ``fqn`` (list + get, like ros2 param dump)."""
    listed = call_service(handle, ListParameters, f"{fqn}/list_parameters",
                          ListParameters.Request(), timeout=90, idempotent=True)
    names = sorted(listed.result.names)
    got = call_service(handle, GetParameters, f"{fqn}/get_parameters",
                       GetParameters.Request(names=names), timeout=60, idempotent=True)
    return {n: _value(v) for n, v in zip(names, got.values, strict=True)}


def _same(a: dict, b: dict) -> bool:
    if a.keys() != b.keys():
        return False
    for key, x in a.items():
        y = b[key]
        xs, ys = (x, y) if isinstance(x, list) else ([x], [y])
        for u, w in zip(xs, ys, strict=True):
            if not (u == w or (isinstance(u, float) and math.isnan(u) and math.isnan(w))):
                return False
    return True


def test_param_dump_of_our_nodes_loads_back_unchanged(launch, ros_node, tmp_path):
    common = ["-r", f"__ns:={NAMESPACE}", "-p", "bslip_analyzer:record:=false",
              "-p", f"bslip_analyzer:output_dir:={tmp_path / 'bags'}",
              "-p", "bslip_simulator:real_time_factor:=0.2", "-p",
              "bslip_simulator:markers_rate:=0.0"]
    proc = launch(["bslip-bringup", "--ros-args", "--params-file",
                   str(REPO / "config" / "circle.yaml"), *common], "first")
    first = {n: dump(ros_node, f"{NAMESPACE}/{n}") for n in NODES}
    assert first["bslip_simulator"]["leg_placement"] == "external", node_output(proc)
    assert first["bslip_simulator"]["dbeta_deg"] == 2.0  # /** and /**/ blocks applied
    for params in first.values():
        assert {"use_sim_time", "start_type_description_service"} <= params.keys()
    proc.send_signal(2)
    proc.wait(timeout=60)

    tree = {}
    for node, params in first.items():
        block: dict = {}
        for name, value in params.items():
            _insert(block, name, value)
        tree[f"{NAMESPACE}/{node}"] = {"ros__parameters": block}
    path = tmp_path / "dump.yaml"
    path.write_text(yaml.dump(tree, default_flow_style=False))

    proc = launch(["bslip-bringup", "--ros-args", "-r", f"__ns:={NAMESPACE}",
                   "--params-file", str(path)], "second")
    second = {n: dump(ros_node, f"{NAMESPACE}/{n}") for n in NODES}
    for node in NODES:
        assert _same(first[node], second[node]), (node, node_output(proc))
    assert "Traceback" not in node_output(proc), node_output(proc)
