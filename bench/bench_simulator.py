"""Benchmark of the simulator node (not a test): CPU at 1 kHz in real time, speed on sim time.

1. ``bslip-simulator`` (BO in-process) publishing at 1 kHz with ``real_time_factor: 1``: CPU
   of the simulator process (psutil, % of one core) over a window after warm-up, and the
   odometry rate a subscriber here receives. The same with ``leg_placement: external``,
   lockstep, and the controller process answering every odometry message.
2. Free-running (``real_time_factor: 0``, sim time): model seconds per wall second measured
   between stride poses (start-up excluded), for publish rates 500 Hz and 1 kHz and
   ``free_run_batch`` 1 (the default: in-process subscribers keep up) and 50; and the core
   alone (``Walker.run_phase`` with the same sampling, no ROS) as the ceiling.

Run: ``.venv/bin/python bench/bench_simulator.py [--window 20]``. Uses its own random
ROS_DOMAIN_ID (localhost only) and a temporary ROS_LOG_DIR.
"""

from __future__ import annotations

import argparse
import os
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
CONFIG = ROOT / "config" / "walker.yaml"
os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(201, 230)))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="bench_sim_log_"))

import rclpy  # noqa: E402  (after the environment is set)
from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402


def sim_args(**params: object) -> list[str]:
    argv = [str(BIN / "bslip-simulator"), "--ros-args", "--params-file", str(CONFIG)]
    for k, v in params.items():
        value = str(v).lower() if isinstance(v, bool) else str(v)
        argv += ["-p", f"bslip_simulator:{k}:={value}"]
    return argv


def start(argv: list[str]) -> subprocess.Popen:
    return subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(2)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def spin_for(node, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)


def real_time(node, window: float, external: bool) -> dict:
    got: list[int] = []
    qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
    sub = node.create_subscription(Odometry, "odom", lambda m: got.append(1), qos)
    params = dict(real_time_factor=1.0, publish_rate=1000.0, publish_clock=True)
    params["leg_placement"] = "external" if external else "bo"
    sim = start(sim_args(**params))
    ctrl = start([str(BIN / "bslip-controller"), "--ros-args", "--params-file", str(CONFIG)]) \
        if external else None
    try:
        spin_for(node, 8.0)  # start-up, discovery, warm-up
        procs = [psutil.Process(sim.pid)] + ([psutil.Process(ctrl.pid)] if ctrl else [])
        cpu0 = [p.cpu_times() for p in procs]
        n0, t0 = len(got), time.monotonic()
        spin_for(node, window)
        wall = time.monotonic() - t0
        cpu = [(p.cpu_times().user + p.cpu_times().system - c.user - c.system) / wall * 100
               for p, c in zip(procs, cpu0, strict=True)]
        return {"odom_hz": (len(got) - n0) / wall, "cpu_sim": cpu[0],
                "cpu_ctrl": cpu[1] if ctrl else None}
    finally:
        stop(sim)
        if ctrl:
            stop(ctrl)
        node.destroy_subscription(sub)


def free_run(node, rate: float, batch: int, strides: int = 30) -> float:
    poses: list[tuple[float, float]] = []
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    sub = node.create_subscription(
        PoseStamped, "stride",
        lambda m: poses.append((time.monotonic(), m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec)),  # noqa: E501
        qos)
    sim = start(sim_args(leg_placement="bo", real_time_factor=0.0, publish_rate=rate,
                         publish_clock=True, free_run_batch=batch, max_strides=strides,
                         shutdown_on_done=True, wait_for_subscribers=0))
    try:
        end = time.monotonic() + 180
        while sim.poll() is None and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.01)
        spin_for(node, 0.3)
    finally:
        stop(sim)
        node.destroy_subscription(sub)
    (w0, m0), (w1, m1) = poses[2], poses[-1]  # from stride 2: start-up excluded
    return (m1 - m0) / (w1 - w0)


def core_only(rate: float, strides: int = 30) -> float:
    from bslip_ros.model import BO, Walker, find_periodic, reference_walker

    params = reference_walker("A", 0.05)
    xc = find_periodic(params).xc
    walker = Walker.from_xc(params, xc)
    policy = BO()
    walker.run_stride(policy)  # compile / warm
    t0, m0 = time.perf_counter(), walker.t
    while walker.t - m0 < strides * 0.89:
        walker.step(policy, dt_out=1.0 / rate)
    return (walker.t - m0) / (time.perf_counter() - t0)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--window", type=float, default=20.0, help="measuring window [s]")
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node("bench_simulator_probe")
    try:
        print(f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}, {psutil.cpu_count()} cores, "
              f"load average {os.getloadavg()[0]:.2f}")
        for external in (False, True):
            r = real_time(node, args.window, external)
            what = "external + controller, lockstep" if external else "bo in-process"
            extra = f", controller {r['cpu_ctrl']:.1f} %" if external else ""
            print(f"real time, 1 kHz, {what}: odom {r['odom_hz']:.0f} Hz received, "
                  f"simulator CPU {r['cpu_sim']:.1f} % of one core{extra}")
        for rate in (500.0, 1000.0):
            print(f"core alone, {rate:.0f} Hz sampling: {core_only(rate):.0f}x real time")
            for batch in (1, 20):
                speed = free_run(node, rate, batch)
                print(f"free-running node, {rate:.0f} Hz publishing, free_run_batch {batch}: "
                      f"{speed:.1f}x real time")
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
