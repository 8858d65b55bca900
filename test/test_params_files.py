"""Params files as a ROS lab writes them (issue 20): shared with other nodes, namespaced.

ROS-free (the ``--ros-args`` check runs before ``rclpy.init``): another package's node block
and an unknown ``/**`` key are left to those nodes (the latter noted once), ``qos_overrides``
keys are accepted (malformed ones refused), rclpy's own parameters of a ``ros2 param dump``
load, node blocks match under any namespace (``/**/bslip_simulator``), a bare block that
misses its node under a namespace is reported, and a near miss of one of our names is still
refused with "did you mean" (exit status 2 from the executable, before any DDS).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from bslip_ros.parameters.nodes import EXECUTABLES, NODES, ROS_BUILTIN, node_params
from bslip_ros.parameters.ros_args import (
    RosArgsError,
    check_ros_args,
    edit_distance,
    near_miss,
)

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "config"
BIN = Path(sys.executable).parent
ALL = EXECUTABLES["bslip-bringup"]

#: the four kinds of file issue 20 saw refused, as a lab writes them
SHARED_WILDCARD = """\
/**:
  ros__parameters:
    robot_name: walker_one
    use_sim_time: false
    energy: 816.0
"""
OTHER_PACKAGE = """\
/**:
  ros__parameters:
    energy: 816.0
controller_server:
  ros__parameters:
    controller_frequency: 20.0
    FollowPath:
      plugin: dwb_core::DWBLocalPlanner
/**/bslip_simulator:
  ros__parameters:
    leg_placement: external
"""
QOS_OVERRIDES = """\
/**:
  ros__parameters:
    qos_overrides:
      /parameter_events:
        publisher:
          depth: 1000
/**/bslip_simulator:
  ros__parameters:
    qos_overrides:
      /robot1/odom:
        publisher:
          reliability: best_effort
          history: keep_last
          depth: 10
      /robot1/leg1/wrench:
        publisher_fast:
          durability: volatile
