"""Executor policy benchmark: does every published message reach the bag, per executor?

The in-process bringup (``bslip-bringup``: simulator + controller + analyzer in one
process, config/walker.yaml, lockstep with the controller) walks ``--strides`` strides at
``--rate`` Hz in real time, once per run and executor, with the simulator, controller and
analyzer spun by ``single`` (rclpy's SingleThreadedExecutor, the analyzer draining its
subscription queues in its callbacks) or ``events`` (rclpy.experimental.EventsExecutor).
Per run: messages published per simulator topic vs recorded in the bag (bringup's summary
line), lost messages, wall time. ``--busy N`` adds N busy-loop processes for the whole
measurement (CPU contention as on a loaded lab machine). The executor with zero loss in every
run is the policy (``bslip_ros.nodes.runner.EXECUTOR``; figures in docs/nodes.md).

    .venv/bin/python bench/bench_executor.py [--runs 5] [--strides 6] [--rate 1000]
                                             [--executors single events] [--busy N] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
sys.path.insert(0, str(Path(__file__).resolve().parent))

_MISSING = re.compile(r"(/\S+) (\d+) published, (\d+) recorded")


def run_once(executor: str, strides: int, rate: float, domain_id: int | None = None
             ) -> dict[str, object]:
    """One bringup run; returns {executor, status, lost, topics_lossy, seconds, line}."""
    if domain_id is None:
        from bench_soak import _own_domain_id

        domain_id = _own_domain_id()
    with tempfile.TemporaryDirectory(prefix="bench_executor_") as tmp:
        env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id),
               "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
               "ROS_LOG_DIR": str(Path(tmp) / "log")}
        argv = [str(BIN / "bslip-bringup"), "--strides", str(strides), "--executor", executor,
                "--ros-args", "--params-file", str(REPO / "config" / "walker.yaml"),
                "-p", f"bslip_simulator:publish_rate:={rate}",
                "-p", f"bslip_analyzer:output_dir:={Path(tmp) / 'bags'}"]
        start = time.monotonic()
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=300, env=env,
                              cwd=tmp, stdin=subprocess.DEVNULL)
        seconds = time.monotonic() - start
    line = next((x for x in proc.stdout.splitlines() if x.startswith("bag: ")), "")
    lost = {m.group(1): int(m.group(2)) - int(m.group(3)) for m in _MISSING.finditer(line)}
    ok = proc.returncode == 0 and "published == recorded" in line
    return {"executor": executor, "status": proc.returncode, "lossless": ok,
            "lost": sum(lost.values()), "topics_lossy": sorted(lost), "seconds": seconds,
            "line": line or proc.stderr.strip().splitlines()[-1:]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--strides", type=int, default=6, help="strides per run (~0.9 s each)")
    parser.add_argument("--rate", type=float, default=1000.0, help="publish_rate [Hz]")
    parser.add_argument("--executors", nargs="+", default=["single", "events"],
                        choices=["single", "events"])
    parser.add_argument("--busy", type=int, default=0, metavar="N",
                        help="busy-loop processes running during the measurement")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    load = os.getloadavg()[0]
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
            for _ in range(args.busy)]
    try:
        results = _measure(args)
    finally:
        for proc in busy:
            proc.kill()
            proc.wait()
    _report(args, load, results)
    return 0


def _measure(args: argparse.Namespace) -> list[dict[str, object]]:
    results = []
    for i in range(args.runs):
        for executor in args.executors:  # interleaved: both see the same machine load
            r = run_once(executor, args.strides, args.rate)
            results.append(r)
            if not args.json:
                print(f"run {i + 1} {executor:6s}: rc {r['status']}, lost {r['lost']} "
                      f"{r['topics_lossy'] or ''} ({r['seconds']:.1f} s)", flush=True)
    return results


def _report(args: argparse.Namespace, load: float, results: list[dict[str, object]]) -> None:
    summary = {ex: {"runs": sum(r["executor"] == ex for r in results),
                    "lossless_runs": sum(r["executor"] == ex and r["lossless"] for r in results),
                    "lost_total": sum(r["lost"] for r in results if r["executor"] == ex)}
               for ex in args.executors}
    report = {"strides": args.strides, "rate_hz": args.rate, "busy_loops": args.busy,
              "load_1min_at_start": load, "summary": summary, "runs": results}
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(f"{args.runs} runs x {args.strides} strides at {args.rate:g} Hz, {args.busy} "
              f"busy loops (load {load:.1f} at start):")
        for ex, s in summary.items():
            print(f"  {ex:6s}: {s['lossless_runs']}/{s['runs']} runs lossless, "
                  f"{s['lost_total']} messages lost in all")


if __name__ == "__main__":
    sys.exit(main())
