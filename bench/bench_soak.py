"""Soak benchmark (issue 7): the simulator publishing at 1 kHz into the recording analyzer.

Two real processes over real DDS (this machine only: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
and a private ``ROS_DOMAIN_ID``): ``bslip-simulator`` walks the default walker (A, beta0 =
0.05, BO placed in-process, real time) and publishes its state at ``--rate`` Hz of model time
(odom, com_pose, leg1/wrench, leg2/wrench, /clock: five messages per sample, plus events,
strides, markers and diagnostics); ``bslip-analyzer`` records every topic into an MCAP bag.

The simulator counts what it published per topic (its ``published per topic`` line at exit);
the bag is read back with rosbags' ``AnyReader`` (independent of our recorder) and the counts
are compared per topic: ``lost = published - recorded``. Also reported: bag write latency
(mean / max of the recorder's write call, from the analyzer's "bag closed" report) and the
CPU use of both processes (``/proc/<pid>/stat`` utime + stime over the walking time).

Run::

    .venv/bin/python bench/bench_soak.py                      # 10 min at 1 kHz
    .venv/bin/python bench/bench_soak.py --duration 180       # 3 min
    .venv/bin/python bench/bench_soak.py --sweep 1000,2000,3000,4000 --duration 20 \\
        --executors events,single                             # how far before any loss

The walk stops by itself after ``ceil(duration / stride duration)`` strides (``max_strides``),
so nothing is in flight when the counts are taken. Not a test (``test/test_soak.py`` runs the
30-second version and asserts zero loss).
"""

from __future__ import annotations

import argparse
import fcntl
import json
import math
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
CLK_TCK = os.sysconf("SC_CLK_TCK")
PUBLISHED_RE = re.compile(r"published per topic: (\{.*\})")
BAG_CLOSED_RE = re.compile(r"bag closed: (\{.*\})")


def stride_duration() -> float:
    """Stride duration (s) of the default walker's periodic gait, from the core."""
    from bslip_ros.model import find_periodic, reference_walker

    return float(find_periodic(reference_walker("A", 0.05)).metrics.stride_duration)


