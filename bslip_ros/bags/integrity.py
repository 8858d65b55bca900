"""Check an MCAP file record by record, CRCs included, and keep what is intact.

Our own reader of the MCAP format (https://mcap.dev/spec), independent of rosbags' and
mcap's: :func:`scan_mcap` walks the file from the magic to the footer and checks

- every record's opcode and length (a record may not run past the end of the file);
- every chunk: compression known, compressed size consistent, the decompressed records'
  size and CRC-32 (``uncompressed_crc``; 0 = not computed), every record inside it well formed,
  its messages on known channels and inside the chunk's [start, end] time range;
- the data-end record's ``data_section_crc`` (CRC-32 of everything before it) and the
  footer's ``summary_crc``; the summary's chunk count and message count against the data.

Schema and channel records may appear anywhere: in a chunk, between chunks (our recorder
repeats them there, :mod:`bslip_ros.bags.recorder`) and in the summary. A message is
resolved to its channel after the whole file was read, so a chunk whose channel record was
in a damaged chunk is still read when any other copy of the record is intact; a channel id
defined twice differently is an error; a message whose channel no intact record defines is
counted in :attr:`McapScan.unresolved`.

Bounded: a chunk may declare at most :data:`MAX_CHUNK_BYTES` uncompressed bytes, and is
decompressed by a streaming decoder that stops at its declared size (a 65 KB zstd "bomb"
cannot inflate to gigabytes); a record outside chunks may be at most 256 MiB long.

Messages come only from intact chunks. A damaged chunk is skipped (:attr:`McapScan.chunks`
says where and why, and how many messages its message-index records promised); after a
record whose length is broken the scan resumes at the next chunk listed in the summary's
chunk index if the summary is intact, else it stops there. A file that simply ends (the
recorder was killed or the disk filled up) is *truncated*, not corrupt.
"""

from __future__ import annotations

import mmap
import os
import stat
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from bslip_ros.bounded_io import BoundedReadError, file_kind, open_regular

MAGIC = b"\x89MCAP0\r\n"

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_STATISTICS, OP_DATA_END = 7, 8, 11, 15
_KNOWN_OPS = set(range(1, 16))

_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_REC = struct.Struct("<BQ")

#: Largest uncompressed size [bytes] a chunk may declare (our recorder writes 128 KiB chunks,
#: ``bag-reindex`` 1 MiB, rosbags and rosbag2 about 1-4 MiB): a bound on the memory one chunk
#: can take, checked before decompressing.
MAX_CHUNK_BYTES = 64 << 20


class McapFormatError(ValueError):
    """A malformed record (the message says which field)."""


class BagFileError(ValueError):
    """No single readable ``.mcap`` file where a bag should be."""


def find_mcap(bag: str | Path) -> Path:
    """The single ``.mcap`` file of a bag directory (or ``bag`` itself if it is a file)."""
    bag = Path(bag)
    try:
        mode = os.stat(bag).st_mode
    except OSError:
        raise BagFileError(f"{bag}: no such bag directory") from None
    if stat.S_ISREG(mode):
        return bag
    if not stat.S_ISDIR(mode):
        raise BagFileError(f"{bag}: is {file_kind(mode)}, not a bag directory or an MCAP file")
    every = sorted(bag.glob("*.mcap"))
    files = [p for p in every if not p.name.startswith(".")] or every  # hidden: last resort
    if len(files) != 1:
        raise BagFileError(f"{bag}: expected exactly one .mcap file, found {len(files)}")
    try:
        mode = os.stat(files[0]).st_mode
    except OSError as exc:  # e.g. a dangling symlink
        raise BagFileError(f"{files[0]}: cannot open: {exc.strerror}") from None
    if not stat.S_ISREG(mode):
        raise BagFileError(f"{files[0]}: is {file_kind(mode)}, not an MCAP file")
    return files[0]


@dataclass
class ChunkInfo:
    """One chunk record: where it starts, how many messages it gave (or promised, if
    damaged: from its message-index records; None if unknown) and what is wrong with it."""

    offset: int
    messages: int | None = None
    error: str | None = None


