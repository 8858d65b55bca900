"""The parameter spec: declared once, and everything generated from it agrees with it.

ROS-free checks (no DDS): the committed docs/parameters.md is the generator's output; the
``--ros-args`` check refuses typos (params file: node block and ``/**``; ``-p``) naming the
closest valid name, params files that are not UTF-8 or name no node we run; the ``bslip``
walker options are the spec's (defaults, ranges); every ``--json`` output is strict JSON.
"""

from __future__ import annotations

import argparse
import io
import json
import math
from contextlib import redirect_stdout
from pathlib import Path

import pytest

from bslip_ros.cli.jsonout import dumps
from bslip_ros.cli.main import main as bslip_main
from bslip_ros.model import reference_walker
from bslip_ros.parameters import docs
from bslip_ros.parameters.cli import add_walker_options, walker_from_args
from bslip_ros.parameters.nodes import DEFAULT_TOPICS, EXECUTABLES, NODES, node_params
from bslip_ros.parameters.ros_args import RosArgsError, check_ros_args
from bslip_ros.parameters.walker import WALKER_PARAMS

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "config"
ALL = EXECUTABLES["bslip-bringup"]


def test_committed_parameter_docs_are_current():
    committed = (REPO / "docs" / "parameters.md").read_text()
    assert committed == docs.markdown(), \
        "docs/parameters.md is stale: python -m bslip_ros.parameters.docs > docs/parameters.md"
    for node in NODES:
        for p in node_params(node):
            assert f"| `{p.name}` |" in committed


def test_every_parameter_is_declared_once_with_a_description():
    for node in NODES:
        names = [p.name for p in node_params(node)]
        assert len(names) == len(set(names)), node
        for p in node_params(node):
            assert p.description and p.coerce(p.default) is not None or p.nan_ok
            if p.low is not None and p.high is not None:
                assert p.low <= p.high


def test_default_topics_are_the_recorders_walker_topics():
    from bslip_ros.bags.recorder import WALKER_TOPIC_TYPES

    assert tuple(WALKER_TOPIC_TYPES) == DEFAULT_TOPICS


@pytest.mark.parametrize("name", ["walker.yaml", "wo.yaml", "circle.yaml"])
def test_shipped_configs_pass_for_every_executable(name):
    for exe, nodes in EXECUTABLES.items():
        if exe != "bslip-heartbeat":
            check_ros_args(["x", "--ros-args", "--params-file", str(CONFIG / name)], nodes)


def _refusal(tmp_path, text: str | bytes, nodes=ALL, extra=()) -> str:
    path = tmp_path / "p.yaml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(RosArgsError) as info:
        check_ros_args(["x", "--ros-args", "--params-file", str(path), *extra], nodes)
    return str(info.value)


@pytest.mark.parametrize(("text", "nodes", "fragments"), [
    ("bslip_simulator:\n  ros__parameters:\n    max_stides: 5\n", ALL,
     ("unknown parameter 'max_stides'", "bslip_simulator block", "did you mean 'max_strides'")),
    ("/**:\n  ros__parameters:\n    dbeta_dge: 2.0\n", ALL,
     ("unknown parameter 'dbeta_dge'", "/** block", "did you mean 'dbeta_deg'")),
    ("/**:\n  ros__parameters:\n    enrgy: 820.0\n", ("bslip_controller",),
     ("'enrgy'", "did you mean 'energy'")),
    # a simulator setting in the controller's own block is a mistake too
    ("bslip_controller:\n  ros__parameters:\n    publish_rate: 5.0\n", ALL,
     ("unknown parameter 'publish_rate'", "bslip_controller block")),
    ("bslip_simulatr:\n  ros__parameters:\n    lockstep: true\n", ALL,
     ("block 'bslip_simulatr'", "did you mean 'bslip_simulator'")),
    ("bslip_analyzer:\n  ros__parameters:\n    record: true\n", ("bslip_simulator",),
     ("names no node this executable runs", "/bslip_simulator", "bslip_analyzer")),
    ("just: a mapping\n", ALL, ("no '<node name>: ros__parameters:' block",)),
    ("", ALL, ("no '<node name>: ros__parameters:' block",)),
    (b"\xff\xfe\x00/**:\n", ALL, ("not UTF-8 text", "0xff at offset 0")),
    ("/**:\n  ros__parameters:\n    config: [A\n", ALL, ("not valid YAML",)),
])
def test_params_file_refusals(tmp_path, text, nodes, fragments):
    message = _refusal(tmp_path, text, nodes)
    for fragment in fragments:
        assert fragment in message, message


