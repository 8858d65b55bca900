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
from bag_checks import assert_diagnostics_complete_after_start

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]
SOAK_SECONDS = float(os.environ.get("BSLIP_SOAK_SECONDS", "30"))


def _bench():
    spec = importlib.util.spec_from_file_location("bench_soak", REPO / "bench" / "bench_soak.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_soak_1khz_30s_zero_loss(tmp_path):
    bench = _bench()
    # qos_depth 5000 on both sides (5 s of slack), the nodes' default: with the former
    # default 1000 a recorder descheduled > 1 s on a loaded shared machine lost samples
    # (measured in the 10-min soak), which would make this test flaky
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

    # zero loss, per topic: published (the simulator's counters) == in the bag
    # (read back with rosbags) == the recorder's count == metadata.yaml's count
    meta = yaml.safe_load((Path(r["bag"]) / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    in_meta = {t["topic_metadata"]["name"]: t["message_count"]
               for t in info["topics_with_message_count"]}
    # (every topic but diagnostics: checked by their sequence numbers below)
    counted = [t for t in pub if t != "/diagnostics"]
    lost = {t: (pub[t], rec[t]) for t in counted if pub[t] != rec[t]}
    assert not lost, f"published != recorded: {lost}"
    assert all(r["recorder_counts"][t] == in_meta[t] == rec[t] for t in pub), (in_meta, rec)

    # diagnostics (reliable): every one from the start of the walk on is in the bag (by
    # their own sequence numbers; those before the recorder matched may be missing)
    assert_diagnostics_complete_after_start(Path(r["bag"]), pub["/diagnostics"])