@dataclass
class McapScan:
    """The result of :func:`scan_mcap` (messages in file order, from intact chunks only)."""

    path: Path
    size: int = 0
    profile: str = ""
    #: schema id -> (name, encoding)
    schemas: dict[int, tuple[str, str]] = field(default_factory=dict)
    #: schema id -> the schema's data (the message definition text for ``ros2msg``)
    schema_data: dict[int, bytes] = field(default_factory=dict)
    #: channel id -> (topic, schema id)
    channels: dict[int, tuple[str, int]] = field(default_factory=dict)
    #: (channel id, log_time ns, message bytes); only with ``collect=True``
    messages: list[tuple[int, int, bytes]] = field(default_factory=list)
    n_messages: int = 0
    #: messages per channel id (intact chunks and records outside chunks)
    channel_counts: dict[int, int] = field(default_factory=dict)
    #: per channel id: how often its log time went back in file order (a second run in
    #: the bag: a restarted simulator), and the first (earlier, later) such pair [ns]
    time_resets: dict[int, int] = field(default_factory=dict)
    first_reset: dict[int, tuple[int, int]] = field(default_factory=dict)
    #: messages on a channel that no intact record defines (dropped)
    unresolved: int = 0
    #: the statistics record's message count (None: no intact summary statistics)
    statistics_count: int | None = None
    chunks: list[ChunkInfo] = field(default_factory=list)
    #: problems outside chunks (bad magic, broken record, CRC of data section / summary)
    errors: list[str] = field(default_factory=list)
    #: offset where the file ends in the middle of a record (killed recorder), else None
    truncated_at: int | None = None
    complete: bool = False  # footer and closing magic found

    @property
    def corrupt_chunks(self) -> list[ChunkInfo]:
        return [c for c in self.chunks if c.error is not None]

    @property
    def intact(self) -> bool:
        """Nothing damaged and the file complete."""
        return self.complete and not self.errors and not self.corrupt_chunks

    @property
    def damaged(self) -> bool:
        """Corrupt data (not merely a torn tail)."""
        return bool(self.errors or self.corrupt_chunks)

    def dropped_messages(self) -> int | None:
        """Messages lost in corrupt chunks (None if a chunk's count is unknown)."""
        counts = [c.messages for c in self.corrupt_chunks]
        return None if None in counts else sum(counts)

    def problem(self) -> str:
        """One line naming the first problem ('' if intact), e.g. 'corrupt chunk at offset
        1234 (CRC mismatch) ...'."""
        parts = []
        bad = self.corrupt_chunks
        if bad:
            first = bad[0]
            more = f" and {len(bad) - 1} more" if len(bad) > 1 else ""
            parts.append(f"corrupt chunk at offset {first.offset} ({first.error}){more}")
        parts += self.errors[:2]
        if self.truncated_at is not None:
            parts.append(f"truncated at offset {self.truncated_at} (no footer: recorder "
                         "killed or disk full?)")
        elif not self.complete and not self.errors:
            parts.append("incomplete file (no footer)")
        return "; ".join(parts)

    def topic_of(self, channel_id: int) -> tuple[str, str]:
        """(topic, message type) of a channel."""
        topic, schema_id = self.channels[channel_id]
        return topic, self.schemas.get(schema_id, ("", ""))[0]

    def topic_counts(self) -> dict[str, int]:
        """Messages per topic (channels of one topic added up)."""
        out: dict[str, int] = {}
        for cid in self.channels:
            topic = self.channels[cid][0]
            out[topic] = out.get(topic, 0) + self.channel_counts.get(cid, 0)
        return out

    def topic_types(self) -> dict[str, str]:
        """topic -> message type (schema name) of every channel."""
        return dict(self.topic_of(cid) for cid in self.channels)

    def runs(self) -> int:
        """Runs in the file: 1 + the most time resets of any channel (0 without messages)."""
        if not self.n_messages:
            return 0
        return 1 + max(self.time_resets.values(), default=0)

    def _count(self, cid: int, log_time: int, last: dict[int, int]) -> None:
        self.channel_counts[cid] = self.channel_counts.get(cid, 0) + 1
        prev = last.get(cid)
        if prev is not None and log_time < prev:
            self.time_resets[cid] = self.time_resets.get(cid, 0) + 1
            self.first_reset.setdefault(cid, (prev, log_time))
        last[cid] = log_time


