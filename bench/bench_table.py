"""Benchmark (issue 23): each row of the speed table, as measured on this machine, with the
ratio to its reference where one is given. Not a test: it prints.

Rows (``--rows``, comma-separated; default all but ``suite``):

- ``stride``: one compiled stride (A(0.05), plain) against the hand-written Numba DOP853 of
  bench/reference_dop853.py, at equal accuracy: our kernel at rtol 1e-10, the reference at
  the tolerance that gives the same x_c error (log-log interpolation over a tolerance
  ladder; errors against our kernel at rtol 1e-13). CPU time per stride, both timed in
  interleaved rounds in this process (median of the rounds), so the ratio holds under load.
- ``map``: ``bslip map`` (the full default A(0.05) map, ``--workers 2``, start-up and PNG
  included), wall and CPU; with ``--baseline DIR`` the same command of another checkout
  (e.g. /work/main) runs interleaved, its time is the reference, and the two CSVs are
  compared (statuses and causes identical, |λ|max within 1e-7).
- ``find``: cold :func:`find_periodic` (no guess: continuation from the built-in reference
  gait) for walkers it has not seen, kernel compiled; CPU ms, median.
- ``node``: one ``bslip-simulator`` (BO in-process) at 500 Hz in real time with a probe
  subscribed to its odometry: its CPU share (% of one core) over a window.
- ``fleet``: N walkers in one process (``bslip-fleet``), N = 1, 5, 10 at 100 and 500 Hz:
  real-time factor (model s per wall s over the window) and CPU share.
- ``suite``: ``make test`` in this checkout, timed (minutes; runs the whole suite: only when
  the machine is yours).

Every row prints the load average before it (2 cores shared: wall times are noisy, CPU
times and same-run ratios much less so).

    .venv/bin/python bench/bench_table.py [--rows stride,find] [--baseline /work/main]
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import random
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

ALL_ROWS = ("stride", "map", "find", "node", "fleet")


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load {one:.2f}/{five:.2f} (1/5 min, {os.cpu_count()} cores)"


def _children_cpu() -> float:
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ch.ru_utime + ch.ru_stime


# --- stride ---------------------------------------------------------------------------------
def _cpu_per_call(fn, min_cpu: float = 0.15) -> float:
    n, t0 = 0, time.process_time()
    while True:
        fn()
        n += 1
        spent = time.process_time() - t0
        if spent >= min_cpu:
            return spent / n


def row_stride(rounds: int = 7, rtol: float = 1e-10) -> None:
    from reference_dop853 import reference_stride

    from bslip_ros.model import BO, find_periodic, reference_walker, state_to_xc, xc_to_state
    from bslip_ros.model.stride import policy_frame, stride_fast

    p = reference_walker("A", 0.05)
    y0, f1 = xc_to_state(find_periodic(p).xc)
    k, l0, al, be = (np.array(v) for v in (p.k, p.l0, p.alpha, p.beta))
    frame = policy_frame(BO())

    def ours(r: float):
        return stride_fast(y0, f1, k, l0, al, be, p.m, p.g, frame, 0.0, r, 0.1 * r)

    def ref(r: float):
        return reference_stride(y0, f1, k, l0, al, be, p.m, p.g, r, 0.1 * r)

    exact = ours(1e-13)
    xc_exact = state_to_xc(exact[2], exact[3])

    def error(out) -> float:
        return float(np.max(np.abs(state_to_xc(out[2], out[3]) - xc_exact)))

    our_err = error(ours(rtol))
    ladder = 10.0 ** -np.arange(8.5, 12.01, 0.25)
    ref_err = np.array([error(ref(r)) for r in ladder])
    # the reference's tolerance at our error: log-log interpolation on the ladder
    # (errors fall with rtol; take the first bracket)
    i = int(np.argmax(ref_err < our_err))
    lo, hi = max(i - 1, 0), max(i, 1)
    w = ((math.log(our_err) - math.log(ref_err[lo]))
         / (math.log(ref_err[hi]) - math.log(ref_err[lo])))
    ref_rtol = float(math.exp((1 - w) * math.log(ladder[lo]) + w * math.log(ladder[hi])))
    ours(rtol), ref(ref_rtol)  # warm
    t_ours, t_ref, t_ref_eq = [], [], []
    for _ in range(rounds):
        t_ours.append(_cpu_per_call(lambda: ours(rtol)))
        t_ref.append(_cpu_per_call(lambda: ref(ref_rtol)))
        t_ref_eq.append(_cpu_per_call(lambda: ref(rtol)))
    a, b, c = (statistics.median(t) for t in (t_ours, t_ref, t_ref_eq))
    print(f"stride A(0.05): ours {1e6 * a:.1f} us CPU at rtol {rtol:g} (x_c error "
          f"{our_err:.1e}); hand-written Numba DOP853 {1e6 * b:.1f} us at rtol {ref_rtol:.2e} "
          f"(same error; {1e6 * c:.1f} us at rtol {rtol:g}, error {error(ref(rtol)):.1e}): "
          f"ratio {a / b:.2f}x at equal accuracy ({a / c:.2f}x at equal rtol); "
          f"{rounds} interleaved rounds, range ours {1e6 * min(t_ours):.1f}-"
          f"{1e6 * max(t_ours):.1f}, ref {1e6 * min(t_ref):.1f}-{1e6 * max(t_ref):.1f} us",
          flush=True)


# --- map ------------------------------------------------------------------------------------
def _run_map(bslip: Path, out: Path) -> tuple[float, float]:
    """(wall s, CPU s of the process tree) of the default map with 2 workers."""
    cpu0 = _children_cpu()
    t0 = time.perf_counter()
    subprocess.run([str(bslip), "map", "--workers", "2", "--quiet", "--out", str(out)],
                   check=True, stdout=subprocess.DEVNULL, cwd=str(out))
    return time.perf_counter() - t0, _children_cpu() - cpu0


def _map_rows(out: Path) -> dict[tuple[int, int], dict[str, str]]:
    (path,) = [p for p in out.glob("*.csv")]
    with path.open() as fh:
        lines = [line for line in fh if not line.startswith("#")]
    return {(int(r["ia"]), int(r["ik"])): r for r in csv.DictReader(lines)}


def compare_maps(a: dict, b: dict) -> str:
    """Statuses and causes identical, max |Δ|λ|max|, over the same points."""
    if set(a) != set(b):
        return f"DIFFERENT point sets ({len(a)} vs {len(b)} points)"
    status = sum(a[k]["status"] != b[k]["status"] for k in a)
    cause = sum(a[k]["cause"] != b[k]["cause"] for k in a)
    dlam = [abs(float(a[k]["max_abs_eig"]) - float(b[k]["max_abs_eig"])) for k in a
            if a[k]["max_abs_eig"] not in ("", "nan")]
    worst = max(dlam) if dlam else 0.0
    verdict = "same" if status == cause == 0 and worst <= 1e-7 else "DIFFERENT"
    return (f"{verdict} map: {len(a)} points, {status} statuses and {cause} causes differ, "
            f"max |d|lambda|max| = {worst:.1e}")


def row_map(baseline: Path | None, repeats: int) -> None:
    runs: dict[str, list[tuple[float, float]]] = {"ours": [], "baseline": []}
    with tempfile.TemporaryDirectory(prefix="bench_table_map_") as tmp:
        dirs = {"ours": Path(tmp, "ours"), "baseline": Path(tmp, "baseline")}
        bins = {"ours": BIN / "bslip"}
        if baseline is not None:
            bins["baseline"] = baseline / ".venv" / "bin" / "bslip"
        for d in dirs.values():
            d.mkdir()
        for _ in range(repeats):
            for name, bslip in bins.items():
                runs[name].append(_run_map(bslip, dirs[name]))
        ours = runs["ours"]
        walls = ", ".join(f"{w:.1f}" for w, _ in ours)
        cpus = ", ".join(f"{c:.1f}" for _, c in ours)
        line = (f"map A(0.05) default, --workers 2, start-up and PNG: {walls} s wall "
                f"(CPU {cpus} s)")
        if baseline is not None:
            base = runs["baseline"]
            ratio = statistics.median(w for w, _ in ours) / statistics.median(w for w, _ in base)
            cpu_ratio = (statistics.median(c for _, c in ours)
                         / statistics.median(c for _, c in base))
            line += (f"; {baseline}: {', '.join(f'{w:.1f}' for w, _ in base)} s wall (CPU "
                     f"{', '.join(f'{c:.1f}' for _, c in base)} s): ratio {ratio:.2f} wall, "
                     f"{cpu_ratio:.2f} CPU; "
                     f"{compare_maps(_map_rows(dirs['ours']), _map_rows(dirs['baseline']))}")
        print(line, flush=True)


# --- find_periodic --------------------------------------------------------------------------
def row_find(n: int = 12) -> None:
    from bslip_ros.model import find_periodic, reference_walker

    find_periodic(reference_walker("A", 0.05, dk=123.0))  # compiled code loaded
    cpu = []
    for i in range(n):  # walkers never solved before in this process
        walker = reference_walker("A", 0.05, dk=-900.0 + 150.0 * i,
                                  dalpha=math.radians(0.05 * (i % 5)))
        t0 = time.process_time()
        find_periodic(walker)
        cpu.append(time.process_time() - t0)
    print(f"cold find_periodic (A(0.05) with Δk, Δα off the reference, {n} walkers): median "
          f"{1e3 * statistics.median(cpu):.2f} ms CPU (min {1e3 * min(cpu):.2f}, max "
          f"{1e3 * max(cpu):.2f}); goal <= 2 ms: ratio {statistics.median(cpu) / 2e-3:.2f}",
          flush=True)


# --- ROS rows -------------------------------------------------------------------------------
def _ros_env() -> None:
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(201, 230)))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="bench_table_log_"))


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(2)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _cpu_share(proc: subprocess.Popen, window: float, spin) -> float:
    import psutil

    ps = psutil.Process(proc.pid)
    c0, t0 = ps.cpu_times(), time.monotonic()
    spin(window)
    c1 = ps.cpu_times()
    return (c1.user + c1.system - c0.user - c0.system) / (time.monotonic() - t0) * 100.0


def row_node(window: float) -> None:
    _ros_env()
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    rclpy.init()
    node = rclpy.create_node("bench_table_probe")
    got: list[int] = []
    node.create_subscription(Odometry, "odom", lambda _m: got.append(1),
                             QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE))

    def spin(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.01)

    argv = [str(BIN / "bslip-simulator"), "--ros-args", "--params-file",
            str(ROOT / "config" / "walker.yaml")]
    for k, v in dict(real_time_factor=1.0, publish_rate=500.0, leg_placement="bo").items():
        argv += ["-p", f"bslip_simulator:{k}:={v}"]
    sim = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        spin(8.0)  # start-up, discovery, warm-up
        n0 = len(got)
        share = _cpu_share(sim, window, spin)
        print(f"one walker node, 500 Hz real time, BO in-process: {share:.0f} % of a core "
              f"({(len(got) - n0) / window:.0f} odom/s received, {window:g} s window)",
              flush=True)
    finally:
        _stop(sim)
        node.destroy_node()
        rclpy.try_shutdown()


def row_fleet(window: float) -> None:
    _ros_env()
    fleet = BIN / "bslip-fleet"
    if not fleet.exists():
        print("fleet: no bslip-fleet in this checkout", flush=True)
        return
    for rate in (100.0, 500.0):
        for n in (1, 5, 10):
            with tempfile.TemporaryDirectory(prefix="bench_fleet_") as tmp:
                report = Path(tmp, "report.json")
                proc = subprocess.run(
                    [str(fleet), "--walkers", str(n), "--rate", str(rate), "--duration",
                     str(window), "--report", str(report), "--ros-args", "--params-file",
                     str(ROOT / "config" / "walker.yaml"), "-p",
                     "bslip_simulator:leg_placement:=bo"],
                    capture_output=True, text=True, timeout=120 + 3 * window)
                if proc.returncode != 0:
                    print(f"fleet N={n} {rate:g} Hz: failed ({proc.returncode}): "
                          f"{proc.stderr.strip()[-300:]}", flush=True)
                    continue
                import json

                r = json.loads(report.read_text())
                print(f"fleet N={n:2d} at {rate:3.0f} Hz: real-time factor "
                      f"{r['real_time_factor']:.2f} (slowest walker), CPU "
                      f"{r['cpu_percent']:.0f} % of a core, {r['published']} messages "
                      f"published ({load()})", flush=True)


def row_suite() -> None:
    t0 = time.perf_counter()
    proc = subprocess.run(["make", "test"], cwd=str(ROOT), capture_output=True, text=True)
    tail = proc.stdout.strip().splitlines()[-1:] if proc.stdout else []
    print(f"make test: {(time.perf_counter() - t0) / 60:.1f} min, exit {proc.returncode} "
          f"({' '.join(tail)})", flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", default=",".join(ALL_ROWS),
                    help=f"comma-separated rows of {', '.join(ALL_ROWS + ('suite',))}")
    ap.add_argument("--baseline", type=Path, default=None,
                    help="another checkout with a .venv (e.g. /work/main): the map's reference")
    ap.add_argument("--map-repeats", type=int, default=2)
    ap.add_argument("--window", type=float, default=10.0, help="ROS rows' window [s]")
    args = ap.parse_args()
    rows = [r.strip() for r in args.rows.split(",") if r.strip()]
    for row in rows:
        print(f"-- {row} ({load()})", flush=True)
        if row == "stride":
            row_stride()
        elif row == "map":
            row_map(args.baseline, args.map_repeats)
        elif row == "find":
            row_find()
        elif row == "node":
            row_node(args.window)
        elif row == "fleet":
            row_fleet(args.window)
        elif row == "suite":
            row_suite()
        else:
            print(f"unknown row {row!r}: one of {', '.join(ALL_ROWS + ('suite',))}")
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
