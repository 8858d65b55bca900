"""A crash-tolerant rosbag2 (v9, MCAP) writer for pre-serialized CDR messages.

Built on ``rosbags.rosbag2.Writer(version=9, storage_plugin=StoragePlugin.MCAP)``; the only
change is the MCAP chunking: rosbags closes a chunk at 1 MiB, which at the walker's data rate
(~1 MB/s) would put about a second of data at risk of a ``kill -9``. :class:`BagRecorder` closes
a chunk when it holds ``chunk_bytes`` or when its oldest message is ``chunk_seconds`` (wall
clock) old, and flushes it to the file at once, so after a hard kill everything up to the last
closed chunk is on disk (``bslip bag-reindex`` then rebuilds the summary and metadata.yaml).

Bag timestamps are the messages' own header stamps (sim time), read from the CDR bytes
without deserializing (:func:`header_stamp_ns`).
"""

from __future__ import annotations

import functools
import re
import struct
import time
from dataclasses import dataclass, field
from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.typesys import Stores, get_typestore

from bslip_ros.interfaces import WALKER_TOPICS

#: The message types of the walker's topics (relative names of the simulator and controller;
#: ``/clock`` is absolute), from the contracts module. Used to subscribe without polling the
#: ROS graph.
WALKER_TOPIC_TYPES: dict[str, str] = dict(WALKER_TOPICS)

#: Topic (absolute) carrying the recorded walker's parameters as JSON (std_msgs/String); it is
#: written into the MCAP itself so that it survives a hard kill (metadata.yaml does not).
WALKER_INFO_TOPIC = "/bslip/walker"
WALKER_INFO_TYPE = "std_msgs/msg/String"

#: Bag names: one path component of letters, digits, ``_ - . :``; never ``..``.
_BAG_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.:-]*$")

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


class BagNameError(ValueError):
    """A bag name that would leave ``output_dir`` (``..``, ``/``) or is not a plain name."""


def check_bag_name(name: str) -> str:
    """Return ``name`` if it is a safe single directory name, else raise :class:`BagNameError`."""
    if not isinstance(name, str) or not name:
        raise BagNameError("bag_name must be a non-empty string")
    if "/" in name or "\\" in name or ".." in name or not _BAG_NAME.match(name):
        raise BagNameError(
            f"bag_name {name!r} is not allowed: use one plain directory name of letters, digits "
            "and '_-.:' (no '/', no '..')"
        )
    return name


def default_bag_name(now: float | None = None) -> str:
    """The bag name for a recording started at ``now`` (UTC wall time), e.g. 2026-12-13T03-40-00."""
    return time.strftime("%Y-%m-%dT%H-%M-%S", time.gmtime(time.time() if now is None else now))


def bag_directory(output_dir: str | Path, bag_name: str) -> Path:
    """The directory of a new bag ``output_dir/bag_name`` (suffix ``_1``, ``_2`` ... if taken).

    Raises :class:`BagNameError` for unsafe names; the result is always inside ``output_dir``.
    """
    check_bag_name(bag_name)
    root = Path(output_dir).expanduser().resolve()
    path = root / bag_name
    n = 0
    while path.exists():
        n += 1
        path = root / f"{bag_name}_{n}"
    if path.resolve().parent != root:  # defence in depth (symlinks)
        raise BagNameError(f"bag_name {bag_name!r} resolves outside output_dir {root}")
    return path


# ---------------------------------------------------------------------------------------------
# Stamps from CDR bytes
# ---------------------------------------------------------------------------------------------
_TIME_LE = struct.Struct("<iI")
_TIME_BE = struct.Struct(">iI")
_U32_LE = struct.Struct("<I")
_U32_BE = struct.Struct(">I")


@functools.cache
def stamp_layout(msgtype: str) -> str | None:
    """How to find the stamp of ``msgtype``: ``"header"`` (first field std_msgs/Header),
    ``"time"`` (first field builtin_interfaces/Time, e.g. rosgraph_msgs/Clock),
    ``"array-header"`` (first field a sequence of messages with a header, e.g. MarkerArray),
    or None (no stamp: the caller's fallback time is used)."""
    try:
        fields = TYPESTORE.fielddefs[msgtype][1]
    except KeyError:
        return None
    if not fields:
        return None
    _, ftype = fields[0]
    desc = ftype
    # rosbags field descriptors: (Nodetype, detail); NAME -> (type name), SEQUENCE -> ((NAME, t), n)
    kind = desc[0].name if hasattr(desc[0], "name") else str(desc[0])
    if kind == "NAME":
        name = desc[1]
        if name == "std_msgs/msg/Header":
            return "header"
        if name == "builtin_interfaces/msg/Time":
            return "time"
    elif kind == "SEQUENCE":
        inner = desc[1][0]
        ikind = inner[0].name if hasattr(inner[0], "name") else str(inner[0])
        if ikind == "NAME" and stamp_layout(inner[1]) == "header":
            return "array-header"
    return None


def header_stamp_ns(msgtype: str, data: bytes | memoryview) -> int | None:
    """The stamp (ns) of a CDR-serialized message, or None if it has none (or is malformed).

    CDR: 4-byte encapsulation header (byte 1: 0 = big, 1 = little endian), then the fields.
    """
    layout = stamp_layout(msgtype)
    if layout is None or len(data) < 12:
        return None
    little = data[1] & 1
    tfmt = _TIME_LE if little else _TIME_BE
    if layout in ("header", "time"):
        sec, nsec = tfmt.unpack_from(data, 4)
    else:  # array-header: uint32 length, then the first element's header
        (count,) = (_U32_LE if little else _U32_BE).unpack_from(data, 4)
        if count == 0 or len(data) < 16:
            return None
        sec, nsec = tfmt.unpack_from(data, 8)
    return sec * 1_000_000_000 + nsec