def cpu_seconds(pid: int) -> float:
    """utime + stime of a live process (s)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def _write_params(path: Path, rate: float, strides: int, out_dir: Path, executor: str,
                  qos_depth: int) -> None:
    path.write_text(f"""/**:
  ros__parameters:
    config: A
    beta0: 0.05
bslip_simulator:
  ros__parameters:
    leg_placement: bo
    publish_rate: {rate!r}
    real_time_factor: 1.0
    publish_clock: true
    max_strides: {strides}
    wait_for_subscribers: 1
    wait_for_all_topics: true
    diagnostics_period: 3600.0
    qos_depth: {qos_depth}
bslip_analyzer:
  ros__parameters:
    record: true
    output_dir: {str(out_dir)!r}
    bag_name: soak
    executor: {executor}
    qos_depth: {qos_depth}
""")


_DOMAIN: tuple[int, object] | None = None  # (id, its flock'ed lock file), for this process


def _own_domain_id() -> int:
    """A ROS_DOMAIN_ID in 1..101 that no test session holds (flock on the lock file that
    test/conftest.py uses; its range, too), kept for the life of this process."""
    global _DOMAIN
    if _DOMAIN is not None:
        return _DOMAIN[0]
    ids = list(range(1, 102))
    random.SystemRandom().shuffle(ids)
    for domain_id in ids:
        fh = open(f"/tmp/bslip_ros_domain_{domain_id}.lock", "a+")  # noqa: SIM115
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            continue
        _DOMAIN = (domain_id, fh)
        return domain_id
    raise RuntimeError("no free ROS_DOMAIN_ID in 1..101")


def _env(tmp: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(_own_domain_id())  # never shared with a concurrent test run
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("ROS_LOG_DIR", str(tmp / "log"))
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _start(argv: list[str], name: str, tmp: Path, env: dict[str, str]) -> subprocess.Popen:
    out = open(tmp / f"{name}.out", "wb")  # noqa: SIM115 (closed by the OS at exit)
    err = open(tmp / f"{name}.err", "wb")  # noqa: SIM115
    proc = subprocess.Popen([str(BIN / argv[0]), *argv[1:]], stdin=subprocess.DEVNULL,
                            stdout=out, stderr=err, env=env, cwd=tmp)
    proc.err_path = tmp / f"{name}.err"
    return proc


def _stop(proc: subprocess.Popen, timeout: float = 20.0) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


def _wait_for(predicate, timeout: float, step: float = 0.05) -> bool:  # noqa: ANN001
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(step)
    return bool(predicate())


def count_bag(bag: Path, rate: float) -> tuple[dict[str, int], list[tuple[float, int]]]:
    """Messages per topic in ``bag``, counted by reading every message with rosbags; and the
    gaps in the recorded odom sample grid (multiples of 1/rate): (model time s, samples)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    counts: dict[str, int] = {}
    step = round(1e9 / rate)
    grid: list[int] = []
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, t, _raw in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic == "/odom" and t % step == 0:
                grid.append(t)
    grid.sort()
    gaps = [(a * 1e-9, (b - a) // step - 1) for a, b in zip(grid[:-1], grid[1:], strict=True)
            if b - a > step]
    return counts, gaps


def run_soak(duration: float, rate: float = 1000.0, executor: str = "single",
             qos_depth: int = 5000, workdir: Path | None = None,
             env: dict[str, str] | None = None) -> dict:
    """Walk ``duration`` s (rounded up to whole strides) at ``rate`` Hz into the analyzer.

    Returns a dict: published / recorded / lost per topic, totals, write latency, CPU, the
    bag path, the processes' exit codes and stderr texts (for checks and error messages).
    """
    tmp = Path(workdir or tempfile.mkdtemp(prefix="bslip_soak_"))
    tmp.mkdir(parents=True, exist_ok=True)
    strides = max(1, math.ceil(duration / stride_duration()))
    params = tmp / "soak.yaml"
    _write_params(params, rate, strides, tmp / "bags", executor, qos_depth)
    env = env or _env(tmp)
    Path(env.get("ROS_LOG_DIR", tmp / "log")).mkdir(parents=True, exist_ok=True)
    ros = ["--ros-args", "--params-file", str(params)]
    analyzer = _start(["bslip-analyzer", *ros], "analyzer", tmp, env)
    sim = None
    result: dict = {"rate": rate, "executor": executor, "qos_depth": qos_depth,
                    "strides": strides, "workdir": str(tmp)}
    try:
        if not _wait_for(lambda: "recording" in analyzer.err_path.read_text(errors="replace")
                         or analyzer.poll() is not None, 30.0):
            raise RuntimeError("analyzer did not start recording within 30 s")
        sim = _start(["bslip-simulator", *ros], "simulator", tmp, env)

        def sim_log() -> str:
            return sim.err_path.read_text(errors="replace")

        # the walk starts when the analyzer's odom subscription is matched
        _wait_for(lambda: "periodic solution" in sim_log() or sim.poll() is not None, 60.0)
        t0 = time.monotonic()
        cpu0 = {"analyzer": cpu_seconds(analyzer.pid), "simulator": cpu_seconds(sim.pid)}
        walked = _wait_for(lambda: "done: max_strides" in sim_log() or sim.poll() is not None,
                           duration * 3 + 60.0, step=0.2)
        wall = time.monotonic() - t0
        if sim.poll() is None and analyzer.poll() is None:
            cpu1 = {"analyzer": cpu_seconds(analyzer.pid), "simulator": cpu_seconds(sim.pid)}
            result["cpu_percent"] = {k: 100.0 * (cpu1[k] - cpu0[k]) / wall for k in cpu0}
        result["walk_wall_seconds"] = wall
        result["loadavg_1min_at_end"] = os.getloadavg()[0]  # the 2 cores are shared
        result["walk_finished"] = walked
        time.sleep(1.0)  # let the last reliable samples arrive
    finally:
        if sim is not None:
            result["simulator_exit"] = _stop(sim)
        result["analyzer_exit"] = _stop(analyzer)
    sim_err = sim.err_path.read_text(errors="replace") if sim is not None else ""
    ana_err = analyzer.err_path.read_text(errors="replace")
    result["simulator_stderr"], result["analyzer_stderr"] = sim_err, ana_err
    published = PUBLISHED_RE.findall(sim_err)
    closed = BAG_CLOSED_RE.findall(ana_err)
    if not published or not closed:
        result["error"] = "no 'published per topic' / 'bag closed' line"
        return result
    pub = json.loads(published[-1])
    info = json.loads(closed[-1])
    bag = Path(info["bag"])
    recorded, gaps = count_bag(bag, rate)
    result["odom_gaps"] = gaps  # (model time s, missing samples) of each gap
    result["bag"] = str(bag)
    result["published"] = pub
    result["recorded"] = {t: recorded.get(t, 0) for t in pub}
    result["recorder_counts"] = {t: info["counts"].get(t, 0) for t in pub}
    result["lost"] = {t: pub[t] - recorded.get(t, 0) for t in pub}
    result["total_published"] = sum(pub.values())
    result["total_lost"] = sum(result["lost"].values())
    result["write_latency_us"] = info.get("write_latency_us")
    result["chunks"] = info.get("chunks")
    result["bag_mb"] = sum(f.stat().st_size for f in bag.iterdir()) / 1e6
    return result


def _print(r: dict) -> None:
    if "error" in r:
        print(f"rate {r['rate']:g} Hz, executor {r['executor']}: FAILED: {r['error']}")
        print(r.get("simulator_stderr", "")[-2000:], r.get("analyzer_stderr", "")[-2000:])
        return
    print(f"rate {r['rate']:g} Hz, executor {r['executor']}, qos depth {r['qos_depth']}: "
          f"{r['strides']} strides in {r['walk_wall_seconds']:.1f} s wall, "
          f"{r['total_published']} messages published, {r['total_lost']} lost; odom "
          f"achieved {r['published']['/odom'] / r['walk_wall_seconds']:.0f} Hz of wall time")
    for t in sorted(r["published"]):
        print(f"  {t:18s} published {r['published'][t]:8d}  recorded {r['recorded'][t]:8d}"
              f"  lost {r['lost'][t]:6d}")
    gaps = r.get("odom_gaps") or []
    if gaps:
        shown = ", ".join(f"{n} at t = {t:.1f} s" for t, n in gaps[:8])
        print(f"  odom gaps: {len(gaps)} ({shown}{' ...' if len(gaps) > 8 else ''})")
    lat = r.get("write_latency_us") or {}
    cpu = r.get("cpu_percent", {})
    print(f"  bag write latency: mean {lat.get('mean') or float('nan'):.1f} us, max "
          f"{lat.get('max') or float('nan'):.0f} us; {r['chunks']} chunks, {r['bag_mb']:.1f} MB")
    print(f"  CPU: analyzer {cpu.get('analyzer', float('nan')):.0f} %, simulator "
          f"{cpu.get('simulator', float('nan')):.0f} % of one core; machine load average "
          f"{r.get('loadavg_1min_at_end', float('nan')):.1f} at the end")
    sys.stdout.flush()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=600.0, help="walking time [s] (600)")
    ap.add_argument("--rate", type=float, default=1000.0, help="publish rate [Hz] (1000)")
    ap.add_argument("--executor", default="single", choices=("single", "events"),
                    help="analyzer executor (single = the analyzer's default)")
    ap.add_argument("--qos-depth", type=int, default=5000,
                    help="KEEP_LAST depth (5000, the nodes' default)")
    ap.add_argument("--sweep", default="", help="comma-separated rates: run each (after the "
                    "main run, or instead of it with --sweep-only)")
    ap.add_argument("--executors", default="", help="comma-separated executors for the sweep "
                    "(default: --executor)")
    ap.add_argument("--depths", default="", help="comma-separated KEEP_LAST depths for the "
                    "sweep (default: --qos-depth)")
    ap.add_argument("--sweep-only", action="store_true")
    ap.add_argument("--keep", action="store_true", help="keep the bags and logs (default: "
                    "deleted after each run)")
    ap.add_argument("--json", default="", help="also write all results to this JSON file")
    args = ap.parse_args(argv)
    if args.duration <= 0 or args.rate <= 0:
        ap.error("--duration and --rate must be > 0")
    results = []

    def one(rate: float, executor: str, depth: int) -> None:
        r = run_soak(args.duration, rate, executor, depth)
        _print(r)
        if not args.keep:
            shutil.rmtree(r["workdir"], ignore_errors=True)
        results.append(r)

    if not args.sweep_only:
        one(args.rate, args.executor, args.qos_depth)
    if args.sweep:
        executors = [e for e in (args.executors or args.executor).split(",") if e]
        depths = [int(d) for d in (args.depths or str(args.qos_depth)).split(",") if d]
        for executor in executors:
            for depth in depths:
                for rate in (float(x) for x in args.sweep.split(",") if x):
                    one(rate, executor, depth)
    if args.json:
        slim = [{k: v for k, v in r.items() if not k.endswith("_stderr")} for r in results]
        Path(args.json).write_text(json.dumps(slim, indent=1))
    return 0 if all(r.get("total_lost", 1) == 0 for r in results[:1]) else 1


if __name__ == "__main__":
    sys.path.insert(0, str(REPO))
    sys.exit(main())
