"""Recorder benchmark: how fast can ``bslip-analyzer`` record without losing a message?

A stand-in walker (test/fake_walker.py: odom, com_pose, leg1/wrench, leg2/wrench and /clock
at ``rate`` Hz each, plus strides, touchdowns, takeoffs, markers, diagnostics; RELIABLE,
KEEP_LAST ``--qos-depth`` on both sides, default 5000 as the nodes') publishes for
``--duration`` s into a recording analyzer (separate processes, real DDS). Per run: messages
published vs recorded per topic (from the bag's metadata.yaml, cross-checked with rosbags'
AnyReader), the achieved publish rate, the recorder's write call latency (mean / max, from
the analyzer's "bag closed" report) and the analyzer's CPU use.
Runs every executor (``events``: rclpy EventsExecutor, ``single``: SingleThreadedExecutor)
over a ladder of rates; the "max lossless rate" is the highest rate with zero loss on every
topic.

    .venv/bin/python bench/bench_recorder.py [--duration 10] [--rates 1000 2000 3000 4000]
                                             [--executors single events] [--qos-depth N] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil
from bench_soak import _own_domain_id

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def _env(tmp: Path) -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(_own_domain_id()))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_LOG_DIR"] = str(tmp / "log")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def run_once(rate: float, duration: float, executor: str, tmp: Path, env: dict,
             qos_depth: int = 5000) -> dict:
    """One recording at ``rate`` Hz for ``duration`` s; returns the figures."""
    out = tmp / f"bags_{executor}_{int(rate)}"
    err = open(tmp / f"analyzer_{executor}_{int(rate)}.err", "w+")  # noqa: SIM115
    analyzer = subprocess.Popen(
        [str(BIN / "bslip-analyzer"), "--ros-args", "-p", f"output_dir:={out}",
         "-p", "bag_name:=bench", "-p", f"executor:={executor}", "-p", f"qos_depth:={qos_depth}"],
        stdout=subprocess.DEVNULL, stderr=err, env=env)
    try:
        deadline = time.monotonic() + 60
        while "recording" not in Path(err.name).read_text():
            if analyzer.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError("analyzer did not start: " + Path(err.name).read_text())
            time.sleep(0.1)
        proc = psutil.Process(analyzer.pid)
        cpu0 = sum(proc.cpu_times()[:2])
        t0 = time.monotonic()
        fake = subprocess.run([sys.executable, str(REPO / "test" / "fake_walker.py"),
                               "--rate", str(rate), "--duration", str(duration),
                               "--qos-depth", str(qos_depth)],
                              capture_output=True, text=True, env=env, timeout=600)
        wall = time.monotonic() - t0
        cpu1 = sum(proc.cpu_times()[:2])
        lines = [json.loads(x) for x in fake.stdout.splitlines() if x.startswith("{")]
        if fake.returncode != 0 or "counts" not in lines[-1]:
            raise RuntimeError(f"fake walker failed: {fake.stdout} {fake.stderr}")
        published = lines[-1]["counts"]
        pub_wall = lines[-1]["wall"]
    finally:
        analyzer.send_signal(signal.SIGINT)
        try:
            analyzer.wait(timeout=60)
        except subprocess.TimeoutExpired:
            analyzer.kill()
            analyzer.wait()
    text = Path(err.name).read_text()
    err.close()
    closed = [ln for ln in text.splitlines() if "bag closed:" in ln]
    report = json.loads(closed[-1].split("bag closed:", 1)[1]) if closed else {}
    from rosbags.highlevel import AnyReader

    with AnyReader([out / "bench"]) as reader:
        recorded = {c.topic: c.msgcount for c in reader.connections}
        n_read = sum(1 for _ in reader.messages())
    lost = {t: n - recorded.get(t, 0) for t, n in published.items() if n != recorded.get(t, 0)}
    lost_reliable = {t: n for t, n in lost.items() if t != "/clock"}
    return {
        "executor": executor, "rate": rate, "duration": duration,
        "achieved_rate": published["/odom"] / pub_wall,
        "messages_per_s": sum(published.values()) / pub_wall,
        "published": sum(published.values()), "recorded": sum(recorded.values()) - recorded.get(
            "/bslip/walker", 0), "read_back": n_read, "lost": lost, "lost_reliable": lost_reliable,
        "write_us_mean": (report.get("write_latency_us") or {}).get("mean"),
        "write_us_max": (report.get("write_latency_us") or {}).get("max"),
        "analyzer_cpu_percent": 100.0 * (cpu1 - cpu0) / wall,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--rates", type=float, nargs="+", default=[1000.0, 2000.0, 3000.0])
    ap.add_argument("--executors", nargs="+", default=["single", "events"],
                    choices=["single", "events"])
    ap.add_argument("--qos-depth", type=int, default=5000,
                    help="KEEP_LAST depth of publisher and recorder (default 5000, the nodes')")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    results = []
    with tempfile.TemporaryDirectory(prefix="bench_recorder_") as tmpdir:
        tmp = Path(tmpdir)
        (tmp / "log").mkdir()
        env = _env(tmp)
        for executor in args.executors:
            for rate in args.rates:
                r = run_once(rate, args.duration, executor, tmp, env, args.qos_depth)
                results.append(r)
                if not args.json:
                    print(f"{executor:6s} {rate:6.0f} Hz/topic (achieved {r['achieved_rate']:6.0f}"
                          f", {r['messages_per_s']:6.0f} msg/s total): published "
                          f"{r['published']}, recorded {r['recorded']}, lost "
                          f"{sum(r['lost'].values())} {r['lost'] or ''}; write "
                          f"{r['write_us_mean']:.1f} us mean / {r['write_us_max']:.0f} us max; "
                          f"analyzer CPU {r['analyzer_cpu_percent']:.0f} %", flush=True)
    best, best_reliable = {}, {}
    for e in args.executors:
        ok = [r["achieved_rate"] for r in results if r["executor"] == e and not r["lost"]]
        best[e] = max(ok) if ok else None
        ok = [r["achieved_rate"] for r in results if r["executor"] == e
              and not r["lost_reliable"]]
        best_reliable[e] = max(ok) if ok else None
    if args.json:
        print(json.dumps({"runs": results, "max_lossless_rate": best,
                          "max_lossless_rate_reliable_topics": best_reliable}, indent=2))
    else:
        for e, v in best.items():
            w = best_reliable[e]
            print(f"max lossless rate, {e}: all topics "
                  f"{'none' if v is None else f'{v:.0f} Hz per topic'}; reliable topics "
                  f"(all but the best-effort /clock) {'none' if w is None else f'{w:.0f} Hz'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
