"""The typed client (:class:`bslip_ros.client.WalkerClient`) against a running walker.

Start the nodes, then run this script (from the repository root; the same ROS_DOMAIN_ID)::

    bslip-bringup --ros-args --params-file config/circle.yaml -p bslip_analyzer:record:=false &
    python -m examples.client_demo

It asks the analyzer for the periodic solution and the measured walking radius, records a
few seconds into a bag, straightens the walker by setting ``dbeta_deg: 0`` on every node,
resets the simulator and prints the new solution. Each call prints its outcome; nothing
hangs if a node is missing (``--timeout`` seconds per call).
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from bslip_ros.client import Outcome, WalkerClient


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m examples.client_demo",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--namespace", default="", help="the walker's ROS namespace")
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds per call")
    parser.add_argument("--record", type=float, default=2.0, help="seconds to record")
    opts = parser.parse_args(argv)
    with WalkerClient(namespace=opts.namespace, timeout=opts.timeout) as client:
        ready = client.wait_until_ready(timeout=3.0 * opts.timeout)
        print(f"walker nodes: {ready.outcome.value}{': ' + ready.reason if ready.reason else ''}")
        sol = client.find_periodic_solution()
        if not sol.ok:
            print(f"find_periodic_solution: {sol.outcome.value}: {sol.reason}")
            return 1
        print(f"periodic solution: x_c = {np.array2string(sol.x_c, precision=6)}, "
              f"radius {sol.radius:.4g} m, max |eigenvalue| {sol.max_abs_eig:.4f}")
        deadline = time.monotonic() + 30.0
        radius = client.walking_radius()
        while radius.outcome is Outcome.FAILED and time.monotonic() < deadline:
            time.sleep(0.5)  # fewer than 2 strides walked so far
            radius = client.walking_radius()
        if radius.ok:
            print(f"walking radius measured over {radius.n_strides} strides: "
                  f"{radius.radius_mean:.4g} m (model {radius.model_radius:.4g} m)")
        else:
            print(f"walking_radius: {radius.outcome.value}: {radius.reason}")
        started = client.start_recording()
        print(f"start_recording: {started.outcome.value} {started.bag or started.reason}")
        if started.ok:
            time.sleep(opts.record)
            stopped = client.stop_recording()
            print(f"stop_recording: {stopped.outcome.value}: {stopped.messages} messages in "
                  f"{stopped.bag}")
        params = client.set_walker_parameters({"dbeta_deg": 0.0})
        print(f"set dbeta_deg = 0: {params.outcome.value} "
              f"({', '.join(f'{n}: {o.value}' for n, o in params.per_node.items())})"
              f"{' ' + params.reason if params.reason else ''}")
        reset = client.reset()
        print(f"reset: {reset.outcome.value}: {reset.message or reset.reason}")
        sol = client.find_periodic_solution()
        if sol.ok:
            shown = "infinite (straight)" if math.isinf(sol.radius) else f"{sol.radius:.4g} m"
            print(f"new periodic solution: radius {shown}")
        return 0 if sol.ok else 1


if __name__ == "__main__":
    sys.exit(main())