def test_utf16_params_file_is_refused(tmp_path):
    text = "/**:\n  ros__parameters:\n    energy: 820.0\n".encode("utf-16")
    assert "not UTF-8 text" in _refusal(tmp_path, text)


def test_namespaced_and_nested_blocks_match(tmp_path):
    path = tmp_path / "ns.yaml"
    path.write_text("/w1:\n  bslip_simulator:\n    ros__parameters:\n      lockstep: true\n"
                    "/**/bslip_controller:\n  ros__parameters:\n    policy: wo\n")
    check_ros_args(["x", "--ros-args", "-r", "__ns:=/w1", "--params-file", str(path)], ALL)
    with pytest.raises(RosArgsError, match="names no node"):  # /w1 block, node in /
        check_ros_args(["x", "--ros-args", "--params-file", str(path)], ("bslip_simulator",))


@pytest.mark.parametrize(("arg", "nodes", "fragments"), [
    ("max_stides:=5", ALL, ("-p max_stides", "did you mean 'max_strides'")),
    ("bslip_simulator:dbeta_dge:=1.0", ALL, ("dbeta_dge", "did you mean 'dbeta_deg'")),
    ("bslip_analyzer:chunk_secs:=1.0", ALL, ("did you mean 'chunk_seconds'",)),
    ("lockstep:=true", ("bslip_controller",), ("-p lockstep: unknown parameter",)),
])
def test_unknown_command_line_parameters(arg, nodes, fragments):
    with pytest.raises(RosArgsError) as info:
        check_ros_args(["x", "--ros-args", "-p", arg], nodes)
    for fragment in fragments:
        assert fragment in str(info.value), str(info.value)


def test_valid_command_line_parameters_pass():
    check_ros_args(["x", "--ros-args", "-p", "dk:=400", "-p", "bslip_simulator:lockstep:=true",
                    "-p", "use_sim_time:=true", "-p", "other_node:whatever:=1"], ALL)


def test_cli_walker_options_are_the_spec():
    parser = argparse.ArgumentParser()
    add_walker_options(parser)
    args = parser.parse_args([])
    assert walker_from_args(args) == reference_walker("A", 0.05)
    args = parser.parse_args(["--dk", "400", "--dalpha", "0.3", "--k2", "15000"])
    assert walker_from_args(args) == reference_walker(
        "A", 0.05, dk=400.0, dalpha=math.radians(0.3)).replace(k2=15000.0)
    for p in WALKER_PARAMS[:7]:  # config + differences: the spec's defaults
        option = "--" + p.name.removesuffix("_deg")
        assert option in parser.format_help()
        assert getattr(args, option[2:]) == p.default or option[2:] in ("dk", "dalpha")


def _strict(text: str) -> object:
    def refuse(constant: str) -> None:
        raise ValueError(f"non-strict JSON constant {constant}")

    return json.loads(text, parse_constant=refuse)


def test_strict_json_helper_writes_null_for_missing_numbers():
    import numpy as np

    out = _strict(dumps({"r": math.inf, "a": [math.nan, 1.0], "n": np.float64("nan"),
                         "v": np.array([1.0, np.inf])}))
    assert out == {"schema_version": 1, "r": None, "a": [None, 1.0], "n": None,
                   "v": [1.0, None]}


@pytest.mark.parametrize("argv", [
    ["solve", "--json"],  # straight walker: radius inf -> null
    ["stability", "--json"],
    ["table1", "--case", "A(0.05)", "--quiet", "--json"],
])
def test_cli_json_is_strict(argv):
    buffer = io.StringIO()
    with redirect_stdout(buffer):
        assert bslip_main(argv) == 0
    text = buffer.getvalue()
    assert "NaN" not in text and "Infinity" not in text
    _strict(text)


def test_the_spec_and_the_help_entry_never_import_rclpy():
    import subprocess
    import sys

    code = ("import sys, bslip_ros.parameters.entry, bslip_ros.parameters.cli, "
            "bslip_ros.parameters.ros_args, "
            "bslip_ros.parameters.docs, bslip_ros.cli.jsonout; "
            "assert 'rclpy' not in sys.modules, 'rclpy imported'")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