# ---------------------------------------------------------------------------------------------
# Writer with small, promptly flushed chunks
# ---------------------------------------------------------------------------------------------
class _SmallChunkMcapWriter(McapWriter):
    """rosbags' MCAP storage with a configurable chunk size and a flush after every chunk."""

    def __init__(self, path: Path, compression, *, chunk_bytes: int) -> None:  # noqa: ANN001
        super().__init__(path, compression)
        self.chunk_bytes = chunk_bytes
        self.chunk_opened = 0.0  # wall (monotonic) time of the pending chunk's first message
        self.chunks_written = 0

    def write(self, connection, timestamp: int, data: bytes | memoryview) -> None:  # noqa: ANN001
        if not self.chunk.msgs:
            self.chunk_opened = time.monotonic()
        super().write(connection, timestamp, data)
        if self.chunk.bio.tell() >= self.chunk_bytes:
            self.flush_chunk()

    def flush_chunk(self) -> None:
        """Close the pending chunk (if it holds messages) and push it to the OS."""
        if self.chunk.msgs:
            self.close_chunk()
            self.bio.flush()
            self.chunks_written += 1

    def chunk_age(self) -> float:
        """Wall seconds since the pending chunk got its first message (0 if empty)."""
        return time.monotonic() - self.chunk_opened if self.chunk.msgs else 0.0


@dataclass
class WriteStats:
    """Wall-clock cost of :meth:`BagRecorder.write` calls (seconds)."""

    n: int = 0
    total: float = 0.0
    max: float = 0.0
    samples: list[float] = field(default_factory=list)

    def add(self, dt: float) -> None:
        self.n += 1
        self.total += dt
        self.max = max(self.max, dt)
        if len(self.samples) < 200_000:
            self.samples.append(dt)


class BagRecorder:
    """Write pre-serialized CDR messages into a new rosbag2 v9 MCAP bag directory.

    Not thread-safe: call it from one thread (the analyzer writes from its executor thread).

    Args:
        path: the bag directory to create (must not exist; see :func:`bag_directory`).
        chunk_bytes: close an MCAP chunk when it holds this many bytes.
        chunk_seconds: :meth:`tick` closes a chunk whose first message is older (wall s).
    """

    def __init__(self, path: str | Path, *, chunk_bytes: int = 128 * 1024,
                 chunk_seconds: float = 0.25) -> None:
        self.path = Path(path)
        self.chunk_bytes = int(chunk_bytes)
        self.chunk_seconds = float(chunk_seconds)
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.STORAGE_PLUGINS = {  # instance attribute: only this writer is affected
            StoragePlugin.MCAP: functools.partial(_SmallChunkMcapWriter,
                                                  chunk_bytes=self.chunk_bytes),
        }
        self._connections: dict[str, object] = {}
        self._types: dict[str, str] = {}
        self.counts: dict[str, int] = {}
        self.stats = WriteStats()
        self.is_open = False
        self._chunks_before_close = 0

    # -- lifecycle -----------------------------------------------------------------------------
    def open(self) -> BagRecorder:
        self._writer.open()
        self._writer.storage.bio.flush()  # the MCAP header is on disk from the start
        self.is_open = True
        return self

    def close(self) -> None:
        """Write the last chunk, the MCAP summary and metadata.yaml. Idempotent."""
        if self.is_open:
            self.is_open = False
            storage = self._writer.storage
            self._chunks_before_close = storage.chunks_written + bool(storage.chunk.msgs)
            self._writer.close()

    def __enter__(self) -> BagRecorder:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- content -------------------------------------------------------------------------------
    def set_custom_data(self, key: str, value: str) -> None:
        """A string stored in metadata.yaml's ``custom_data`` (lost on a hard kill)."""
        self._writer.set_custom_data(key, value)

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Register ``topic`` (absolute name) with ``msgtype`` (e.g. ``nav_msgs/msg/Odometry``)."""
        if topic in self._connections:
            if self._types[topic] != msgtype:
                raise ValueError(f"topic {topic} already recorded as {self._types[topic]}")
            return
        self._connections[topic] = self._writer.add_connection(topic, msgtype,
                                                               typestore=TYPESTORE)
        self._types[topic] = msgtype
        self.counts[topic] = 0

    def topic_type(self, topic: str) -> str:
        return self._types[topic]

    def write(self, topic: str, stamp_ns: int, data: bytes | memoryview) -> None:
        """Append one CDR message of a registered topic with bag timestamp ``stamp_ns``."""
        t0 = time.perf_counter()
        self._writer.write(self._connections[topic], int(stamp_ns), data)
        self.counts[topic] += 1
        self.stats.add(time.perf_counter() - t0)

    def tick(self) -> None:
        """Close the pending chunk if it is older than ``chunk_seconds`` (call periodically)."""
        storage = self._writer.storage
        if self.is_open and storage is not None and storage.chunk_age() >= self.chunk_seconds:
            storage.flush_chunk()

    @property
    def chunks_written(self) -> int:
        storage = self._writer.storage
        return storage.chunks_written if storage is not None else self._chunks_before_close

    @property
    def mcap_path(self) -> Path:
        return self.path / f"{self.path.name}.mcap"
