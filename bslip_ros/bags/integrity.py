"""Check an MCAP file record by record, CRCs included, and keep what is intact.

Our own reader of the MCAP format (https://mcap.dev/spec), independent of rosbags' and
mcap's: :func:`scan_mcap` walks the file from the magic to the footer and checks

- every record's opcode and length (a record may not run past the end of the file);
- every chunk: compression known, compressed size consistent, the decompressed records'
  size and CRC-32 (``uncompressed_crc``; 0 = not computed), every record inside it well formed,
  its messages on known channels and inside the chunk's [start, end] time range;
- the data-end record's ``data_section_crc`` (CRC-32 of everything before it) and the
  footer's ``summary_crc``; the summary's chunk count and message count against the data.

Messages come only from intact chunks. A damaged chunk is skipped (:attr:`McapScan.chunks`
says where and why, and how many messages its message-index records promised); after a
record whose length is broken the scan resumes at the next chunk listed in the summary's
chunk index if the summary is intact, else it stops there. A file that simply ends (the
recorder was killed or the disk filled up) is *truncated*, not corrupt.
"""

from __future__ import annotations

import mmap
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

MAGIC = b"\x89MCAP0\r\n"

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_STATISTICS, OP_DATA_END = 7, 8, 11, 15
_KNOWN_OPS = set(range(1, 16))

_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_REC = struct.Struct("<BQ")


class McapFormatError(ValueError):
    """A malformed record (the message says which field)."""


class BagFileError(ValueError):
    """No single readable ``.mcap`` file where a bag should be."""


def find_mcap(bag: str | Path) -> Path:
    """The single ``.mcap`` file of a bag directory (or ``bag`` itself if it is a file)."""
    bag = Path(bag)
    if bag.is_file():
        return bag
    if not bag.is_dir():
        raise BagFileError(f"{bag}: no such bag directory")
    files = sorted(bag.glob("*.mcap"))
    if len(files) != 1:
        raise BagFileError(f"{bag}: expected exactly one .mcap file, found {len(files)}")
    if not files[0].is_file():
        raise BagFileError(f"{files[0]}: is a directory, not an MCAP file")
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
    #: channel id -> (topic, schema id)
    channels: dict[int, tuple[str, int]] = field(default_factory=dict)
    #: (channel id, log_time ns, message bytes); only with ``collect=True``
    messages: list[tuple[int, int, bytes]] = field(default_factory=list)
    n_messages: int = 0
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
    if compression == "":
        return bytes(data)
    if compression == "zstd":
        try:
            import zstandard

            return zstandard.ZstdDecompressor().decompress(bytes(data), max_output_size=size)
        except ImportError:
            from backports import zstd  # rosbags' dependency

            return zstd.decompress(bytes(data))
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(bytes(data))
    raise McapFormatError(f"unknown compression {compression[:20]!r}")


def _schema(rec: _Buf, scan: McapScan) -> None:
    sid = rec.u16()
    name = rec.string()
    encoding = rec.string()
    rec.take(rec.u32())
    if sid == 0:
        raise McapFormatError("schema id 0")
    scan.schemas[sid] = (name, encoding)


def _channel(rec: _Buf, scan: McapScan) -> None:
    cid = rec.u16()
    sid = rec.u16()
    topic = rec.string()
    rec.string()  # message encoding
    rec.take(rec.u32())  # metadata map
    if sid not in scan.schemas and sid != 0:
        raise McapFormatError(f"channel {cid} names unknown schema {sid}")
    scan.channels[cid] = (topic, sid)


def _chunk(body: memoryview, scan: McapScan, collect: bool) -> int:
    """Check one chunk record's body; returns its message count (adds messages to ``scan``)."""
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
    while inner.pos < len(data):
        op, length = _REC.unpack(inner.take(9))
        part = _Buf(inner.take(length), f"record {op} in chunk")
        if op == OP_SCHEMA:
            _schema(part, scan)
        elif op == OP_CHANNEL:
            _channel(part, scan)
        elif op == OP_MESSAGE:
            cid, _seq, log_time, _pub = part.u16(), part.u32(), part.u64(), part.u64()
            if cid not in scan.channels:
                raise McapFormatError(f"message on unknown channel {cid}")
            if not start <= log_time <= end:
                raise McapFormatError(f"message time {log_time} outside the chunk's "
                                      f"[{start}, {end}]")
            messages.append((cid, log_time, bytes(part.rest())))
        else:
            raise McapFormatError(f"unexpected record opcode {op}")
    if messages and (min(m[1] for m in messages) != start or max(m[1] for m in messages) != end):
        raise McapFormatError("chunk start/end time does not match its messages")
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

    Raises ``OSError`` only for a file that cannot be opened (e.g. a directory); everything
    wrong inside the file is reported in the result."""
    path = Path(path)
    scan = McapScan(path)
    with open(path, "rb") as f:
        size = scan.size = f.seek(0, 2)
        if size == 0:
            scan.truncated_at = 0
            return scan
        mm = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
    try:
        _scan(mm, size, scan, collect)
    finally:
        mm.close()
    return scan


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
                _schema(_Buf(body, "schema"), scan)
            elif op == OP_CHANNEL:
                _channel(_Buf(body, "channel"), scan)
            elif op == OP_CHUNK and not in_summary:
                chunk = ChunkInfo(pos)
                promised = 0
                scan.chunks.append(chunk)
                try:
                    chunk.messages = _chunk(body, scan, collect)
                except (McapFormatError, zlib.error, struct.error, ValueError,
                        RuntimeError) as exc:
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
                if cid not in scan.channels:
                    raise McapFormatError(f"message on unknown channel {cid}")
                if collect:
                    scan.messages.append((cid, log_time, bytes(rec.rest())))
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
                statistics_count = _U64.unpack_from(body, 0)[0]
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
