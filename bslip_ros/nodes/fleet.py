"""``bslip-fleet``: N namespaced walkers in one process, stepped by one timer.

Each walker is a simulator node (:class:`~bslip_ros.nodes.simulator.SimulatorNode`: the same
parameters, topics, services and diagnostics) in its own namespace (``/robot1``,
``/robot2``, ...; its model time on ``<ns>/clock``), without a timer of its own: one timer of
the fleet node ``/bslip_fleet`` releases, per tick, every walker's due records (each
walker's publications batched in that one executor turn), all in one executor. A lab
running several walkers, or a sweep over live walkers, pays one process and one timer
instead of N.

    bslip-fleet --walkers 10 --rate 500 [--duration 20 --report fleet.json]
                [--ros-args --params-file config/walker.yaml -p bslip_simulator:dk:=200]

``--rate`` and ``--real-time-factor`` set every walker's ``publish_rate`` and
``real_time_factor``; a params file's ``/**/bslip_simulator`` block and ``-p
bslip_simulator:name:=value`` set the rest, for every walker (``/robot2/bslip_simulator:``
one of them). With ``--duration`` the fleet measures over that window (after ``--warmup`` s)
and exits: the report (JSON, ``--report`` or stdout) gives each walker's real-time factor
(model s released per wall s), the slowest one's, the process's CPU share (% of one core)
and the messages published. Schema ``bslip_fleet_report`` version 1: ``{"schema":
"bslip_fleet_report", "version": 1, "walkers": N, "publish_rate": Hz, "window_s": s,
"real_time_factor": slowest, "real_time_factors": [per walker], "cpu_percent": %,
"published": n}``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter

from bslip_ros.nodes.runner import generated_params_file, run_nodes
from bslip_ros.nodes.simulator import MIN_TICK, SimulatorNode
from bslip_ros.parameters.ros_args import namespaced_node_params

PROG = "bslip-fleet"
REPORT_SCHEMA = "bslip_fleet_report"
REPORT_VERSION = 1


class FleetWalker(SimulatorNode):
    """A simulator node without a timer of its own: the fleet's timer ticks it."""

    def _make_timer(self) -> None:
        pass  # (a publish_rate / real_time_factor update needs no new timer either)

    def tick(self) -> None:
        """Release and publish what is due (the simulator's own timer callback)."""
        self._tick()

    @property
    def released_ns(self) -> int | None:
        """Stamp (ns) of the last sample released, None before the first."""
        return None if self.walk is None else self.walk.last_ns


class FleetNode(Node):
    """The fleet's timer node: ticks every walker; with a window, measures and finishes."""

    def __init__(self, walkers: list[FleetWalker], period: float, warmup: float,
                 window: float | None) -> None:
        super().__init__("bslip_fleet")
        self.walkers = walkers
        self.finished = False
        self.failed = False
        self.report: dict | None = None
        self._window = window
        self._start: tuple[float, float, list[int | None]] | None = None
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(period, self._tick, clock=steady)
        self._begin = time.monotonic() + warmup

    def _tick(self) -> None:
        for walker in self.walkers:
            walker.tick()
        if self._window is None:
            return
        now = time.monotonic()
        if self._start is None:
            if now >= self._begin:
                self._start = (now, time.process_time(),
                               [w.released_ns for w in self.walkers])
            return
        t0, cpu0, ns0 = self._start
        if now - t0 >= self._window:
            self.report = self._measure(now - t0, time.process_time() - cpu0, ns0)
            self.finished = True

    def _measure(self, wall: float, cpu: float, ns0: list[int | None]) -> dict:
        factors = []
        for walker, start in zip(self.walkers, ns0, strict=True):
            end = walker.released_ns
            moved = 0.0 if start is None or end is None else (end - start) * 1e-9
            factors.append(moved / wall)
        return {
            "schema": REPORT_SCHEMA, "version": REPORT_VERSION, "walkers": len(self.walkers),
            "publish_rate": float(self.walkers[0].cfg["publish_rate"]), "window_s": wall,
            "real_time_factor": min(factors), "real_time_factors": factors,
            "cpu_percent": 100.0 * cpu / wall,
            "published": sum(sum(w.out.published.values()) for w in self.walkers),
        }


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0],
                                 epilog="Further arguments after --ros-args go to every walker "
                                        "(bslip-simulator --help lists its parameters).")
    ap.add_argument("--walkers", type=int, default=2, help="number of walkers (1..100)")
    ap.add_argument("--prefix", default="robot",
                    help="namespace prefix: /<prefix>1 ... (default robot)")
    ap.add_argument("--rate", type=float, default=None,
                    help="publish_rate of every walker [Hz] (default: the parameter's)")
    ap.add_argument("--real-time-factor", type=float, default=None,
                    help="real_time_factor of every walker (default: the parameter's)")
    ap.add_argument("--duration", type=float, default=None,
                    help="measure for this many wall seconds, report and exit")
    ap.add_argument("--warmup", type=float, default=2.0,
                    help="wall seconds before the measuring window (default 2)")
    ap.add_argument("--report", type=Path, default=None,
                    help="write the report JSON here (default: stdout)")
    return ap