class _Buf:
    """Bounds-checked little-endian reads from a bytes-like object."""

    def __init__(self, data: bytes | memoryview, what: str) -> None:
        self.data = data
        self.pos = 0
        self.what = what

    def take(self, n: int) -> memoryview:
        if n < 0 or self.pos + n > len(self.data):
            raise McapFormatError(f"{self.what}: field runs past the end of the record")
        out = memoryview(self.data)[self.pos:self.pos + n]
        self.pos += n
        return out

    def u16(self) -> int:
        return _U16.unpack(self.take(2))[0]

    def u32(self) -> int:
        return _U32.unpack(self.take(4))[0]

    def u64(self) -> int:
        return _U64.unpack(self.take(8))[0]

    def string(self) -> str:
        try:
            return bytes(self.take(self.u32())).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise McapFormatError(f"{self.what}: string is not UTF-8") from exc

    def rest(self) -> memoryview:
        return self.take(len(self.data) - self.pos)


def _decompress(compression: str, data: memoryview, size: int) -> bytes:
    """The decompressed records, at most ``size + 1`` bytes produced (a longer output is the
    caller's size mismatch, never a memory blow-up)."""
    if size > MAX_CHUNK_BYTES:
        raise McapFormatError(f"uncompressed_size {size} above the limit of "
                              f"{MAX_CHUNK_BYTES >> 20} MiB per chunk")
    if compression == "":
        return bytes(data)
    if compression == "zstd":
        try:
            import zstandard

            with zstandard.ZstdDecompressor().stream_reader(bytes(data)) as r:
                return r.read(size + 1)
        except ImportError:
            from backports import zstd  # rosbags' dependency

            return zstd.ZstdDecompressor().decompress(bytes(data), max_length=size + 1)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.LZ4FrameDecompressor().decompress(bytes(data), max_length=size + 1)
    raise McapFormatError(f"unknown compression {compression[:20]!r}")


def _schema(rec: _Buf, data: dict[int, bytes]) -> tuple[int, tuple[str, str]]:
    """(id, (name, encoding)) of a schema record; its data goes into ``data``."""
    sid = rec.u16()
    name = rec.string()
    encoding = rec.string()
    text = bytes(rec.take(rec.u32()))
    if sid == 0:
        raise McapFormatError("schema id 0")
    data.setdefault(sid, text)
    return sid, (name, encoding)


def _channel(rec: _Buf) -> tuple[int, tuple[str, int]]:
    cid = rec.u16()
    sid = rec.u16()
    topic = rec.string()
    rec.string()  # message encoding
    rec.take(rec.u32())  # metadata map
    return cid, (topic, sid)


def _define(table: dict, key: int, value: tuple, what: str) -> None:
    """Add a schema / channel definition; a repeated one must be identical (MCAP spec)."""
    old = table.setdefault(key, value)
    if old != value:
        raise McapFormatError(f"{what} {key} defined twice differently ({old[0]!r}, "
                              f"{value[0]!r})")


def _chunk(body: memoryview, scan: McapScan, collect: bool, last: dict[int, int]) -> int:
    """Check one chunk record's body; returns its message count (adds its messages, schemas
    and channels to ``scan`` only if the whole chunk is intact)."""
    rec = _Buf(body, "chunk")
    start, end, usize, crc = rec.u64(), rec.u64(), rec.u64(), rec.u32()
    compression = rec.string()
    csize = rec.u64()
    if csize != len(body) - rec.pos:
        raise McapFormatError(f"records size {csize} does not match the record length")
    data = _decompress(compression, rec.take(csize), usize)
    if len(data) != usize:
        raise McapFormatError(f"decompressed size {len(data)} != uncompressed_size {usize}")
    if crc and zlib.crc32(data) != crc:
        raise McapFormatError("CRC mismatch")
    inner = _Buf(data, "chunk records")
    messages: list[tuple[int, int, bytes]] = []
    schemas: dict[int, tuple[str, str]] = dict(scan.schemas)
    schema_data: dict[int, bytes] = dict(scan.schema_data)
    channels: dict[int, tuple[str, int]] = dict(scan.channels)
    while inner.pos < len(data):
        op, length = _REC.unpack(inner.take(9))
        part = _Buf(inner.take(length), f"record {op} in chunk")
        if op == OP_SCHEMA:
            _define(schemas, *_schema(part, schema_data), "schema")
        elif op == OP_CHANNEL:
            _define(channels, *_channel(part), "channel")
        elif op == OP_MESSAGE:
            cid, _seq, log_time, _pub = part.u16(), part.u32(), part.u64(), part.u64()
            if not start <= log_time <= end:
                raise McapFormatError(f"message time {log_time} outside the chunk's "
                                      f"[{start}, {end}]")
            messages.append((cid, log_time, bytes(part.rest())))
        else:
            raise McapFormatError(f"unexpected record opcode {op}")
    if messages and (min(m[1] for m in messages) != start or max(m[1] for m in messages) != end):
        raise McapFormatError("chunk start/end time does not match its messages")
    scan.schemas.update(schemas)
    scan.schema_data.update(schema_data)
    scan.channels.update(channels)
    for cid, log_time, _ in messages:
        scan._count(cid, log_time, last)
    if collect:
        scan.messages += messages
    scan.n_messages += len(messages)
    return len(messages)


