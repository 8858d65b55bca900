"""Load test (issue 7, the 30-second version of bench/bench_soak.py): zero loss at 1 kHz.

``bslip-simulator`` (default walker, BO in-process, real time, ``publish_rate`` 1000 Hz: odom,
com_pose, two wrenches and /clock at 1 kHz each, plus events, strides, markers, diagnostics)
and ``bslip-analyzer`` (recording everything) run as separate processes over real DDS for
~30 s of walking (whole strides; the walk ends by itself with ``max_strides``). The simulator's
own per-topic publication counters (printed at exit, also in its diagnostics) must equal the
messages in the bag per topic, counted by reading the bag back with rosbags' AnyReader, and
equal the counts in metadata.yaml; zero loss on every topic, /clock included (published and
recorded RELIABLE).
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import pytest
import yaml

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]
SOAK_SECONDS = float(os.environ.get("BSLIP_SOAK_SECONDS", "30"))


def _bench():
    spec = importlib.util.spec_from_file_location("bench_soak", REPO / "bench" / "bench_soak.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _read(bag: str, topic: str) -> list:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [(t, reader.deserialize(raw, c.msgtype))
                for c, t, raw in reader.messages(connections=conns)]


def test_soak_1khz_30s_zero_loss(tmp_path):
    bench = _bench()
    # qos_depth 5000 on both sides (5 s of slack): the setting the README gives for long
    # recordings; with the default 1000 a recorder descheduled > 1 s on a loaded shared
    # machine loses samples (measured in the 10-min soak), which would make this test flaky
    r = bench.run_soak(SOAK_SECONDS, rate=1000.0, qos_depth=5000, workdir=tmp_path,
                       env=dict(os.environ))
    logs = f"\n--- simulator:\n{r.get('simulator_stderr', '')[-3000:]}" \
           f"\n--- analyzer:\n{r.get('analyzer_stderr', '')[-3000:]}"
    assert "error" not in r, r["error"] + logs
    assert r["walk_finished"], "the walk did not reach max_strides" + logs
    assert r["simulator_exit"] == 0 and r["analyzer_exit"] == 0, logs
    assert "Traceback" not in r["simulator_stderr"] + r["analyzer_stderr"], logs

    pub, rec = r["published"], r["recorded"]
    # every streaming topic really ran at 1 kHz of model time for the whole walk
    expected_samples = 1000.0 * r["strides"] * bench.stride_duration()
    for topic in ("/odom", "/com_pose", "/leg1/wrench", "/leg2/wrench", "/clock"):
        assert pub[topic] >= 0.99 * expected_samples, (topic, pub[topic], expected_samples)
    assert pub["/stride"] == r["strides"] + 1  # the start pose + one per stride
    for topic in ("/leg1/touchdown", "/leg2/touchdown", "/leg1/takeoff", "/leg2/takeoff"):
        assert pub[topic] == r["strides"], (topic, pub[topic])

    # zero loss, per RELIABLE topic: published (the simulator's counters) == in the bag
    # (read back with rosbags) == the recorder's count == metadata.yaml's count
    meta = yaml.safe_load((Path(r["bag"]) / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    in_meta = {t["topic_metadata"]["name"]: t["message_count"]
               for t in info["topics_with_message_count"]}
    reliable = [t for t in pub if t != "/diagnostics"]
    lost = {t: (pub[t], rec[t]) for t in reliable if pub[t] != rec[t]}
    assert not lost, f"published != recorded: {lost}"
    assert all(r["recorder_counts"][t] == in_meta[t] == rec[t] for t in pub), (in_meta, rec)

    # diagnostics (reliable): each message carries its own sequence number ("published
    # /diagnostics", itself included). All are in the bag, except possibly the very first,
    # published in the simulator's constructor, before discovery could match the recorder.
    seq = [int(dict((kv.key, kv.value) for kv in m.status[0].values)["published /diagnostics"])
           for _, m in _read(r["bag"], "/diagnostics")]
    assert seq and seq[-1] == pub["/diagnostics"], (seq, pub["/diagnostics"])
    assert seq == list(range(seq[0], seq[-1] + 1)) and seq[0] in (1, 2), seq
