"""``bslip replay``, ``bslip analyze-bag`` and ``bslip bag-reindex``: working with recorded bags.

- ``replay BAG [--rate R] [--topics T ...] [--delay S]``: publish the bag's messages with their
  recorded timing scaled by R (R = 2: twice as fast), and ``/clock`` (rosgraph_msgs/Clock,
  RELIABLE, KEEP_LAST 5000; rclpy's best-effort /clock subscription matches it) at every
  recorded stamp, so nodes with ``use_sim_time`` follow the replayed run. A recorded
  ``/clock`` is not replayed (it is regenerated), nor ``/bslip/walker`` unless asked for with
  ``--topics``. Data topics: RELIABLE, KEEP_LAST 5000, with the live durability: VOLATILE (a
  subscriber that matches late misses the start, hence ``--wait-subscribers N``, which counts
  the replayed walker topics only (``/clock`` too with ``--wait-clock-subscribers M``), and
  ``--delay``), but
  TRANSIENT_LOCAL for ``leg{N}/swing`` and ``leg{N}/placement`` as live
  (:mod:`bslip_ros.nodes.topic_qos`) - or, when the bag holds them, with the QoS the
  recorded publishers offered (``offered_qos_profiles``: their reliability and durability,
  :func:`bslip_ros.nodes.bag_qos.replay_qos`); a namespaced walker's ``<ns>/clock`` is
  regenerated under its own name; before exiting it waits (<= 30 s) until every
  subscriber has acknowledged every message.
- ``analyze-bag BAG [--json] [--plot DIR] [--allow-corrupt] [--run N]``: offline gait report,
  no ROS graph (:func:`bslip_ros.bags.analysis.analyze`); PNGs of the top-view path and the
  leg forces. The .mcap is checked first (CRCs, structure, metadata.yaml against the file's
  own counts and types): a damaged bag exits 2 naming the corrupt chunk's offset, unless
  ``--allow-corrupt`` (then the intact chunks are analysed, and the report's ``integrity``
  says what was lost; nothing left of the walker's topics: exit 2). A bag holding several
  runs (time goes back: a restarted simulator) is refused unless ``--run N`` picks one.
- ``bag-reindex BAG [--output DIR]``: rebuild the MCAP summary and metadata.yaml of a bag
  whose recorder was killed or whose disk filled up, skipping corrupt chunks
  (:func:`bslip_ros.bags.reindex.reindex_bag`).

``replay`` refuses a damaged bag like ``analyze-bag``, and a bag with several runs; every
replayed topic must have a valid name and a message type of the installed message packages
(:mod:`bslip_ros.bags.topics`), the walker's topics their contract types. Every failure:
exit 2, one line.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from bslip_ros.cli.errors import UsageError
from bslip_ros.cli.jsonout import dumps
from bslip_ros.interfaces import CLOCK_TYPE

#: KEEP_LAST depth of the replay's publishers: its reliable writers' repair window (5 s of a
#: 1 kHz topic at --rate 1), as the simulator's ``qos_depth``
REPLAY_DEPTH = 5000


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("replay", help="publish a recorded bag with its timing and /clock")
    p.add_argument("bag", help="bag directory (metadata.yaml + .mcap)")
    p.add_argument("--rate", type=float, default=1.0,
                   help="time scale: 1 = recorded timing, 2 = twice as fast (> 0)")
    p.add_argument("--topics", nargs="+", default=None, metavar="TOPIC",
                   help="replay only these topics (full names or walker names like odom)")
    p.add_argument("--delay", type=float, default=1.0,
                   help="seconds to wait for subscribers before the first message (>= 0)")
    p.add_argument("--wait-subscribers", type=int, default=0, metavar="N",
                   help="first wait (up to 30 s) until every replayed walker topic has N "
                        "subscribers (/clock is not counted)")
    p.add_argument("--wait-clock-subscribers", type=int, default=None, metavar="M",
                   help="also wait for M subscribers on /clock (a use_sim_time node has "
                        "two: its time source and a recorder)")
    p.add_argument("--no-clock", action="store_true", help="do not publish /clock")
    p.set_defaults(func=cmd_replay)

    a = subparsers.add_parser("analyze-bag", help="offline gait analysis of a recorded bag")
    a.add_argument("bag", help="bag directory (metadata.yaml + .mcap)")
    a.add_argument("--json", action="store_true", help="print the report as JSON")
    a.add_argument("--plot", metavar="DIR", default=None,
                   help="write path_top_view.png and leg_forces.png into DIR")
    a.add_argument("--allow-corrupt", action="store_true",
                   help="analyse the intact chunks of a damaged or torn bag (default: refuse "
                        "it, exit 2, naming the corrupt chunk's offset)")
    a.add_argument("--run", type=int, default=None, metavar="N",
                   help="analyse run N (1 = first) of a bag that holds several runs (a "
                        "restarted simulator: time goes back)")
    a.set_defaults(func=cmd_analyze)

    r = subparsers.add_parser("bag-reindex",
                              help="rebuild metadata.yaml and the MCAP index after a crash, "
                                   "skipping corrupt chunks")
    r.add_argument("bag", help="bag directory")
    r.add_argument("--output", metavar="DIR", default=None,
                   help="write the rebuilt bag to DIR/<bag name> and leave the source as it "
                        "is (e.g. when the bag's disk is full)")
    r.set_defaults(func=cmd_reindex)


# ---------------------------------------------------------------------------------------------
def cmd_analyze(args: argparse.Namespace) -> int:
    _refuse_non_bag(Path(args.bag))
    from bslip_ros.bags.analysis import analyze, plot
    from bslip_ros.bags.reader import BagReadError, read_walker_bag

    try:
        bag = read_walker_bag(args.bag, allow_corrupt=args.allow_corrupt, run=args.run)
    except BagReadError as exc:
        raise UsageError(str(exc)) from exc
    try:
        report = analyze(bag)
    except Exception as exc:  # noqa: BLE001 - e.g. too little data left in a damaged bag
        text = " ".join(str(exc).split())
        raise UsageError(f"{args.bag}: cannot analyse the recorded data: "
                         f"{type(exc).__name__}: {text}") from exc
    from bslip_ros.bags.walk_log import read_walk_log

    try:  # who walked, the failure, refusals and holds: printed before the gait summary
        walk = read_walk_log(args.bag, bag.walker)
    except Exception as exc:  # noqa: BLE001 - the gait report stands without it
        walk = None
        report["walk_log_error"] = f"{type(exc).__name__}: {exc}"
    report["walk"] = None if walk is None else walk.summary()
    if args.plot:
        try:
            report["plots"] = plot(bag, args.plot)
        except OSError as exc:
            raise UsageError(f"--plot {args.plot}: cannot write the plots: "
                             f"{exc.strerror or exc}") from exc
    if args.json:
        print(dumps(report, indent=2))
    else:
        from bslip_ros.bags.walk_log import format_walk_log

        lines = format_walk_log(walk) if walk is not None else []
        print("\n".join([*lines, format_report(report)]))
    return 0


def _fmt(x: float | None, unit: str = "", digits: int = 6) -> str:
    return "n/a" if x is None else f"{x:.{digits}g}{unit}"


def format_report(r: dict) -> str:
    lines = [f"bag: {r['bag']}"]
    s = r["strides"]
    d = s["duration"]
    lines.append(f"strides: {s['n']}  duration mean {_fmt(d['mean'], ' s')} "
                 f"(std {_fmt(d['std'], ' s', 3)})")
    lines.append(_radius_line(r["radius"]))
    if r.get("heading_deg"):
        lat = r["lateral_deviation"]
        lines.append(f"heading change over {len(r['heading_deg']) - 1} strides: "
                     f"{_fmt(r['heading_deg'][-1], ' deg', 3)}; lateral deviation from the "
                     f"walking line (first stride's chord): final {_fmt(lat[-1], ' m', 3)}, "
                     f"largest {_fmt(max(abs(x) for x in lat), ' m', 3)}")
        wy = r.get("lateral_deviation_world_y") or []
        if wy:
            lines.append(f"lateral deviation from the world x axis (world y): first "
                         f"{_fmt(wy[0], ' m', 3)}, final {_fmt(wy[-1], ' m', 3)}, largest "
                         f"{_fmt(max(abs(x) for x in wy), ' m', 3)}")
    w = r["step_width"]
    lines.append(f"step width: mean {_fmt(w['mean'], ' m')} (std {_fmt(w['std'], ' m', 3)}, "
                 f"n = {w['n']})")
    pf = r["peak_force"]
    lines.append(f"peak force: leg1 {_fmt(pf['leg1'], ' N')}, leg2 {_fmt(pf['leg2'], ' N')}")
    e = r["energy"]
    if e is None:
        lines.append("energy: n/a (no odom or no recorded walker parameters)")
    else:
        lines.append(f"energy: initial {_fmt(e['initial'], ' J')}, "
                     f"drift {_fmt(e['drift'], ' J', 3)}"
                     f", max |E - E0| {_fmt(e['max_abs_deviation'], ' J', 3)} "
                     f"({_fmt(e['relative_max_abs_deviation'], '', 3)} relative)")
    events = r.get("disturbances") or []
    lines.append(f"disturbances: {len(events) or 'none'}"
                 + (" (a push changes the energy)" if any(d["kind"] == "push" for d in events)
                    else ""))
    for d in events:
        if d["kind"] == "push":
            lines.append(f"  push at {d['t']:.4f} s: dv = "
                         f"({', '.join(f'{c:.4g}' for c in d['dv'])}) m/s (world)")
        else:
            dh = "" if d["dh"] is None else f", dh = {d['dh'] * 1000:+.1f} mm"
            lines.append(f"  ground step at {d['t']:.4f} s: leg {d['leg']} on ground at "
                         f"{d['height']:.4f} m{dh}")
    for p in r.get("plots", []):
        lines.append(f"plot: {p}")
    lines.append(_loss_line(r.get("loss")))
    if r.get("run"):
        lines.append(f"run: {r['run']['n']} of {r['run']['of']} in the bag")
    if r.get("integrity"):
        i = r["integrity"]
        lost = "an unknown number of" if i["dropped_messages"] is None \
            else str(i["dropped_messages"])
        lines.append(f"integrity: damaged bag, {i['corrupt_chunks']} of {i['chunks']} chunks "
                     f"corrupt, {lost} messages lost ({i['problem']})")
    return "\n".join(lines)


def _loss_line(loss: dict | None) -> str:
    """Messages lost between the simulator and the recorder, in words."""
    if loss is None:
        return "loss: not checked (no simulator diagnostics in the bag)"
    checked = f"{len(loss['lost'])} topics checked against {loss['checkpoints']} simulator " \
              "diagnostics"
    if not loss["total"]:
        return f"loss: none ({checked})"
    worst = ", ".join(f"{t} {n}" for t, n in sorted(loss["lost"].items(), key=lambda x: -x[1])
                      if n)
    return f"loss: {loss['total']} messages LOST between simulator and recorder: {worst} " \
           f"({checked})"


def _radius_line(rad: dict | None) -> str:
    """The walking radius in words: straight below the noise threshold, else 1 / mean kappa."""
    if rad is None:
        return "walking radius: n/a (fewer than 2 stride poses)"
    noise = (f"stride-to-stride noise {_fmt(rad['curvature_noise'], ' 1/m', 2)}, "
             f"n = {rad['n_strides']}")
    if rad["straight"]:
        return (f"walking radius: straight (|κ| < {rad['straight_threshold']:.2g} 1/m; "
                f"mean κ {_fmt(rad['curvature_mean'], ' 1/m', 2)}, {noise})")
    turn = "left (CCW)" if rad["curvature_mean"] > 0 else "right (CW)"
    return (f"walking radius: {_fmt(rad['radius_of_mean_curvature'], ' m', 4)}, turning "
            f"{turn} (1 / mean κ; κ = {_fmt(rad['curvature_mean'], ' 1/m', 4)}, {noise})")


def _refuse_non_bag(path: Path) -> None:
    """A directory with neither metadata.yaml nor a .mcap file is not a bag: say so."""
    if path.is_dir() and not (path / "metadata.yaml").exists() and not any(path.glob("*.mcap")):
        raise UsageError(f"{path} is not a bag: no metadata.yaml and no .mcap file in it "
                         "(give the bag's directory, e.g. bags/<start time>)")


# ---------------------------------------------------------------------------------------------
def cmd_reindex(args: argparse.Namespace) -> int:
    from bslip_ros.bags.reindex import ReindexError, reindex_bag

    if not Path(args.bag).exists():
        raise UsageError(f"{args.bag}: no such bag")
    try:
        report = reindex_bag(args.bag, output=args.output)
    except ReindexError as exc:
        raise UsageError(str(exc)) from exc
    print(report.summary())
    if report.corrupt_chunks:  # rebuilt, but data was lost to corruption: say so, status 2
        n = "an unknown number of" if report.dropped is None else str(report.dropped)
        raise UsageError(f"{report.stop_reason}: skipped {report.corrupt_chunks} corrupt "
                         f"chunk(s), dropped {n} messages; the rebuilt bag holds the rest")
    return 0


# ---------------------------------------------------------------------------------------------
def _select(topics: list[str], wanted: list[str] | None) -> list[str]:
    if wanted is None:
        return topics
    chosen = []
    for w in wanted:
        hits = [t for t in topics if t == w or t.endswith("/" + w.lstrip("/"))]
        if not hits:
            raise UsageError(f"--topics: {w!r} is not in the bag (has: {', '.join(topics)})")
        chosen += [h for h in hits if h not in chosen]
    return chosen


def cmd_replay(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.rate) and args.rate > 0):
        raise UsageError(f"--rate = {args.rate} is out of range: must be a finite number > 0")
    if not (math.isfinite(args.delay) and args.delay >= 0):
        raise UsageError(f"--delay = {args.delay} is out of range: must be >= 0 s")
    if args.wait_subscribers < 0:
        raise UsageError(f"--wait-subscribers = {args.wait_subscribers} is out of range: "
                         "must be an integer >= 0")
    if args.wait_clock_subscribers is not None and args.wait_clock_subscribers < 0:
        raise UsageError(f"--wait-clock-subscribers = {args.wait_clock_subscribers} is out of "
                         "range: must be an integer >= 0")
    from bslip_ros.bags.reader import (
        BagReadError,
        check_bag,
        open_reader,
        refuse_without_metadata,
    )

    path = Path(args.bag)
    if not path.exists():
        raise UsageError(f"{path}: no such bag")
    try:
        refuse_without_metadata(path)
        scan = check_bag(path)
        reader = open_reader(path, scan)
        reader.open()
    except BagReadError as exc:
        raise UsageError(str(exc)) from exc
    except Exception as exc:  # noqa: BLE001 - rosbags raises several types
        raise UsageError(f"{path}: cannot open bag: {' '.join(str(exc).split())}") from exc
    try:
        chosen, classes = _replayed_topics(path, scan, reader, args)
        return _replay(reader, args, chosen, classes)
    finally:
        reader.close()


def _replayed_topics(path: Path, scan, reader, args: argparse.Namespace):  # noqa: ANN001, ANN202
    """(topics to replay, their message classes); UsageError for a bag with several runs or
    a chosen topic whose type is not installed or not its contract type."""
    from bslip_ros.bags.reader import runs_problem
    from bslip_ros.bags.topics import check_topics

    problem = runs_problem(path, scan, "replay would interleave them (messages are sent in "
                                       "time order)")
    if problem is not None:
        raise UsageError(problem)
    topics = sorted({c.topic for c in reader.connections if c.msgtype != CLOCK_TYPE})
    if args.topics is None:  # the recorder's own metadata topic is replayed only on request
        from bslip_ros.bags.recorder import WALKER_INFO_TOPIC

        topics = [t for t in topics if t != WALKER_INFO_TOPIC]
    chosen = set(_select(topics, args.topics))
    types = {c.topic: c.msgtype for c in reader.connections if c.topic in chosen}
    problem = check_topics(types)
    if problem is not None:
        raise UsageError(f"{path}: cannot replay: {problem}"
                         + ("; leave the topic out with --topics" if args.topics is None
                            else ""))
    return chosen, _message_classes(types)


def _message_classes(types: dict[str, str]) -> dict[str, type]:
    """topic -> rclpy message class of each (allow-listed: ``check_topics``) type."""
    import importlib

    classes = {}
    for topic, msgtype in types.items():
        pkg, kind, name = msgtype.split("/")
        try:
            classes[topic] = getattr(importlib.import_module(f"{pkg}.{kind}"), name)
        except (ImportError, AttributeError) as exc:
            raise UsageError(f"cannot replay {topic}: its type {msgtype} has no Python "
                             f"message class installed ({type(exc).__name__}); leave it out "
                             "with --topics") from None
    return classes


def _replay(reader, args: argparse.Namespace, chosen: set[str],  # noqa: ANN001
            classes: dict[str, type]) -> int:
    import rclpy
    from builtin_interfaces.msg import Time
    from rclpy.executors import ExternalShutdownException
    from rosgraph_msgs.msg import Clock

    from bslip_ros.nodes.bag_qos import replay_qos
    from bslip_ros.nodes.topic_qos import stream_qos, topic_qos

    conns = [c for c in reader.connections if c.topic in chosen]
    # a namespaced walker's bag has its own <ns>/clock: regenerated under that name
    clocks = sorted({c.topic for c in reader.connections if c.msgtype == CLOCK_TYPE})
    clock_topic = clocks[0] if len(clocks) == 1 else "/clock"

    rclpy.init(args=[sys.argv[0]])
    node = rclpy.create_node("bslip_replay")
    # KEEP_LAST REPLAY_DEPTH: a reliable writer can resend only what its history still holds;
    # each topic with the QoS its publishers offered when it was recorded (the bag's
    # offered_qos_profiles, as ros2 bag play), else its live QoS (topic_qos)
    pubs = {}
    for c in conns:
        if c.topic not in pubs:
            recorded = list(getattr(c.ext, "offered_qos_profiles", None) or ())
            pubs[c.topic] = node.create_publisher(
                classes[c.topic], c.topic,
                replay_qos(recorded, REPLAY_DEPTH, topic_qos(c.topic, REPLAY_DEPTH)))
    clock_pub = None if args.no_clock else node.create_publisher(Clock, clock_topic,
                                                                stream_qos(REPLAY_DEPTH))
    waited = dict(pubs) if clock_pub is None else {**pubs, clock_topic: clock_pub}
    count = 0
    try:
        wanted = {t: args.wait_subscribers for t in pubs}
        if clock_pub is not None and args.wait_clock_subscribers:
            wanted[clock_topic] = args.wait_clock_subscribers
        wanted = {t: n for t, n in wanted.items() if n > 0}
        if wanted:
            deadline = time.monotonic() + 30.0
            while True:
                missing = [t for t, n in wanted.items()
                           if waited[t].get_subscription_count() < n]
                if not missing or time.monotonic() > deadline:
                    break
                time.sleep(0.05)
            if missing:
                print("bslip replay: warning: after 30 s fewer subscribers than asked for on "
                      + ", ".join(f"{t} ({waited[t].get_subscription_count()} of "
                                  f"{wanted[t]})" for t in missing), file=sys.stderr)
        time.sleep(args.delay)
        wall0 = time.monotonic()
        t0 = None
        last_clock = None
        clock = Clock()
        for conn, t_ns, raw in reader.messages(connections=conns):
            if t0 is None:
                t0 = t_ns
            target = wall0 + (t_ns - t0) * 1e-9 / args.rate
            delay = target - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            if clock_pub is not None and t_ns != last_clock:
                clock.clock = Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)
                clock_pub.publish(clock)
                last_clock = t_ns
            pubs[conn.topic].publish(bytes(raw))
            count += 1
            if not rclpy.ok():
                break
        # a reliable writer that goes away drops what its readers have not acknowledged yet
        from rclpy.duration import Duration

        for pub in waited.values():  # /clock included
            pub.wait_for_all_acked(Duration(seconds=30.0))
    except (KeyboardInterrupt, ExternalShutdownException):
        print(f"bslip replay: interrupted after {count} messages", file=sys.stderr)
        return 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print(f"replayed {count} messages on {len(pubs)} topics from {args.bag} "
          f"(rate x{args.rate:g})")
    return 0
