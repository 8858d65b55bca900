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

from bslip_ros.bags.recorder import TYPESTORE, WALKER_INFO_TOPIC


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


def yaw_of(qx: np.ndarray, qy: np.ndarray, qz: np.ndarray, qw: np.ndarray) -> np.ndarray:
    """Rotation about world z [rad] of quaternions (x, y, z, w)."""
    return np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def _find(topics: dict[str, str], suffix: str) -> str | None:
    matches = [t for t in topics if t == suffix or t.endswith("/" + suffix)]
    return min(matches, key=len) if matches else None


def open_reader(path: Path) -> AnyReader:
    """An AnyReader on a bag directory; a clear error if metadata.yaml is missing."""
    if path.is_dir() and not (path / "metadata.yaml").exists():
        raise BagReadError(f"{path}: no metadata.yaml (recorder killed?): run "
                           f"'bslip bag-reindex {path}' first")
    try:
        probe = AnyReader([path], default_typestore=TYPESTORE)
        probe.open()  # a corrupt metadata.yaml / .mcap fails here, not in the caller's `with`
        probe.close()
        return AnyReader([path], default_typestore=TYPESTORE)
    except Exception as exc:  # noqa: BLE001 - rosbags raises several types
        raise BagReadError(f"{path}: cannot open bag: {exc}") from exc


def read_walker_bag(path: str | Path) -> WalkerBag:
    """Read the walker topics of the bag directory ``path``."""
    path = Path(path)
    if not path.exists():
        raise BagReadError(f"{path}: no such bag")
    wanted: dict[str, list] = {}
    with open_reader(path) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        counts: dict[str, int] = {}
        for c in reader.connections:
            counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
        names = {key: _find(topics, key) for key in (
            "odom", "leg1/wrench", "leg2/wrench", "leg1/touchdown", "leg2/touchdown",
            "leg1/takeoff", "leg2/takeoff", "stride")}
        names["walker"] = WALKER_INFO_TOPIC if WALKER_INFO_TOPIC in topics else None
        by_topic = {v: k for k, v in names.items() if v is not None}
        conns = [c for c in reader.connections if c.topic in by_topic]
        for key in by_topic.values():
            wanted[key] = []
        for conn, t_ns, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            key = by_topic[conn.topic]
            wanted[key].append((t_ns, msg))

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
    )


def bag_summary(path: str | Path) -> dict:
    """Per-topic type and count from metadata.yaml (rosbags' Reader), for quick checks."""
    with Reader(Path(path)) as reader:
        return {c.topic: {"type": c.msgtype, "count": c.msgcount} for c in reader.connections}