def _summary_chunks(mm: mmap.mmap | bytes, size: int) -> list[int] | None:
    """Chunk offsets from an intact summary (footer + summary CRC), or None."""
    if size < 8 + 37 or mm[size - 8:size] != MAGIC:
        return None
    fpos = size - 8 - 29
    op, length = _REC.unpack_from(mm, fpos)
    if op != OP_FOOTER or length != 20:
        return None
    summary_start, _, summary_crc = struct.unpack_from("<QQI", mm, fpos + 9)
    if not summary_start or summary_start > fpos:
        return None
    if summary_crc and zlib.crc32(mm[summary_start:fpos + 25]) != summary_crc:
        return None
    offsets = []
    pos = summary_start
    try:
        while pos < fpos:
            op, length = _REC.unpack_from(mm, pos)
            if op == OP_CHUNK_INDEX:
                offsets.append(_U64.unpack_from(mm, pos + 9 + 16)[0])
            pos += 9 + length
    except struct.error:
        return None
    return offsets


def scan_mcap(path: str | Path, collect: bool = True) -> McapScan:
    """Check ``path`` (module docstring); ``collect``: keep the intact messages.

    Raises ``OSError`` only for a file that cannot be opened, :class:`BagFileError` for one
    that is not a regular file (a directory, FIFO, device: refused without blocking);
    everything wrong inside the file is reported in the result."""
    path = Path(path)
    scan = McapScan(path)
    try:
        f = open_regular(path, "MCAP file")
    except BoundedReadError as exc:
        raise BagFileError(str(exc)) from None
    with f:
        size = scan.size = f.seek(0, 2)
        if size == 0:
            scan.truncated_at = 0
            return scan
        mm = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
    try:
        _scan(mm, size, scan, collect)
    finally:
        mm.close()
    _resolve(scan, collect)
    return scan


def _resolve(scan: McapScan, collect: bool) -> None:
    """Drop (and count) the messages whose channel, or its schema, no intact record defines."""
    known = {cid for cid, (_, sid) in scan.channels.items() if sid == 0 or sid in scan.schemas}
    lost = {cid: n for cid, n in scan.channel_counts.items() if cid not in known}
    for cid in set(scan.channels) - known:
        del scan.channels[cid]
    if not lost:
        return
    scan.unresolved = sum(lost.values())
    scan.n_messages -= scan.unresolved
    for cid in lost:
        del scan.channel_counts[cid]
        scan.time_resets.pop(cid, None)
        scan.first_reset.pop(cid, None)
    if collect:
        scan.messages = [m for m in scan.messages if m[0] in known]
    scan.errors.append(f"{scan.unresolved} messages on channel(s) "
                       f"{', '.join(map(str, sorted(lost)))} that no intact channel or schema "
                       "record defines")


