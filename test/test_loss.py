"""Loss between the simulator and a recorder is counted and reported (issue 24).

:class:`~bslip_ros.bags.loss.LossCounter` against walks whose losses are known by
construction (messages removed before recording), and ``analyze-bag`` reporting it from a
bag (the same count offline, from the simulator's diagnostics recorded in the bag).
"""

from __future__ import annotations

import contextlib
import io
import json
import random

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.serialization import serialize_message

from bslip_ros.bags.loss import LossCounter, published_counts
from bslip_ros.cli.main import main as cli_main

TOPICS = ("/odom", "/leg1/wrench", "/clock")


def walk(n: int = 3000, diag_every: int = 250, drop: dict | None = None, late: int = 0,
         overtake: int = 0, seed: int = 0) -> list[tuple[str, int, object]]:
    """Arrival order of a simulated walk: per sample i (stamp i ms) one message per topic, a
    diagnostics checkpoint with the published counts every ``diag_every`` samples. ``drop``:
    {topic: set of sample indices never delivered}; ``late``: samples before the recorder
    starts; ``overtake``: the checkpoint arrives after that many further samples."""
    drop = drop or {}
    rnd = random.Random(seed)
    out, delayed = [], []
    for i in range(n):
        for topic in TOPICS:
            if i >= late and i not in drop.get(topic, ()):
                out.append((topic, i * 1_000_000, None))
        if (i + 1) % diag_every == 0:
            counts = {t: i + 1 for t in TOPICS}
            delayed.append((i + 1 + rnd.randint(0, overtake), counts, i * 1_000_000))
        while delayed and delayed[0][0] <= i + 1 and i >= late:
            _, counts, stamp = delayed.pop(0)
            out.append(("/diagnostics", stamp, counts))
    out += [("/diagnostics", stamp, counts) for _, counts, stamp in delayed]
    return out


def count(events) -> dict:  # noqa: ANN001
    c = LossCounter()
    for topic, stamp, counts in events:
        c.message(topic, stamp)
        if counts is not None:
            c.checkpoint(counts, stamp)
    c.finish()
    return c.report()


def test_no_loss_is_zero_also_when_checkpoints_are_overtaken_or_the_recorder_is_late():
    assert count(walk())["total"] == 0
    assert count(walk(overtake=40, seed=3))["total"] == 0
    assert count(walk(late=1234))["total"] == 0  # published before the recorder: not lost
    assert count(walk())["lost"] == dict.fromkeys(TOPICS, 0)


def test_stamp_ties_never_count_as_loss():
    """The simulator's status at the end of a hold (published 0, stamp 0) precedes the first
    samples, stamped 0 too; later statuses follow the samples of their stamp."""
    events = [("/diagnostics", 0, {"/odom": 0})]
    for i in range(1000):
        events.append(("/odom", i * 1_000_000, None))
        if i % 100 == 99:
            events.append(("/diagnostics", i * 1_000_000, {"/odom": i + 1}))
    assert count(events)["lost"] == {"/odom": 0}
    del events[500]  # one real loss is still seen
    assert count(events)["lost"] == {"/odom": 1}


def test_known_losses_are_counted_exactly():
    holes = {"/odom": set(range(1000, 1037)), "/clock": set(range(2200, 2900)) | {5, 2999}}
    for overtake in (0, 30):
        report = count(walk(drop=holes, overtake=overtake, seed=overtake))
        # sample 5 precedes the first checkpoint (the baseline): not counted; 2999 is the
        # last checkpoint's own sample: counted
        assert report["lost"] == {"/clock": 701, "/leg1/wrench": 0, "/odom": 37}, report
    stalled = count(walk(n=2000, drop={"/odom": set(range(1500, 2000))}))  # stopped recorder
    assert stalled["lost"]["/odom"] == 500  # nothing after the stall: found at finish


def test_published_counts_reads_only_the_simulators_status():
    msg = DiagnosticArray(status=[
        DiagnosticStatus(name="bslip_analyzer: recorder",
                         values=[KeyValue(key="published /odom", value="9")]),
        DiagnosticStatus(name="bslip_simulator", values=[
            KeyValue(key="published /odom", value="12"), KeyValue(key="state", value="x"),
            KeyValue(key="published /clock", value="oops")])])
    assert published_counts(msg) == {"/odom": 12}
    assert published_counts(DiagnosticArray()) is None


def _bag_with_loss(path, lost: set[int]) -> None:  # noqa: ANN001
    from bag_checks import add_gait_topics
    from nav_msgs.msg import Odometry

    from bslip_ros.bags.recorder import BagRecorder

    with BagRecorder(path, chunk_bytes=8192) as rec:
        add_gait_topics(rec, 14000.0, 14000.0, 80.0, 9.81,
                        extra=(("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray"),))
        for i in range(2000):
            if i not in lost:
                o = Odometry()
                o.pose.pose.position.z = 0.9
                o.header.stamp.sec, o.header.stamp.nanosec = divmod(i * 1_000_000, 10**9)
                rec.write("/odom", i * 1_000_000, serialize_message(o))
            if (i + 1) % 200 == 0:
                d = DiagnosticArray(status=[DiagnosticStatus(name="bslip_simulator", values=[
                    KeyValue(key="published /odom", value=str(i + 1))])])
                d.header.stamp.sec, d.header.stamp.nanosec = divmod(i * 1_000_000, 10**9)
                rec.write("/diagnostics", i * 1_000_000, serialize_message(d))


def test_analyze_bag_reports_the_loss(tmp_path):
    for name, lost, words in (("clean", set(), "loss: none"),
                              ("holes", set(range(700, 800)) | {1500}, "101 messages LOST")):
        _bag_with_loss(tmp_path / name, lost)
        for args in ([], ["--json"]):
            out = io.StringIO()
            with contextlib.redirect_stdout(out):
                assert cli_main(["analyze-bag", str(tmp_path / name), *args]) == 0
            if args:
                loss = json.loads(out.getvalue())["loss"]
                assert loss["lost"] == {"/odom": len(lost)} and loss["checkpoints"] == 10
            else:
                assert words in out.getvalue(), out.getvalue()