def main(args: list[str] | None = None) -> int:
    argv = list(sys.argv if args is None else args)
    split = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    opts = _parser().parse_args(argv[1:split])
    if not 1 <= opts.walkers <= 100:
        print(f"{PROG}: error: --walkers = {opts.walkers} is out of range: must be 1..100",
              file=sys.stderr)
        return 2
    for name in ("rate", "real_time_factor", "duration"):
        value = getattr(opts, name)
        if value is not None and not value >= 0.0:
            print(f"{PROG}: error: --{name.replace('_', '-')} = {value} must be >= 0",
                  file=sys.stderr)
            return 2
    overrides = []
    if opts.rate is not None:
        overrides.append(Parameter("publish_rate", value=float(opts.rate)))
    if opts.real_time_factor is not None:
        overrides.append(Parameter("real_time_factor", value=float(opts.real_time_factor)))
    walkers: list[FleetWalker] = []

    def walker(i: int):
        def make() -> FleetWalker:
            walkers.append(FleetWalker(namespace=f"{opts.prefix}{i}",
                                       parameter_overrides=overrides))
            return walkers[-1]
        return make

    def fleet() -> FleetNode:
        rate = max(float(w.cfg["publish_rate"]) for w in walkers)
        return FleetNode(walkers, max(MIN_TICK, 1.0 / rate), opts.warmup, opts.duration)

    def report(nodes: list) -> None:
        node = nodes[-1] if nodes and isinstance(nodes[-1], FleetNode) else None
        if node is None or node.report is None:
            return
        text = json.dumps(node.report, indent=1)
        if opts.report is None:
            print(text)
        else:
            opts.report.write_text(text + "\n")

    factories = [walker(i + 1) for i in range(opts.walkers)] + [fleet]
    return run_nodes(factories, "bslip-simulator", [argv[0], *_walker_rules(argv[split:])],
                     on_finished=report, description=__doc__.split("\n\n")[0])


def _walker_rules(ros_args: list[str]) -> list[str]:
    """``ros_args`` with ``-p bslip_simulator:name:=value`` moved into a ``/**/bslip_simulator``
    params file (rcl would match them only in the root namespace, and every walker of the
    fleet has its own), as the executables do for a namespaced node."""
    fake_ns = ["--ros-args", "-r", "__ns:=/fleet"]  # (only to ask for the move)
    args, text = namespaced_node_params([*ros_args, *fake_ns], ["bslip_simulator"])
    return args[:-len(fake_ns)] + generated_params_file(text, "bslip_fleet_params_")


if __name__ == "__main__":
    sys.exit(main())
