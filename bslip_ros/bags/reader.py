"""Read a recorded walker bag into NumPy arrays (offline: rosbags only, no ROS graph, no rclpy).

Topics are found by their relative walker name (``odom``, ``leg1/wrench``, ``stride`` ...) as
the suffix of the recorded name, so bags recorded in a namespace (``/robot1/odom``) work too.
Times are the bag timestamps (message header stamps, sim time) in seconds.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader

from bslip_ros.bags.integrity import BagFileError, McapScan, find_mcap, scan_mcap
from bslip_ros.bags.recorder import TYPESTORE, WALKER_INFO_TOPIC
from bslip_ros.interfaces import GROUND_STEP_APPLIED, PUSH_APPLIED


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
    #: each push applied: dv (n,3) [m/s, world] (``disturbance/push``)
    pushes: Series | None = None
    #: each touchdown on other ground: point (n,3) [m, world] (``disturbance/ground_step``)
    ground_steps: Series | None = None


def yaw_of(qx: np.ndarray, qy: np.ndarray, qz: np.ndarray, qw: np.ndarray) -> np.ndarray:
    """Rotation about world z [rad] of quaternions (x, y, z, w)."""
    return np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def _find(topics: dict[str, str], suffix: str) -> str | None:
    matches = [t for t in topics if t == suffix or t.endswith("/" + suffix)]
    return min(matches, key=len) if matches else None


def check_bag(path: Path) -> McapScan:
    """Check the bag's ``.mcap`` (chunk CRCs, data-section and summary CRCs, record structure:
    :func:`bslip_ros.bags.integrity.scan_mcap`) without keeping its messages."""
    try:
        mcap = find_mcap(path)
        return scan_mcap(mcap, collect=False)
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


def open_reader(path: Path) -> AnyReader:
    """An AnyReader on a bag directory whose .mcap passed :func:`check_bag`; a clear error
    if it did not or if metadata.yaml is missing."""
    if path.is_dir() and not (path / "metadata.yaml").exists():
        raise BagReadError(f"{path}: no metadata.yaml (recorder killed?): run "
                           f"'bslip bag-reindex {path}' first")
    refuse_damaged(path, check_bag(path))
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


def _rows_from_rosbags(path: Path) -> tuple[dict[str, str], dict[str, int], list]:
    """(topics, counts, [(topic, type, t_ns, raw)]) of the walker topics, read by rosbags."""
    reader = open_reader(path)
    try:
        return _read_rows(reader)
    except BagReadError:
        raise
    except Exception as exc:  # noqa: BLE001 - e.g. a metadata.yaml that names a wrong type
        raise BagReadError(f"{path}: cannot open bag: {_one_line(exc)}") from exc


def _read_rows(reader: AnyReader) -> tuple[dict[str, str], dict[str, int], list]:
    with reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        counts: dict[str, int] = {}
        for c in reader.connections:
            counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
        keep = _wanted_topics(topics)
        conns = [c for c in reader.connections if c.topic in keep]
        rows = [(c.topic, c.msgtype, t, raw) for c, t, raw in reader.messages(connections=conns)]
    return topics, counts, rows


def _rows_from_scan(path: Path) -> tuple[dict[str, str], dict[str, int], list]:
    """The same from the intact chunks of the .mcap (our own reader; a damaged bag)."""
    try:
        scan = scan_mcap(find_mcap(path), collect=True)
    except (BagFileError, OSError) as exc:
        raise BagReadError(f"{path}: cannot read: {exc}") from exc
    topics = {scan.topic_of(cid)[0]: scan.topic_of(cid)[1] for cid in scan.channels}
    keep = _wanted_topics(topics)
    counts = dict.fromkeys(topics, 0)
    rows = []
    for cid, t_ns, raw in scan.messages:
        topic, msgtype = scan.topic_of(cid)
        counts[topic] += 1
        if topic in keep:
            rows.append((topic, msgtype, t_ns, raw))
    return topics, counts, rows


def _wanted_topics(topics: dict[str, str]) -> dict[str, str]:
    """recorded topic -> key (``odom`` ... ``walker``) of the topics the analysis needs."""
    names = {key: _find(topics, key) for key in _WANTED}
    names["walker"] = WALKER_INFO_TOPIC if WALKER_INFO_TOPIC in topics else None
    return {v: k for k, v in names.items() if v is not None}


def read_walker_bag(path: str | Path, allow_corrupt: bool = False) -> WalkerBag:
    """Read the walker topics of the bag directory ``path``.

    The ``.mcap`` is checked first (:func:`check_bag`): a damaged or truncated file, or one
    whose message count differs from metadata.yaml's, raises :class:`BagReadError` naming
    the problem (e.g. ``corrupt chunk at offset 1234 (CRC mismatch)``), unless
    ``allow_corrupt``: then the messages of the intact chunks are read (also without
    metadata.yaml) and the report's ``counts`` are what was read.
    """
    path = Path(path)
    if not path.exists():
        raise BagReadError(f"{path}: no such bag")
    scan = check_bag(path)
    hint = "; 'bslip analyze-bag --allow-corrupt' analyses the intact chunks"
    no_meta = path.is_dir() and not (path / "metadata.yaml").exists()
    if allow_corrupt and (no_meta or not scan.intact):
        topics, counts, rows = _rows_from_scan(path)
    else:
        refuse_damaged(path, scan, hint)
        topics, counts, rows = _rows_from_rosbags(path)
        if sum(counts.values()) != scan.n_messages:
            raise BagReadError(f"{path}: metadata.yaml counts {sum(counts.values())} messages, "
                               f"the .mcap holds {scan.n_messages}: run 'bslip bag-reindex "
                               f"{path}'")
    keys = _wanted_topics(topics)
    wanted: dict[str, list] = {key: [] for key in keys.values()}
    for topic, msgtype, t_ns, raw in rows:
        try:
            msg = TYPESTORE.deserialize_cdr(raw, msgtype)
        except Exception as exc:  # noqa: BLE001 - a message that passed the CRCs but not CDR
            raise BagReadError(f"{path}: {topic} message at {t_ns} ns cannot be decoded as "
                               f"{msgtype}: {_one_line(exc)}") from exc
        wanted[keys[topic]].append((t_ns, msg))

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
        stride.values["yaw"] = yaw_of(q[:, 0], q[:, 1], q[:, 2], q[:, 3]) if len(q) \
            else np.zeros(0)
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
        stride=stride, walker=walker,
        pushes=series(PUSH_APPLIED, lambda m: {"dv": point(m.vector)}),
        ground_steps=series(GROUND_STEP_APPLIED, lambda m: {"point": point(m.point)}),
    )


def bag_summary(path: str | Path) -> dict:
    """Per-topic type and count from metadata.yaml (rosbags' Reader), for quick checks."""
    with Reader(Path(path)) as reader:
        return {c.topic: {"type": c.msgtype, "count": c.msgcount} for c in reader.connections}
