"""A crash-tolerant rosbag2 (v9, MCAP) writer for pre-serialized CDR messages.

Built on ``rosbags.rosbag2.Writer(version=9, storage_plugin=StoragePlugin.MCAP)``; the only
change is the MCAP chunking: rosbags closes a chunk at 1 MiB, which at the walker's data rate
(~1 MB/s) would put about a second of data at risk of a ``kill -9``. :class:`BagRecorder` closes
a chunk when it holds ``chunk_bytes`` or when its oldest message is ``chunk_seconds`` (wall
clock) old, and flushes it to the file at once, so after a hard kill everything up to the last
closed chunk is on disk (``bslip bag-reindex`` then rebuilds the summary and metadata.yaml).

Bag timestamps are the messages' own header stamps (sim time), read from the CDR bytes
without deserializing (:func:`header_stamp_ns`).

Self-describing beyond the first chunk: rosbags writes each schema and channel record once,
into the chunk that is open when the topic is added (and again in the summary at close), so
one damaged byte in that chunk of a torn file left no definition of any topic. Before each
chunk, the schema and channel records of the channels it uses are written again as plain
records of the data section when they were not repeated within the last
:data:`REPEAT_DEFINITIONS_CHUNKS` chunks: a reader (``bslip bag-reindex``) then finds an intact
copy whatever single record is damaged (cost: < 1 % of the file at 1 kHz).

A recording bag is locked: the recorder holds an exclusive ``flock`` on its ``.mcap`` until it
closes (released by the kernel when the process dies, so a killed recorder leaves no lock);
:func:`bag_is_being_recorded` tests it (``bag-reindex`` refuses such a bag).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import functools
import os
import re
import shutil
import struct
import time
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.rosbag2.storage_mcap import McapWriter, write_channel, write_schema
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

#: Bag names: one path component of letters, digits, ``_ - . :``; never ``..``. Checked with
#: ``fullmatch`` (``$`` of ``match`` would accept a final newline, ``"nl\n"``).
_BAG_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.:-]*")

#: Longest accepted bag name (characters = bytes: the name is ASCII). The name is used twice in
#: a path, for the directory and for the ``.mcap`` inside it, and gets suffixes (``_12`` when
#: taken, ``.mcap.orig3`` from ``bag-reindex``): 128 keeps every file name well inside
#: NAME_MAX (255 bytes on ext4, tmpfs, xfs; 255 UTF-16 units on vfat) and the bag path short.
MAX_BAG_NAME = 128

#: How many suffixes (``_1`` ... ``_N``) :func:`create_bag` tries before giving up.
MAX_SUFFIX = 10_000

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

#: A chunk's schemas and channels are repeated before it unless written within this many
#: chunks (module docstring).
REPEAT_DEFINITIONS_CHUNKS = 16


class BagNameError(ValueError):
    """A bag name that would leave ``output_dir`` (``..``, ``/``) or is not a plain name."""


class StorageError(RuntimeError):
    """Writing the bag failed (disk full, I/O error, bag directory removed): the bag is
    stopped; :attr:`BagRecorder.failure` holds the reason."""


class BagExistsError(StorageError):
    """The bag directory exists already (:func:`create_bag` then tries the next suffix)."""


class _ClaimingWriter(Writer):
    """rosbags' Writer whose ``open`` claims the bag directory with one exclusive ``mkdir``
    (no ``parents``: a racing recorder gets FileExistsError, never a half-shared bag)."""

    def open(self) -> None:
        os.mkdir(self.path, 0o755)
        self.storage = self.STORAGE_PLUGINS[self.storage_plugin](self.path, self.compression_mode)

    def close(self) -> None:
        """rosbags' close, with its ``metadata.yaml.tmp`` created by us first (exclusive, no
        symlink followed): an entry planted there is removed, never written through."""
        tmp = self.metapath.with_suffix(".yaml.tmp")
        if os.path.lexists(tmp):
            if os.path.isdir(tmp) and not os.path.islink(tmp):
                shutil.rmtree(tmp)
            else:
                os.unlink(tmp)
        os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644))
        super().close()


def bag_is_being_recorded(mcap: str | Path) -> bool:
    """True if a live recorder holds the lock of the ``.mcap`` file ``mcap`` (module doc)."""
    try:
        fd = os.open(mcap, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return False
    finally:
        os.close(fd)
    return False


def check_bag_name(name: str) -> str:
    """Return ``name`` if it is a safe single directory name, else raise :class:`BagNameError`."""
    if not isinstance(name, str) or not name:
        raise BagNameError("bag_name must be a non-empty string")
    if len(name) > MAX_BAG_NAME:
        raise BagNameError(f"bag_name of {len(name)} characters is not allowed: at most "
                           f"{MAX_BAG_NAME} (the name is used for a directory and a file "
                           "inside it, plus suffixes)")
    if "/" in name or "\\" in name or ".." in name or not _BAG_NAME.fullmatch(name):
        raise BagNameError(
            f"bag_name {name!r} is not allowed: use one plain directory name of letters, digits "
            "and '_-.:' (no '/', no '..', no whitespace or control characters)"
        )
    return name


def default_bag_name(now: float | None = None) -> str:
    """The bag name for a recording started at ``now`` (UTC wall time), e.g. 2026-12-13T03-40-00."""
    return time.strftime("%Y-%m-%dT%H-%M-%S", time.gmtime(time.time() if now is None else now))


def _candidates(output_dir: str | Path, bag_name: str):  # noqa: ANN202
    """``output_dir/bag_name``, then ``bag_name_1`` ... (resolved ``output_dir``)."""
    check_bag_name(bag_name)
    root = Path(output_dir).expanduser().resolve()
    yield root, root / bag_name
    for n in range(1, MAX_SUFFIX + 1):
        yield root, root / f"{bag_name}_{n}"


def bag_directory(output_dir: str | Path, bag_name: str) -> Path:
    """The first free directory ``output_dir/bag_name`` (suffix ``_1``, ``_2`` ... if taken).

    Only a guess when other recorders may race for the name: :func:`create_bag` claims the
    directory atomically. Raises :class:`BagNameError` for unsafe names; the result is always
    inside ``output_dir``.
    """
    for root, path in _candidates(output_dir, bag_name):
        if not os.path.lexists(path):
            if path.resolve().parent != root:  # defence in depth (symlinks)
                raise BagNameError(f"bag_name {bag_name!r} resolves outside output_dir {root}")
            return path
    raise BagNameError(f"bag_name {bag_name!r}: {MAX_SUFFIX} suffixes taken in {output_dir}")


def create_bag(output_dir: str | Path, bag_name: str, min_free_bytes: int = 0,
               **kwargs: object) -> BagRecorder:
    """Create and open a new bag ``output_dir/bag_name`` (or the next free ``_N``) atomically.

    The directory is created with one exclusive ``mkdir`` (EEXIST: another recorder, or
    anything else, holds the name -> the next suffix), so recorders in several processes
    racing for one name each get their own bag and never fail because of the others.
    ``output_dir`` is created if missing. Raises :class:`BagNameError` for an unsafe name,
    :class:`StorageError` (with the OS reason) if the bag cannot be created or its
    filesystem has less than ``min_free_bytes`` free (a bag that would fail at once).
    ``kwargs`` go to :class:`BagRecorder`.
    """
    root = Path(output_dir).expanduser()
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StorageError(f"cannot create output_dir {str(output_dir)!r}: "
                           f"{describe_os_error(exc)}") from exc
    if min_free_bytes > 0:
        try:
            free = shutil.disk_usage(root).free
        except OSError:
            free = None
        if free is not None and free < min_free_bytes:
            raise StorageError(f"no space left on device: {free} bytes free in {root}, a bag "
                               f"needs at least {min_free_bytes}")
    for root_resolved, path in _candidates(root, bag_name):
        if os.path.lexists(path):
            continue
        if path.resolve().parent != root_resolved:  # defence in depth (symlinks)
            raise BagNameError(f"bag_name {bag_name!r} resolves outside output_dir "
                               f"{root_resolved}")
        try:
            return BagRecorder(path, **kwargs).open()
        except BagExistsError:  # taken since the check above: by another recorder
            continue
    raise StorageError(f"bag_name {bag_name!r}: {MAX_SUFFIX} suffixes taken in {output_dir}")


def inodes_exhausted(path: str | Path) -> bool:
    """True if the filesystem of ``path`` (or of its nearest existing parent) has no free
    inode: ENOSPC then means "no inode", not "no bytes"."""
    p = Path(path)
    while not os.path.exists(p) and p != p.parent:
        p = p.parent
    try:
        st = os.statvfs(p)
    except OSError:
        return False
    return st.f_files > 0 and st.f_favail == 0


def describe_os_error(exc: BaseException) -> str:
    """A short reason for a storage error: ``no space left on device`` for ENOSPC / EDQUOT
    (``no free inode left`` when the filesystem has bytes but no inode)."""
    where = f" ({exc.filename})" if isinstance(exc, OSError) and exc.filename else ""
    if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
        if exc.filename and inodes_exhausted(exc.filename):
            return f"no free inode left on the filesystem (every inode in use){where}"
        return f"no space left on device{where}"
    if isinstance(exc, OSError) and exc.strerror:
        return f"{exc.strerror.lower()}{where} [errno {exc.errno}]"
    return f"{type(exc).__name__}: {exc}"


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
    """rosbags' MCAP storage with a configurable chunk size, a flush after every chunk, and
    the CRCs rosbags leaves at 0 (= "not computed"): each chunk's ``uncompressed_crc``, the
    data-end record's ``data_section_crc`` and the footer's ``summary_crc`` (MCAP spec), so
    readers can tell a damaged bag from an intact one (:mod:`bslip_ros.bags.integrity`)."""

    def __init__(self, path: Path, compression, *, chunk_bytes: int) -> None:  # noqa: ANN001
        super().__init__(path, compression)
        self.chunk_bytes = chunk_bytes
        self.chunk_opened = 0.0  # wall (monotonic) time of the pending chunk's first message
        self.chunks_written = 0
        #: channel id -> chunks_written when its definition was last repeated before a chunk
        self.repeated: dict[int, int] = {}
        #: file offset after the last chunk (with its message indexes) pushed to the OS: the
        #: file is a readable (torn) MCAP up to here whatever happens later
        self.good_offset = self.bio.tell()

    def write(self, connection, timestamp: int, data: bytes | memoryview) -> None:  # noqa: ANN001
        if not self.chunk.msgs:
            self.chunk_opened = time.monotonic()
        super().write(connection, timestamp, data)
        if self.chunk.bio.tell() >= self.chunk_bytes:
            self.flush_chunk()

    def close_chunk(self) -> None:
        """rosbags' chunk record, then its ``uncompressed_crc`` (at byte 1 + 8 + 24 of the
        record: opcode, length, start/end time, uncompressed size) patched in."""
        self.repeat_definitions()
        crc = zlib.crc32(self.chunk.bio.getbuffer())
        start = self.bio.tell()
        super().close_chunk()
        end = self.bio.tell()
        self.bio.seek(start + 33)
        self.bio.write(crc.to_bytes(4, "little"))
        self.bio.seek(end)

    def repeat_definitions(self) -> None:
        """Write the schema and channel records of the pending chunk's channels as plain
        records before it, unless repeated within REPEAT_DEFINITIONS_CHUNKS chunks."""
        due = [c for c in self.channels if c.id in self.chunk.msgs
               and self.chunks_written - self.repeated.get(c.id, -REPEAT_DEFINITIONS_CHUNKS)
               >= REPEAT_DEFINITIONS_CHUNKS]
        names = {c.schema for c in due}
        for schema in self.schemas:
            if schema.name in names:
                write_schema(self.bio, schema)
        for channel in due:
            write_channel(self.bio, channel, self.schemas)
            self.repeated[channel.id] = self.chunks_written

    def flush_chunk(self) -> None:
        """Close the pending chunk (if it holds messages) and push it to the OS."""
        if self.chunk.msgs:
            self.close_chunk()
            self.bio.flush()
            self.chunks_written += 1
            self.good_offset = self.bio.tell()

    def chunk_age(self) -> float:
        """Wall seconds since the pending chunk got its first message (0 if empty)."""
        return time.monotonic() - self.chunk_opened if self.chunk.msgs else 0.0

    def close(self, version: int, metadata: str) -> None:
        super().close(version, metadata)
        seal_crcs(self.path)


def seal_crcs(path: Path) -> None:
    """Write ``data_section_crc`` and ``summary_crc`` into a complete MCAP file (both are
    CRC-32 of byte ranges fixed by the footer: the data section = file start up to the
    data-end record; the summary = summary start through the footer's offset fields)."""
    with open(path, "r+b") as f:
        size = f.seek(0, os.SEEK_END)
        f.seek(size - 8 - 29)  # footer record (opcode, length, 2 x u64, u32) + magic
        footer = f.read(29)
        if footer[0] != 0x02:
            raise StorageError(f"{path}: no MCAP footer to seal")
        summary_start = int.from_bytes(footer[9:17], "little")
        footer_pos = size - 8 - 29
        data_end_pos = (summary_start or footer_pos) - 13  # data-end: opcode, length, u32
        f.seek(0)
        crc = 0
        left = data_end_pos
        while left > 0:
            block = f.read(min(left, 1 << 20))
            crc = zlib.crc32(block, crc)
            left -= len(block)
        f.seek(data_end_pos)
        if f.read(1) != b"\x0f":
            raise StorageError(f"{path}: no MCAP data-end record at {data_end_pos}")
        f.seek(data_end_pos + 9)
        f.write(crc.to_bytes(4, "little"))
        start = summary_start or footer_pos
        f.seek(start)
        summary_crc = zlib.crc32(f.read(footer_pos + 25 - start))
        f.seek(footer_pos + 25)
        f.write(summary_crc.to_bytes(4, "little"))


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

    A storage failure (``OSError`` from any write: ENOSPC, EIO, ...; or the bag file gone,
    found by :meth:`tick`) stops the bag for good: :attr:`failure` gets the reason, the file
    is cut back to the end of the last complete chunk (what a ``kill -9`` would leave:
    readable by mcap's readers, repairable by ``bslip bag-reindex``), every handle is closed
    and :class:`StorageError` is raised; later calls raise it again at once.

    Args:
        path: the bag directory to create (must not exist; see :func:`create_bag`).
        chunk_bytes: close an MCAP chunk when it holds this many bytes.
        chunk_seconds: :meth:`tick` closes a chunk whose first message is older (wall s).
    """

    def __init__(self, path: str | Path, *, chunk_bytes: int = 128 * 1024,
                 chunk_seconds: float = 0.25) -> None:
        self.path = Path(path)
        self.chunk_bytes = int(chunk_bytes)
        self.chunk_seconds = float(chunk_seconds)
        try:
            self._writer = _ClaimingWriter(self.path, version=9,
                                           storage_plugin=StoragePlugin.MCAP)
        except WriterError as exc:  # the path exists
            raise BagExistsError(f"cannot create bag {self.path}: {exc}") from exc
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
        #: why the bag stopped (storage failure), or None
        self.failure: str | None = None
        self._inode: tuple[int, int] | None = None

    # -- lifecycle -----------------------------------------------------------------------------
    def open(self) -> BagRecorder:
        """Create the bag directory and the .mcap (header flushed to disk)."""
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._writer.open()  # an exclusive mkdir, then the .mcap with mode 'xb'
        except FileExistsError as exc:
            raise BagExistsError(f"cannot create bag {self.path}: it exists already") from exc
        except OSError as exc:
            reason = describe_os_error(exc)
            raise StorageError(f"cannot create bag directory {self.path}: {reason}") from exc
        try:
            storage = self._writer.storage
            storage.bio.flush()  # the MCAP header is on disk from the start
            fcntl.flock(storage.bio.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)  # "recording"
            st = os.fstat(storage.bio.fileno())
            self._inode = (st.st_dev, st.st_ino)
        except OSError as exc:  # e.g. no space for the header: remove the empty bag again
            reason = describe_os_error(exc)
            self._fail(reason)
            self.discard()
            raise StorageError(f"cannot create bag {self.path}: {reason}") from exc
        self.is_open = True
        return self

    def close(self) -> None:
        """Write the last chunk, the MCAP summary and metadata.yaml. Idempotent.

        Raises :class:`StorageError` if that fails (the bag is then left torn, see class doc).
        """
        if self.failure is not None:
            raise StorageError(self.failure)
        if self.is_open:
            storage = self._writer.storage
            self._chunks_before_close = storage.chunks_written + bool(storage.chunk.msgs)
            with self._guard():
                self._writer.close()
            self.is_open = False

    def discard(self) -> None:
        """Remove a bag that failed before holding any message (nothing of value in it)."""
        if not any(self.counts.values()):
            for p in (self.mcap_path, self.path / "metadata.yaml"):
                with contextlib.suppress(OSError, ValueError):
                    p.unlink()
            with contextlib.suppress(OSError, ValueError):
                self.path.rmdir()

    def __enter__(self) -> BagRecorder:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- failure handling ----------------------------------------------------------------------
    @contextlib.contextmanager
    def _guard(self):  # noqa: ANN202
        """Context: an OSError inside stops the bag (:meth:`_fail`) and becomes StorageError."""
        try:
            yield
        except OSError as exc:
            reason = f"writing {self.mcap_path.name} failed: {describe_os_error(exc)}"
            self._fail(reason)
            raise StorageError(reason) from exc

    def _fail(self, reason: str) -> None:
        """Stop the bag: cut the file back to the last complete chunk, close every handle."""
        if self.failure is None:
            self.failure = reason
        self.is_open = False
        storage = self._writer.storage
        bio = getattr(storage, "bio", None)
        if bio is None or bio.closed:
            return
        good = getattr(storage, "good_offset", None)
        with contextlib.suppress(OSError, ValueError):
            if good is not None:
                os.ftruncate(bio.fileno(), good)  # frees the partial chunk's blocks
        raw = getattr(bio, "raw", None)
        with contextlib.suppress(OSError, ValueError):
            (raw or bio).close()  # the raw file: no retry of a flush that cannot succeed
        with contextlib.suppress(OSError, ValueError):
            bio.close()
        meta = self.path / "metadata.yaml"
        with contextlib.suppress(OSError, ValueError):
            if meta.exists():  # a metadata.yaml cut short by the failure would mislead readers
                meta.unlink()

    def check_storage(self) -> None:
        """Raise :class:`StorageError` (and stop the bag) if the bag file was removed or
        replaced under the recorder (e.g. its directory deleted: writes would go nowhere)."""
        if not self.is_open or self._inode is None:
            return
        try:
            st = os.stat(self.mcap_path)
            same = (st.st_dev, st.st_ino) == self._inode
        except OSError:
            same = False
        if not same:
            reason = f"bag file {self.mcap_path} vanished (directory removed or replaced)"
            self._fail(reason)
            raise StorageError(reason)

    # -- content -------------------------------------------------------------------------------
    def set_custom_data(self, key: str, value: str) -> None:
        """A string stored in metadata.yaml's ``custom_data`` (lost on a hard kill)."""
        self._writer.set_custom_data(key, value)

    def add_topic(self, topic: str, msgtype: str, typestore=None,  # noqa: ANN001
                  offered_qos: Sequence = ()) -> None:
        """Register ``topic`` (absolute name) with ``msgtype`` (e.g. ``nav_msgs/msg/Odometry``),
        a type of ``typestore`` (default: :data:`TYPESTORE`); ``offered_qos``: the QoS its
        publishers offer (rosbags ``Qos``: metadata.yaml ``offered_qos_profiles``)."""
        if topic in self._connections:
            if self._types[topic] != msgtype:
                raise ValueError(f"topic {topic} already recorded as {self._types[topic]}")
            return
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=TYPESTORE if typestore is None else typestore,
            offered_qos_profiles=tuple(offered_qos))
        self._types[topic] = msgtype
        self.counts[topic] = 0

    def topic_type(self, topic: str) -> str:
        return self._types[topic]

    def write(self, topic: str, stamp_ns: int, data: bytes | memoryview) -> None:
        """Append one CDR message of a registered topic with bag timestamp ``stamp_ns``.

        Raises :class:`StorageError` if the bag has failed (now or before)."""
        if self.failure is not None:
            raise StorageError(self.failure)
        t0 = time.perf_counter()
        with self._guard():
            self._writer.write(self._connections[topic], int(stamp_ns), data)
        self.counts[topic] += 1
        self.stats.add(time.perf_counter() - t0)

    def tick(self) -> None:
        """Close the pending chunk if it is older than ``chunk_seconds``, and check that the
        bag file is still there (call periodically). Raises :class:`StorageError`."""
        if self.failure is not None:
            raise StorageError(self.failure)
        storage = self._writer.storage
        if self.is_open and storage is not None:
            self.check_storage()
            if storage.chunk_age() >= self.chunk_seconds:
                with self._guard():
                    storage.flush_chunk()

    @property
    def chunks_written(self) -> int:
        storage = self._writer.storage
        if storage is not None and hasattr(storage, "chunks_written"):
            return storage.chunks_written
        return self._chunks_before_close

    @property
    def mcap_path(self) -> Path:
        return self.path / f"{self.path.name}.mcap"

