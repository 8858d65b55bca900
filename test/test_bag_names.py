"""Exact bag names and atomic bag creation (issue 14).

Names: a full match (``re.fullmatch``: ``"nl\\n"`` is refused, where ``match`` + ``$``
accepted it), at most :data:`MAX_BAG_NAME` characters, everywhere a name is accepted (the
recorder, the analyzer's start-up parameter and SetParameters).
Creation: several processes opening the same name many times at once never crash and never
share a bag: each open claims its directory with one exclusive mkdir.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from bag_checks import check_bag, set_parameter
from ros_helpers import node_output

from bslip_ros.bags.recorder import (
    MAX_BAG_NAME,
    BagNameError,
    bag_directory,
    check_bag_name,
    create_bag,
)


@pytest.mark.parametrize("name", [
    "nl\n", "a\nb", "tab\t", "cr\r", " lead", "trail ", "nul\x00", "x" * (MAX_BAG_NAME + 1),
    "y" * 300, "é", "ok/..", "-dash-first", ":colon-first", "\n",
])
def test_names_refused_by_full_match_and_length(name, tmp_path):
    with pytest.raises(BagNameError, match="bag_name"):
        check_bag_name(name)
    with pytest.raises(BagNameError):
        create_bag(tmp_path, name)
    with pytest.raises(BagNameError):
        bag_directory(tmp_path, name)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", ["a", "x" * MAX_BAG_NAME, "2026-12-15T10-00-00", "run_1.b:c",
                                  "_x"])
def test_names_accepted(name, tmp_path):
    assert check_bag_name(name) == name
    rec = create_bag(tmp_path, name)
    rec.close()
    assert rec.path.name == name and check_bag(rec.path) == {}


RACER = textwrap.dedent("""
    import json, sys
    import bslip_ros.bags.recorder as recorder
    from bslip_ros.bags.recorder import create_bag
    from rclpy.serialization import serialize_message
    lost_races = [0]  # opens that found their directory taken by a racer (then: next suffix)
    _open = recorder.BagRecorder.open
    def counting_open(self):
        try:
            return _open(self)
        except recorder.BagExistsError:
            lost_races[0] += 1
            raise
    recorder.BagRecorder.open = counting_open
    from std_msgs.msg import String
    out, name, n, worker = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
    print("ready", flush=True)
    sys.stdin.readline()  # start together
    paths = []
    for i in range(n):
        rec = create_bag(out, name)
        rec.add_topic("/who", "std_msgs/msg/String")
        rec.write("/who", i, serialize_message(String(data=f"{worker}:{i}")))
        rec.close()
        paths.append(str(rec.path))
    print(json.dumps({"paths": paths, "lost_races": lost_races[0]}), flush=True)
""")


@pytest.mark.parametrize(("processes", "opens"), [(3, 30), (4, 20)])
def test_racing_recorders_never_crash_and_never_share_a_bag(tmp_path, processes, opens):
    out = tmp_path / "bags"
    procs = [subprocess.Popen([sys.executable, "-c", RACER, str(out), "race", str(opens),
                               str(w)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for w in range(processes)]
    for p in procs:
        assert p.stdout.readline().strip() == "ready", p.stderr.read()
    for p in procs:  # go
        p.stdin.write("\n")
        p.stdin.flush()
    results = []
    for p in procs:
        stdout, stderr = p.communicate(timeout=120)
        assert p.returncode == 0 and "Traceback" not in stderr, stderr
        results.append(json.loads(stdout.strip().splitlines()[-1]))
    lost = sum(r["lost_races"] for r in results)
    print(f"{processes} x {opens} opens: {lost} found their directory taken by a racer")
    results = [r["paths"] for r in results]
    paths = [Path(x) for r in results for x in r]
    assert len(paths) == len(set(paths)) == processes * opens  # distinct bags, zero crashes
    assert {p.name for p in out.iterdir()} == {p.name for p in paths}
    for worker, mine in enumerate(results):  # each bag holds exactly its writer's message
        for i, path in enumerate(mine):
            from rosbags.highlevel import AnyReader

            with AnyReader([Path(path)]) as reader:
                (msg,) = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()]
            assert msg.data == f"{worker}:{i}"


@pytest.mark.ros
def test_analyzer_refuses_newline_and_long_names(launch, ros_node, tmp_path):
    out = tmp_path / "bags"
    bad = launch(["bslip-analyzer", "--ros-args", "-p", f"output_dir:={out}", "-p",
                  f"bag_name:={'z' * 200}"], "bad")
    assert bad.wait(timeout=60) == 2, node_output(bad)
    err = bad.stderr_path.read_text()
    assert "bag_name" in err and f"at most {MAX_BAG_NAME}" in err and "Traceback" not in err
    ana = launch(["bslip-analyzer", "--ros-args", "-p", f"output_dir:={out}", "-p",
                  "record:=false"], "ana")
    for name in ("nl\n", "q" * (MAX_BAG_NAME + 5), "a b"):
        ok, reason = set_parameter(ros_node, "/bslip_analyzer", "bag_name", name)
        assert not ok and "bag_name" in reason, (name, reason)
    ok, _ = set_parameter(ros_node, "/bslip_analyzer", "bag_name", "w" * MAX_BAG_NAME)
    assert ok
    assert ana.poll() is None, node_output(ana)
    assert not out.exists() or list(out.iterdir()) == []
