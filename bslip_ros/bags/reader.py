"""Read a recorded walker bag into NumPy arrays (offline: rosbags only, no ROS graph, no rclpy).

Topics are found by their relative walker name (``odom``, ``leg1/wrench``, ``stride`` ...) as
the suffix of the recorded name, so bags recorded in a namespace (``/robot1/odom``) work too.
Times are the bag timestamps (message header stamps, sim time) in seconds.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader

from bslip_ros.bags.integrity import BagFileError, McapScan, find_mcap, scan_mcap
from bslip_ros.bags.loss import LossCounter, published_counts
from bslip_ros.bags.recorder import TYPESTORE, WALKER_INFO_TOPIC
from bslip_ros.bags.topics import check_topics, contract_type
from bslip_ros.bounded_io import BoundedReadError, load_yaml, read_limited
from bslip_ros.interfaces import GROUND_STEP_APPLIED, PUSH_APPLIED
from bslip_ros.results import yaw_from_quaternion


class BagReadError(RuntimeError):
    """The bag cannot be opened or lacks what an analysis needs."""


@dataclass
class Series:
    """Samples of one topic: ``t`` (n,) in s and one (n, k) array per named quantity."""

    t: np.ndarray
    values: dict[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t)


@dataclass
class WalkerBag:
    """The walker data of one bag.

    ``odom``: pos (n,3) [m, world], vel (n,3) [m/s, in the twist's frame], quat (n,4) xyzw.
    ``wrench[leg]``: force (n,3) [N] of leg on the CoM. ``touchdown[leg]``, ``takeoff[leg]``:
    point (n,3) [m, world]. ``stride``: pos (n,3), yaw (n,) [rad] at each stride start.
    ``walker``: the recorded walker parameters (JSON of /bslip/walker), or None.
    """

    path: Path
    topics: dict[str, str]  # recorded topic -> type
    counts: dict[str, int]
    odom: Series | None
    wrench: dict[int, Series]
    touchdown: dict[int, Series]
    takeoff: dict[int, Series]
    stride: Series | None
    walker: dict | None
    #: what was lost (``analyze-bag --allow-corrupt`` of a damaged bag), else None
    integrity: dict | None = None
    #: the run analysed (1 = first) of a bag holding ``runs`` > 1 runs, else None
    run: int | None = None
    runs: int = 1
    #: messages lost between the simulator and the recorder (:mod:`bslip_ros.bags.loss`)
    loss: dict | None = None
    #: each push applied: dv (n,3) [m/s, world] (``disturbance/push``)
    pushes: Series | None = None
    #: each touchdown on other ground: point (n,3) [m, world] (``disturbance/ground_step``)
    ground_steps: Series | None = None


def _find(topics: dict[str, str], suffix: str) -> str | None:
    matches = [t for t in topics if t == suffix or t.endswith("/" + suffix)]
    return min(matches, key=len) if matches else None


#: metadata.yaml larger than this is refused (one topic's entry is ~1 KB)
MAX_METADATA_BYTES = 4 << 20


@dataclass
class BagMetadata:
    """What metadata.yaml claims: topic -> (type, count), the total, the files it names."""

    topics: dict[str, tuple[str, int]]
    message_count: int
    files: list[str]
    file_counts: list[int]


def read_metadata(path: Path) -> BagMetadata:
    """metadata.yaml of the bag directory ``path``, read bounded (a regular file of at most
    :data:`MAX_METADATA_BYTES`, YAML alias limits: :mod:`bslip_ros.bounded_io`) and checked
    for form; :class:`BagReadError` (one line) otherwise."""
    meta = path / "metadata.yaml"
    try:
        text = read_limited(meta, MAX_METADATA_BYTES, "metadata.yaml").decode("utf-8")
        tree = load_yaml(text)
    except (OSError, BoundedReadError, UnicodeDecodeError, yaml.YAMLError) as exc:
        why = exc.strerror if isinstance(exc, OSError) else _one_line(exc)
        raise BagReadError(f"{path}: cannot open bag: metadata.yaml: {why}") from None

    def bad(where: str) -> BagReadError:
        return BagReadError(f"{path}: cannot open bag: metadata.yaml: {where} is missing or "
                            "malformed: run 'bslip bag-reindex' to rewrite it from the .mcap")

    info = tree.get("rosbag2_bagfile_information") if isinstance(tree, dict) else None
    if not isinstance(info, dict):
        raise bad("rosbag2_bagfile_information")

    def integer(value: object, where: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise bad(where)
        return value

    entries = info.get("topics_with_message_count")
    if not isinstance(entries, list):
        raise bad("topics_with_message_count")
    topics: dict[str, tuple[str, int]] = {}
    for i, entry in enumerate(entries):
        where = f"topics_with_message_count[{i}]"
        tm = entry.get("topic_metadata") if isinstance(entry, dict) else None
        if not isinstance(tm, dict) or not isinstance(tm.get("name"), str) \
                or not isinstance(tm.get("type"), str):
            raise bad(where + ".topic_metadata")
        count = integer(entry.get("message_count"), where + ".message_count")
        old = topics.get(tm["name"])
        topics[tm["name"]] = (tm["type"], count + (old[1] if old else 0))
    files = info.get("relative_file_paths")
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        raise bad("relative_file_paths")
    per_file = info.get("files", [])
    file_counts = [integer(f.get("message_count") if isinstance(f, dict) else None,
                           f"files[{i}].message_count")
                   for i, f in enumerate(per_file if isinstance(per_file, list) else [None])]
    return BagMetadata(topics, integer(info.get("message_count"), "message_count"), files,
                       file_counts)


def metadata_problem(meta: BagMetadata, scan: McapScan) -> str | None:
    """The differences (up to 3, one line) between metadata.yaml and the MCAP's own
    channels, schemas and message counts, or None if they agree."""
    diffs: list[str] = []
    if meta.files != [scan.path.name]:
        diffs.append(f"it names the file(s) {meta.files}, the bag holds {scan.path.name}")
    types, counts = scan.topic_types(), scan.topic_counts()
    for topic in sorted(set(meta.topics) | set(types)):
        if topic not in types:
            diffs.append(f"{topic} is not in the .mcap")
        elif topic not in meta.topics:
            if counts.get(topic):
                diffs.append(f"{topic} ({counts[topic]} messages in the .mcap) is missing")
        elif meta.topics[topic][0] != types[topic]:
            diffs.append(f"{topic} is declared {meta.topics[topic][0]}, the .mcap stores "
                         f"{types[topic]}")
        elif meta.topics[topic][1] != counts.get(topic, 0):
            diffs.append(f"{topic}: {meta.topics[topic][1]} messages declared, "
                         f"{counts.get(topic, 0)} in the .mcap")
    if meta.message_count != scan.n_messages:
        diffs.append(f"message_count {meta.message_count}, the .mcap holds {scan.n_messages}")
    if any(n != scan.n_messages for n in meta.file_counts):
        diffs.append(f"files[].message_count {meta.file_counts}, the .mcap holds "
                     f"{scan.n_messages}")
    if scan.statistics_count is not None and scan.statistics_count != scan.n_messages:
        diffs.append(f"the .mcap's summary counts {scan.statistics_count} messages")
    if not diffs:
        return None
    more = f" (and {len(diffs) - 3} more)" if len(diffs) > 3 else ""
    return (f"metadata.yaml disagrees with {scan.path.name}: {'; '.join(diffs[:3])}{more}")


def check_bag(path: Path, collect: bool = False) -> McapScan:
    """Check the bag's ``.mcap`` (chunk CRCs, data-section and summary CRCs, record structure:
    :func:`bslip_ros.bags.integrity.scan_mcap`); ``collect``: keep its intact messages."""
    try:
        mcap = find_mcap(path)
        return scan_mcap(mcap, collect=collect)
    except BagFileError as exc:
        if path.is_dir() and not (path / "metadata.yaml").exists() \
                and not any(path.glob("*.mcap")):
            raise BagReadError(f"{path} is not a bag: no metadata.yaml and no .mcap file "
                               "('bslip bag-reindex' repairs a bag that has its .mcap)") from exc
        raise BagReadError(f"{path}: cannot open bag: {exc}") from exc
    except OSError as exc:
        raise BagReadError(f"{path}: cannot open bag: {exc.strerror or exc}") from exc


def refuse_damaged(path: Path, scan: McapScan, allow_hint: str = "") -> None:
    """Raise :class:`BagReadError` naming the problem if the bag is not intact."""
    if scan.intact:
        return
    bad = len(scan.corrupt_chunks)
    intact = f" ({len(scan.chunks) - bad} of {len(scan.chunks)} chunks intact)"
    raise BagReadError(f"{path}: cannot open bag: {scan.path.name}: {scan.problem()}{intact}: "
                       f"run 'bslip bag-reindex {path}' to rebuild the bag from its intact "
                       f"chunks{allow_hint}")


def refuse_without_metadata(path: Path) -> None:
    """Raise :class:`BagReadError` if the bag directory has no metadata.yaml."""
    if path.is_dir() and not os.path.lexists(path / "metadata.yaml"):
        raise BagReadError(f"{path}: no metadata.yaml (recorder killed?): run "
                           f"'bslip bag-reindex {path}' first")


def refuse_inconsistent(path: Path, scan: McapScan) -> None:
    """Raise :class:`BagReadError` if metadata.yaml is missing, unreadable or disagrees with
    the intact ``scan`` of its .mcap (:func:`metadata_problem`)."""
    refuse_without_metadata(path)
    if not path.is_dir():
        return  # a bare .mcap: its own summary is all there is
    problem = metadata_problem(read_metadata(path), scan)
    if problem is not None:
        raise BagReadError(f"{path}: cannot open bag: {problem}: run 'bslip bag-reindex "
                           f"{path}' to rewrite it from the .mcap")


def run_topics(scan: McapScan) -> dict[int, int]:
    """channel id -> time resets of the walker's own topics (:func:`~bslip_ros.bags.topics.
    contract_type`: one publisher each, the simulator or the controller). Not run markers:
    ``diagnostics`` (several nodes, each with its own clock), the recorder's walker
    parameters, a user's extra topics."""
    return {cid: n for cid, n in scan.time_resets.items()
            if contract_type(scan.channels[cid][0]) is not None
            and not scan.channels[cid][0].endswith("/diagnostics")}


def runs_problem(path: Path, scan: McapScan, what: str) -> str | None:
    """A line saying the bag holds more than one run (time goes back on a topic), or None."""
    resets = run_topics(scan)
    if not resets:
        return None
    cid = max(resets, key=lambda c: (resets[c], -c))
    before, after = scan.first_reset[cid]
    return (f"{path}: the bag holds {resets[cid] + 1} runs: {scan.channels[cid][0]} goes back "
            f"in time from {before * 1e-9:.6f} s to {after * 1e-9:.6f} s (a restarted "
            f"simulator, or two recordings in one bag): {what}")


def check_bag_topics(path: Path, scan: McapScan, known_types: bool) -> None:
    """Refuse a bag whose topic names are invalid, whose types are malformed (or, with
    ``known_types``, not installed), or whose walker topics have the wrong type."""
    problem = check_topics(scan.topic_types(), known_types=known_types)
    if problem is not None:
        raise BagReadError(f"{path}: cannot use bag: {problem}")


def open_reader(path: Path, scan: McapScan | None = None) -> AnyReader:
    """An AnyReader on a bag directory whose .mcap passed :func:`check_bag` (``scan``: its
    result, if already made), whose metadata.yaml agrees with it and whose topic names are
    valid; a clear error if not."""
    refuse_without_metadata(path)
    scan = check_bag(path) if scan is None else scan
    refuse_damaged(path, scan)
    refuse_inconsistent(path, scan)
    problem = check_topics(scan.topic_types(), known_types=False, contract=False)
    if problem is not None:
        raise BagReadError(f"{path}: cannot use bag: {problem}")
    try:
        probe = AnyReader([path], default_typestore=TYPESTORE)
        probe.open()  # a corrupt metadata.yaml / .mcap fails here, not in the caller's `with`
        probe.close()
        return AnyReader([path], default_typestore=TYPESTORE)
    except Exception as exc:  # noqa: BLE001 - rosbags raises several types
        raise BagReadError(f"{path}: cannot open bag: {_one_line(exc)}") from exc


def _one_line(exc: BaseException) -> str:
    """An exception's text on one line (rosbags' YAML errors span several)."""
    return " ".join(str(exc).split()) or type(exc).__name__


#: relative walker topic names read by :func:`read_walker_bag`
_WANTED = ("odom", "leg1/wrench", "leg2/wrench", "leg1/touchdown", "leg2/touchdown",
           "leg1/takeoff", "leg2/takeoff", "stride", PUSH_APPLIED, GROUND_STEP_APPLIED)


def _wanted_topics(topics: dict[str, str]) -> dict[str, str]:
    """recorded topic -> key (``odom`` ... ``walker``) of the topics the analysis needs."""
    names = {key: _find(topics, key) for key in _WANTED}
    names["walker"] = WALKER_INFO_TOPIC if WALKER_INFO_TOPIC in topics else None
    return {v: k for k, v in names.items() if v is not None}


def _rows(scan: McapScan, keep: dict[str, str], run: int | None) -> list:
    """[(topic, type, t_ns, raw)] of the ``keep`` topics in file order; with ``run`` (1 =
    first) only each topic's messages of that run (its time resets counted in file order;
    a topic with fewer runs, e.g. the walker parameters, gives its last one)."""
    last: dict[int, int] = {}
    index: dict[int, int] = {}
    rows = []
    for cid, t_ns, raw in scan.messages:
        topic, msgtype = scan.topic_of(cid)
        if topic not in keep:
            continue
        if cid in last and t_ns < last[cid]:
            index[cid] = index.get(cid, 0) + 1
        last[cid] = t_ns
        if run is not None and min(run - 1, scan.time_resets.get(cid, 0)) != index.get(cid, 0):
            continue
        rows.append((topic, msgtype, t_ns, raw))
    return rows


def read_walker_bag(path: str | Path, allow_corrupt: bool = False,
                    run: int | None = None) -> WalkerBag:
    """Read the walker topics of the bag directory ``path``.

    The ``.mcap`` is checked first (:func:`check_bag`): a damaged or truncated file, or a
    metadata.yaml that disagrees with it (counts, types, files), raises
    :class:`BagReadError` naming the problem (e.g. ``corrupt chunk at offset 1234 (CRC
    mismatch)``), unless ``allow_corrupt``: then the messages of the intact chunks are read
    (also without metadata.yaml), the report's ``counts`` are what was read and
    :attr:`WalkerBag.integrity` says what was lost; a bag with no walker message left is
    refused. Topic names must be valid and the walker's topics of their contract types. A
    bag that holds several runs (time goes back: a restarted simulator) is refused unless
    ``run`` (1, 2, ...) selects one.
    """
    path = Path(path)
    if not path.exists():
        raise BagReadError(f"{path}: no such bag")
    scan = check_bag(path, collect=True)
    hint = "; 'bslip analyze-bag --allow-corrupt' analyses the intact chunks"
    if not (allow_corrupt and not scan.intact):
        refuse_damaged(path, scan, hint)
        if not allow_corrupt or os.path.lexists(path / "metadata.yaml") or not path.is_dir():
            refuse_inconsistent(path, scan)
    topics = scan.topic_types()
    keys = _wanted_topics(topics)
    problem = check_topics(topics, known_types=False) or check_topics(
        {t: topics[t] for t in keys}, known_types=True)
    if problem is not None:
        raise BagReadError(f"{path}: cannot analyse bag: {problem}")
    n_runs = 1 + max(run_topics(scan).values(), default=0)
    if run is None and n_runs > 1:
        raise BagReadError(runs_problem(path, scan, "analyse one with --run N (1 to "
                                                    f"{n_runs})"))
    if run is not None and not 1 <= run <= n_runs:
        raise BagReadError(f"--run = {run} is out of range: the bag holds {n_runs} run(s)")
    rows = _rows(scan, keys, run)
    loss = _loss(scan, run)
    counts = scan.topic_counts()
    integrity = None
    if not scan.intact:
        integrity = {"intact": False, "problem": scan.problem(), "chunks": len(scan.chunks),
                     "corrupt_chunks": len(scan.corrupt_chunks),
                     "dropped_messages": scan.dropped_messages(),
                     "unresolved_messages": scan.unresolved}
        if not any(keys[r[0]] != "walker" for r in rows):
            raise BagReadError(f"{path}: nothing to analyse: no walker message (odom, stride, "
                               f"leg wrenches ...) in the intact part of the bag "
                               f"({scan.n_messages} messages read; {scan.problem()})")
    wanted: dict[str, list] = {key: [] for key in keys.values()}
    for topic, msgtype, t_ns, raw in rows:
        try:
            msg = TYPESTORE.deserialize_cdr(raw, msgtype)
        except Exception as exc:  # noqa: BLE001 - a message that passed the CRCs but not CDR
            raise BagReadError(f"{path}: {topic} message at {t_ns} ns cannot be decoded as "
                               f"{msgtype}: {_one_line(exc)}") from exc
        wanted[keys[topic]].append((t_ns, msg))
    wanted = {k: sorted(v, key=lambda r: r[0]) if k != "walker" else v
              for k, v in wanted.items()}

    def series(key: str, extract) -> Series | None:  # noqa: ANN001
        rows = wanted.get(key)
        if rows is None:
            return None
        t = np.array([r[0] for r in rows], dtype=np.int64) * 1e-9
        vals: dict[str, list] = {}
        for _, msg in rows:
            for name, v in extract(msg).items():
                vals.setdefault(name, []).append(v)
        return Series(t, {k: np.asarray(v, dtype=float) for k, v in vals.items()})

    def point(p) -> list[float]:  # noqa: ANN001
        return [p.x, p.y, p.z]

    odom = series("odom", lambda m: {
        "pos": point(m.pose.pose.position), "vel": point(m.twist.twist.linear),
        "quat": [m.pose.pose.orientation.x, m.pose.pose.orientation.y,
                 m.pose.pose.orientation.z, m.pose.pose.orientation.w]})
    stride = series("stride", lambda m: {
        "pos": point(m.pose.position),
        "quat": [m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
                 m.pose.orientation.w]})
    if stride is not None:
        q = stride.values.get("quat", np.zeros((0, 4)))
        stride.values["yaw"] = (yaw_from_quaternion(q[:, 0], q[:, 1], q[:, 2], q[:, 3])
                                if len(q) else np.zeros(0))
        stride.values.setdefault("pos", np.zeros((0, 3)))
    walker = None
    if wanted.get("walker"):
        try:
            walker = json.loads(wanted["walker"][-1][1].data)
        except (ValueError, AttributeError):
            walker = None
    return WalkerBag(
        path=path, topics=topics, counts=counts, odom=odom,
        wrench={leg: s for leg in (1, 2)
                if (s := series(f"leg{leg}/wrench", lambda m: {"force": point(m.wrench.force)}))},
        touchdown={leg: s for leg in (1, 2)
                   if (s := series(f"leg{leg}/touchdown", lambda m: {"point": point(m.point)}))
                   is not None},
        takeoff={leg: s for leg in (1, 2)
                 if (s := series(f"leg{leg}/takeoff", lambda m: {"point": point(m.point)}))
                 is not None},
        stride=stride, walker=walker, integrity=integrity,
        run=run if n_runs > 1 else None, runs=n_runs, loss=loss,
        pushes=series(PUSH_APPLIED, lambda m: {"dv": point(m.vector)}),
        ground_steps=series(GROUND_STEP_APPLIED, lambda m: {"point": point(m.point)}),
    )


def _loss(scan: McapScan, run: int | None) -> dict | None:
    """Messages lost between the simulator and the recorder, from the simulator's counts in
    its recorded diagnostics (:mod:`bslip_ros.bags.loss`); None without such diagnostics."""
    topics = scan.topic_types()
    diag = _find(topics, "diagnostics")
    counter = LossCounter()
    for topic, msgtype, t_ns, raw in _rows(scan, {t: t for t in topics}, run):
        counter.message(topic, t_ns)
        if topic == diag:
            try:
                published = published_counts(TYPESTORE.deserialize_cdr(raw, msgtype))
            except Exception:  # noqa: BLE001 - a foreign message on diagnostics: no counts
                published = None
            if published:
                counter.checkpoint(published, t_ns)
    counter.finish()
    return counter.report() if counter.checkpoints else None


def bag_summary(path: str | Path) -> dict:
    """Per-topic type and count from metadata.yaml (rosbags' Reader), for quick checks."""
    with Reader(Path(path)) as reader:
        return {c.topic: {"type": c.msgtype, "count": c.msgcount} for c in reader.connections}