def _scan(mm: mmap.mmap, size: int, scan: McapScan, collect: bool) -> None:  # noqa: C901
    if mm[:8] != MAGIC[:len(mm[:8])]:
        scan.errors.append("not an MCAP file (bad magic at offset 0)")
        return
    if size < 8:
        scan.truncated_at = size
        return
    has_end = size >= 8 + 37 and mm[size - 8:size] == MAGIC
    resume: list[int] | None = None  # chunk offsets from the summary, once needed
    pos = 8
    chunk: ChunkInfo | None = None  # the last chunk (its message indexes follow it)
    promised = 0
    in_summary = False
    summary_chunks = 0
    statistics_count: int | None = None
    last: dict[int, int] = {}  # channel id -> last log time (file order)
    while pos < size:
        if pos + 9 > size:
            scan.truncated_at = pos
            break
        op, length = _REC.unpack_from(mm, pos)
        end = pos + 9 + length
        if op not in _KNOWN_OPS or end > size or (op != OP_CHUNK and length > (1 << 28)):
            if end > size and op in _KNOWN_OPS and not has_end:
                scan.truncated_at = pos  # the torn tail of a killed recorder
                break
            why = (f"unknown opcode {op}" if op not in _KNOWN_OPS
                   else f"length {length} runs past the end of the file")
            scan.errors.append(f"corrupt record at offset {pos} ({why})")
            if resume is None:
                resume = _summary_chunks(mm, size) or []
            later = [o for o in resume if o > pos]
            if not later:
                return
            pos = later[0]
            continue
        body = memoryview(mm)[pos + 9:end]
        try:
            if op == OP_HEADER:
                if pos != 8:
                    raise McapFormatError("header record not at the start")
                scan.profile = _Buf(body, "header").string()
            elif op == OP_SCHEMA:
                _define(scan.schemas, *_schema(_Buf(body, "schema"), scan.schema_data),
                        "schema")
            elif op == OP_CHANNEL:
                _define(scan.channels, *_channel(_Buf(body, "channel")), "channel")
            elif op == OP_CHUNK and not in_summary:
                chunk = ChunkInfo(pos)
                promised = 0
                scan.chunks.append(chunk)
                try:
                    chunk.messages = _chunk(body, scan, collect, last)
                except (McapFormatError, zlib.error, struct.error, ValueError,
                        RuntimeError, MemoryError) as exc:
                    chunk.error = str(exc) or type(exc).__name__
                    chunk.messages = None
            elif op == OP_MESSAGE_INDEX:
                rec = _Buf(body, "message index")
                rec.u16()
                n = rec.u32()
                if n % 16 or n != len(body) - 6:
                    raise McapFormatError("message index size")
                promised += n // 16
                if chunk is not None and chunk.error is not None:
                    chunk.messages = promised
            elif op == OP_MESSAGE and not in_summary:
                rec = _Buf(body, "message")
                cid, _seq, log_time, _pub = rec.u16(), rec.u32(), rec.u64(), rec.u64()
                if collect:
                    scan.messages.append((cid, log_time, bytes(rec.rest())))
                scan._count(cid, log_time, last)
                scan.n_messages += 1
            elif op == OP_DATA_END:
                crc = _U32.unpack_from(body, 0)[0] if length >= 4 else 0
                # a corrupt chunk explains a mismatch; else the damage is outside the chunks
                if crc and not scan.corrupt_chunks and zlib.crc32(memoryview(mm)[:pos]) != crc:
                    scan.errors.append(f"data section CRC mismatch (data-end record at "
                                       f"offset {pos}): a record outside the chunks' contents "
                                       "is damaged")
                in_summary = True
            elif op == OP_CHUNK_INDEX:
                summary_chunks += 1
            elif op == OP_STATISTICS:
                statistics_count = scan.statistics_count = _U64.unpack_from(body, 0)[0]
            elif op == OP_FOOTER:
                summary_start, _, summary_crc = struct.unpack_from("<QQI", body, 0)
                start = summary_start or pos
                if summary_crc and zlib.crc32(memoryview(mm)[start:pos + 25]) != summary_crc:
                    scan.errors.append(f"summary CRC mismatch (footer at offset {pos})")
                if end + 8 == size and mm[end:size] == MAGIC:
                    scan.complete = True
                elif end + 8 > size:
                    scan.truncated_at = end
                else:
                    scan.errors.append(f"bad closing magic after the footer at offset {pos}")
                break
        except (McapFormatError, struct.error) as exc:
            scan.errors.append(f"corrupt record at offset {pos} (opcode {op}: {exc})")
        pos = end
    if scan.complete and not scan.errors:
        if summary_chunks != len(scan.chunks):
            scan.errors.append(f"summary lists {summary_chunks} chunks, the file has "
                               f"{len(scan.chunks)}")
        elif statistics_count is not None and not scan.corrupt_chunks \
                and statistics_count != scan.n_messages:
            scan.errors.append(f"summary counts {statistics_count} messages, the chunks hold "
                               f"{scan.n_messages}")
