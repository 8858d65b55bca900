"""Rejoin benchmark: does a recorder that joins a running 1 kHz publisher miss samples?

The situation of a restarted ``bslip-analyzer``: a stand-in walker (test/fake_walker.py, 1 kHz
odom, com_pose, wrenches, /clock; RELIABLE KEEP_LAST ``depth``) publishes all the time; a
recorder is started, SIGKILLed after 2 s (it stays matched until its DDS lease expires), a
new one is started, records 4 s and is stopped with SIGINT. Per rejoin: the new bag's odom
stamps from its first sample to its last, and how many 1 ms samples in that span are
missing (and where, in ms after the first). The publisher's KEEP_LAST history is its repair
window: what DDS dropped while the two matched can be resent only while it is still there.

    .venv/bin/python bench/bench_rejoin.py [--rejoins 30] [--depths 1000 5000]

Measured here (2 cores, 30 rejoins per depth): depth 1000 -> 1 of 30 rejoins lost samples
(4, in the first 5 ms); depth 5000 (the simulator's default) -> 0 of 30. The same procedure
in an earlier ad-hoc script: 1000 -> 4 of 30 lost 4-14 samples in the first ~25 ms (and once
487 in the first 0.6 s); 5000 -> 0 of 30.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_soak import _own_domain_id

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def _odom_stamps(bag: Path) -> list[int]:
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        return [t for c, t, _ in reader.messages() if c.topic == "/odom"]


def run_depth(depth: int, rejoins: int, tmp: Path, env: dict[str, str]) -> list[dict]:
    """``rejoins`` kill-and-rejoin cycles against one publisher of KEEP_LAST ``depth``."""
    out = tmp / f"bags_{depth}"
    fake = subprocess.Popen(
        [sys.executable, str(REPO / "test" / "fake_walker.py"), "--rate", "1000",
         "--duration", str(7 * rejoins + 10), "--wait-for", "0", "--qos-depth", str(depth)],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    results = []
    try:
        time.sleep(3.0)
        for i in range(rejoins):
            killed = subprocess.Popen(
                [str(BIN / "bslip-analyzer"), "--ros-args", "-p", f"output_dir:={out}",
                 "-p", f"bag_name:=killed{i}"], env=env,
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            time.sleep(2.0)
            killed.kill()
            killed.wait(30)
            rejoined = subprocess.Popen(
                [str(BIN / "bslip-analyzer"), "--ros-args", "-p", f"output_dir:={out}",
                 "-p", f"bag_name:=rejoin{i}"], env=env,
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            time.sleep(4.0)
            rejoined.send_signal(signal.SIGINT)
            rejoined.wait(60)
            odom = _odom_stamps(out / f"rejoin{i}")
            if not odom:
                r = {"rejoin": i, "recorded": 0, "span_ms": 0, "missing": 0, "missing_ms": []}
            else:
                missing = sorted(set(range(odom[0], odom[-1] + 1, 1_000_000)) - set(odom))
                r = {"rejoin": i, "recorded": len(odom),
                     "span_ms": (odom[-1] - odom[0]) // 1_000_000, "missing": len(missing),
                     "missing_ms": [(t - odom[0]) // 1_000_000 for t in missing]}
            results.append(r)
            ms = r["missing_ms"]
            where = f" (ms after the first: {ms[:3]} .. {ms[-3:]})" if ms else ""
            print(f"depth {depth:5d} rejoin {i:3d}: {r['recorded']:5d} odom over "
                  f"{r['span_ms']:5d} ms, {r['missing']:4d} missing{where}", flush=True)
    finally:
        fake.kill()
        fake.wait()
    return results


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rejoins", type=int, default=30)
    ap.add_argument("--depths", type=int, nargs="+", default=[1000, 5000])
    args = ap.parse_args()
    if args.rejoins < 1 or any(d < 1 for d in args.depths):
        ap.error("--rejoins and --depths must be integers >= 1")
    with tempfile.TemporaryDirectory(prefix="bench_rejoin_") as tmpdir:
        tmp = Path(tmpdir)
        env = dict(os.environ, ROS_DOMAIN_ID=str(_own_domain_id()),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_LOG_DIR=str(tmp / "log"),
                   PYTHONUNBUFFERED="1")
        summary = {d: run_depth(d, args.rejoins, tmp, env) for d in args.depths}
    for depth, results in summary.items():
        lossy = [r for r in results if r["missing"]]
        empty = sum(1 for r in results if not r["recorded"])
        print(f"depth {depth}: {len(lossy)} of {len(results)} rejoins lost samples "
              f"({sum(r['missing'] for r in lossy)} in all); {empty} recorded no odom")
    return 0


if __name__ == "__main__":
    sys.exit(main())