"""


def param_dump(node: str, fqn: str) -> str:
    """A ``ros2 param dump`` of ``node`` with its defaults (nested like ros2param writes)."""
    import yaml

    params: dict = {}
    for p in (*node_params(node), *ROS_BUILTIN):
        value = list(p.default) if isinstance(p.default, tuple) else p.default
        params[p.name] = value
    params["qos_overrides"] = {"/parameter_events": {"publisher": {
        "depth": 1000, "durability": "volatile", "history": "keep_last",
        "reliability": "reliable"}}}
    return yaml.dump({fqn: {"ros__parameters": params}}, default_flow_style=False)


def _check(tmp_path, text: str, nodes=ALL, extra=()) -> list[str]:
    path = tmp_path / "p.yaml"
    path.write_text(text)
    return check_ros_args(["x", "--ros-args", *extra, "--params-file", str(path)], nodes)


def test_an_unknown_wildcard_key_is_noted_once_not_refused(tmp_path):
    notes = _check(tmp_path, SHARED_WILDCARD + SHARED_WILDCARD.replace("/**", "/**/*"))
    assert len(notes) == 1 and "robot_name" in notes[0] and "left to other nodes" in notes[0]


def test_another_packages_block_is_left_to_it(tmp_path):
    assert _check(tmp_path, OTHER_PACKAGE) == []
    # a file for other nodes only: loads, and says it sets nothing here
    notes = _check(tmp_path, "controller_server:\n  ros__parameters:\n    rate: 2.0\n",
                   ("bslip_simulator",))
    assert len(notes) == 1 and "sets nothing for this process" in notes[0]


def test_qos_overrides_are_accepted(tmp_path):
    assert _check(tmp_path, QOS_OVERRIDES, extra=("-r", "__ns:=/robot1")) == []
    check_ros_args(["x", "--ros-args", "-p",
                    "qos_overrides./odom.publisher.reliability:=best_effort"], ALL)


@pytest.mark.parametrize("node", sorted(NODES))
def test_a_param_dump_of_our_nodes_loads(tmp_path, node):
    for fqn in (f"/{node}", f"/robot1/{node}"):
        ns = ("-r", f"__ns:={fqn.rsplit('/', 1)[0] or '/'}")
        assert _check(tmp_path, param_dump(node, fqn), (node,), ns) == []


@pytest.mark.parametrize(("text", "fragments"), [
    ("/**:\n  ros__parameters:\n    enrgy: 816.0\n", ("'enrgy'", "did you mean 'energy'")),
    ("/**:\n  ros__parameters:\n    Energy: 816.0\n", ("did you mean 'energy'",)),
    ("/**:\n  ros__parameters:\n    dbeta_dge: 2.0\n", ("did you mean 'dbeta_deg'",)),
    ("/**/bslip_simulatr:\n  ros__parameters:\n    lockstep: true\n",
     ("did you mean 'bslip_simulator'",)),
    ("/**/bslip_simulator:\n  ros__parameters:\n    robot_name: x\n",
     ("unknown parameter 'robot_name'", "bslip_simulator block")),
    ("/**:\n  ros__parameters:\n    qos_overrides:\n      /odom:\n        publisher:\n"
     "          reliabilty: best_effort\n", ("unknown QoS policy 'reliabilty'",
                                             "did you mean 'reliability'")),
    ("/**:\n  ros__parameters:\n    qos_overrides:\n      /odom:\n        publisher:\n"
     "          reliability: fast\n", ("reliability must be one of", "best_effort")),
    ("/**:\n  ros__parameters:\n    qos_overrides:\n      /odom:\n        publsher:\n"
     "          depth: 5\n", ("'publsher'", "did you mean 'publisher'")),
    ("/**:\n  ros__parameters:\n    qos_overrides:\n      /odom:\n        publisher:\n"
     "          depth: -5\n", ("depth must be an integer >= 0",)),
])
def test_near_misses_and_bad_qos_overrides_are_refused(tmp_path, text, fragments):
    with pytest.raises(RosArgsError) as info:
        _check(tmp_path, text)
    for fragment in fragments:
        assert fragment in str(info.value), str(info.value)


def test_near_miss_is_a_typo_not_another_name():
    assert edit_distance("dbeta_dge", "dbeta_deg") == 1
    assert edit_distance("controller_server", "bslip_controller") > 2
    assert near_miss("enrgy", ["energy", "dk"]) == "energy"
    assert near_miss("k", ["k1", "k2"]) is None  # another node's short name
    assert near_miss("robot_name", ["frame_id", "rate", "bag_name"]) is None
    assert near_miss("controller_server", NODES) is None
    assert near_miss("energy", ["energy"]) is None


@pytest.mark.parametrize("name", ["walker.yaml", "wo.yaml", "circle.yaml"])
def test_shipped_node_blocks_match_under_a_namespace(tmp_path, name):
    for exe, nodes in EXECUTABLES.items():
        if exe != "bslip-heartbeat":
            args = ["x", "--ros-args", "-r", "__ns:=/robot1", "--params-file",
                    str(CONFIG / name)]
            assert check_ros_args(args, nodes) == [], exe


def test_a_bare_block_that_misses_its_node_under_a_namespace_is_reported(tmp_path):
    bare = (CONFIG / "walker.yaml").read_text().replace("/**/bslip_simulator:",
                                                        "bslip_simulator:")
    notes = _check(tmp_path, bare, ("bslip_simulator",), ("-r", "__ns:=/robot1"))
    assert len(notes) == 1, notes
    for fragment in ("'/bslip_simulator' matches no node", "/robot1/bslip_simulator",
                     "'/**/bslip_simulator:'"):
        assert fragment in notes[0], notes[0]
    # nothing else in the file for the node: refused (it would run without its settings)
    with pytest.raises(RosArgsError, match=r"names no node .*'/\*\*/bslip_simulator:'"):
        _check(tmp_path, "bslip_simulator:\n  ros__parameters:\n    lockstep: true\n",
               ("bslip_simulator",), ("-r", "__ns:=/robot1"))


def test_two_walkers_blocks_in_one_file(tmp_path):
    text = ("/robot1/bslip_simulator:\n  ros__parameters:\n    leg_placement: bo\n"
            "/robot2/bslip_simulator:\n  ros__parameters:\n    leg_placement: wo\n")
    notes = _check(tmp_path, text, ("bslip_simulator",), ("-r", "__ns:=/robot1"))
    assert len(notes) == 1 and "/robot2/bslip_simulator" in notes[0]


@pytest.mark.parametrize(("text", "status", "fragment"), [
    ("/**:\n  ros__parameters:\n    enrgy: 816.0\n", 2, "did you mean 'energy'"),
])
def test_the_executable_exits_2_on_a_near_miss(tmp_path, text, status, fragment):
    path = tmp_path / "typo.yaml"
    path.write_text(text)
    proc = subprocess.run([str(BIN / "bslip-simulator"), "--ros-args", "-r", "__ns:=/robot1",
                           "--params-file", str(path)], capture_output=True, text=True,
                          timeout=120, stdin=subprocess.DEVNULL, cwd=tmp_path)
    assert proc.returncode == status, proc.stderr
    assert fragment in proc.stderr and "Traceback" not in proc.stderr


def test_a_namespaced_walker_gets_its_own_clock_unless_clock_is_remapped():
    from bslip_ros.parameters.ros_args import with_walker_clock

    assert with_walker_clock(["x", "--ros-args", "-r", "__ns:=/robot1"])[-3:] == [
        "--ros-args", "-r", "/clock:=clock"]
    mine = ["x", "--ros-args", "-r", "/clock:=/sim/clock"]
    assert with_walker_clock(mine) == mine


def test_node_prefixed_p_rules_reach_namespaced_nodes_through_a_params_file():
    import yaml

    from bslip_ros.parameters.ros_args import namespaced_node_params

    argv = ["x", "--ros-args", "-r", "__ns:=/robot1", "-p", "bslip_simulator:publish_rate:=50.0",
            "-p", "bslip_analyzer:bag_name:=run1", "-p", "dk:=400.0", "-p", "other:k:=1"]
    args, text = namespaced_node_params(argv, ALL)
    assert args == ["x", "--ros-args", "-r", "__ns:=/robot1", "-p", "dk:=400.0",
                    "-p", "other:k:=1"]
    assert yaml.safe_load(text) == {
        "/**/bslip_simulator": {"ros__parameters": {"publish_rate": 50.0}},
        "/**/bslip_analyzer": {"ros__parameters": {"bag_name": "run1"}}}
    root = ["x", "--ros-args", "-p", "bslip_simulator:publish_rate:=50.0"]
    assert namespaced_node_params(root, ALL) == (root, "")  # rcl matches it in /


def test_managed_is_read_before_the_node_exists(tmp_path):
    from bslip_ros.parameters.ros_args import param_value

    path = tmp_path / "m.yaml"
    path.write_text("/**:\n  ros__parameters:\n    managed: false\n"
                    "/**/bslip_simulator:\n  ros__parameters:\n    managed: true\n")
    argv = ["x", "--ros-args", "-r", "__ns:=/robot1", "--params-file", str(path)]
    assert param_value(argv, "bslip_simulator", "managed") is True
    assert param_value(argv, "bslip_analyzer", "managed") is False
    assert param_value([*argv, "-p", "managed:=false"], "bslip_simulator", "managed") is False
    assert param_value(["x", "--ros-args", "-p", "bslip_analyzer:managed:=true"],
                       "bslip_analyzer", "managed") is True
    assert param_value(["x"], "bslip_simulator", "managed", False) is False
