"""Run-time inputs checked before use (issue 24): the recorder's topic lists and frame ids.

ROS-free checks of :func:`bslip_ros.bags.topics.parse_topic_list` and of the ``frame_id``
parameters (:class:`bslip_ros.parameters.params.Param`, ``frame=True``), plus the start-up of
real executables refusing them (exit 2, one line naming the parameter).
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from bslip_ros.bags.topics import parse_topic_list
from bslip_ros.parameters.nodes import HEARTBEAT_PARAMS, SIMULATOR_PARAMS

REFUSED_TOPICS = {
    "module path as type": (["x:os/path/join"], "package/msg/Name"),
    "invalid name": (["bad topic:std_msgs/msg/String"], "not a valid topic name"),
    "importable module 'this'": (["x:this/msg/Foo"], "not a message type of the installed"),
    "duplicate": (["odom", "odom"], "listed twice"),
    "duplicate, other spelling": (["/x:std_msgs/msg/String", "x:std_msgs/msg/String"],
                                  "listed twice"),
    "walker topic, other type": (["odom:std_msgs/msg/String"], "nav_msgs/msg/Odometry"),
    "srv type": (["x:std_srvs/srv/Trigger"], "package/msg/Name"),
    "digit token": (["9x:std_msgs/msg/String"], "starts with a digit"),
    "private name": (["~/x:std_msgs/msg/String"], "plain topic name"),
    "unknown walker name": (["odometry"], "give a walker topic"),
}


@pytest.mark.parametrize("case", sorted(REFUSED_TOPICS))
def test_recorder_topic_lists_are_validated(case):
    entries, words = REFUSED_TOPICS[case]
    sys.modules.pop("this", None)
    with pytest.raises(ValueError, match="refused") as info:
        parse_topic_list(entries)
    assert words in str(info.value), str(info.value)
    assert "this" not in sys.modules  # nothing imported by a name from a parameter


def test_valid_topic_lists_are_kept_in_order():
    assert parse_topic_list(["odom", "/x:std_msgs/msg/String", "leg1/wrench"]) == [
        ("odom", "nav_msgs/msg/Odometry"), ("/x", "std_msgs/msg/String"),
        ("leg1/wrench", "geometry_msgs/msg/WrenchStamped")]
    # relative and absolute name of one topic are the same topic only in its namespace
    assert len(parse_topic_list(["x:std_msgs/msg/String", "/x:std_msgs/msg/String"],
                                "/robot1")) == 2


@pytest.mark.parametrize("frame", ["", "bad frame\n", "x" * 200_000, "/world", "tab\there",
                                   "wörld"])
def test_frame_ids_are_validated(frame):
    for params in (SIMULATOR_PARAMS, HEARTBEAT_PARAMS):
        spec = next(p for p in params if p.name == "frame_id")
        with pytest.raises(ValueError, match="frame_id = .* refused: it ") as info:
            spec.coerce(frame)
        assert len(str(info.value)) < 300  # a 200 000-character value is not echoed
    assert spec.coerce("world") == "world" and spec.coerce("robot1/base_link") \
        == "robot1/base_link"


@pytest.mark.ros
def test_a_node_refuses_a_bad_frame_id_at_start_up():
    from bag_checks import BIN

    r = subprocess.run([str(BIN / "bslip-heartbeat"), "--ros-args", "-p", "frame_id:=bad frame"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "frame_id" in r.stderr and "Traceback" not in r.stderr, \
        r.stderr
