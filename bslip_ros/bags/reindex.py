"""Repair a bag whose recorder was killed: rebuild the MCAP summary and metadata.yaml.

After ``kill -9`` the MCAP file has its header and every chunk the recorder closed, but no
data-end record, summary or footer, and the bag directory has no metadata.yaml, so rosbags'
Reader refuses it. :func:`reindex_bag` reads the file sequentially with mcap's tolerant
``StreamReader`` (an independent implementation), stops at the first incomplete record (the
chunk being written when the process died), and writes a complete bag from what was read:
a new ``.mcap`` (same messages, same order, same timestamps) and metadata.yaml with the real
per-topic counts, start time, duration and the Jazzy type hashes. The original file is kept
next to it as ``<name>.mcap.orig`` (nothing that was on disk is thrown away).
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from mcap.records import Channel, Footer, Message, Schema
from mcap.stream_reader import StreamReader

from bslip_ros.bags.recorder import WALKER_INFO_TOPIC, BagRecorder


class ReindexError(RuntimeError):
    """The bag directory holds no readable MCAP file."""


@dataclass
class ScanResult:
    """What a sequential scan of an MCAP file found (messages in file order)."""

    #: channel id -> (topic, type)
    topics: dict[int, tuple[str, str]] = field(default_factory=dict)
    #: (channel id, log_time ns, CDR bytes)
    messages: list[tuple[int, int, bytes]] = field(default_factory=list)
    complete: bool = False  # footer reached (the file was closed properly)
    stop_reason: str = ""


def find_mcap(bag: str | Path) -> Path:
    """The single ``.mcap`` file of a bag directory (or ``bag`` itself if it is a file)."""
    bag = Path(bag)
    if bag.is_file():
        return bag
    if not bag.is_dir():
        raise ReindexError(f"{bag}: no such bag directory")
    files = sorted(bag.glob("*.mcap"))
    if len(files) != 1:
        raise ReindexError(f"{bag}: expected exactly one .mcap file, found {len(files)}")
    return files[0]


def scan_mcap(path: str | Path) -> ScanResult:
    """Read every complete record of ``path``; a truncated tail ends the scan quietly."""
    result = ScanResult()
    schemas: dict[int, str] = {}
    with open(path, "rb") as f:
        reader = StreamReader(f, record_size_limit=1 << 30)
        try:
            for record in reader.records:
                if isinstance(record, Schema):
                    schemas[record.id] = record.name
                elif isinstance(record, Channel):
                    result.topics[record.id] = (record.topic, schemas.get(record.schema_id, ""))
                elif isinstance(record, Message):
                    result.messages.append((record.channel_id, record.log_time, record.data))
                elif isinstance(record, Footer):
                    result.complete = True
        except Exception as exc:  # noqa: BLE001 - any decoding error marks the truncated tail
            result.stop_reason = f"{type(exc).__name__} at byte {f.tell()}: {exc}".strip()
    return result


@dataclass
class ReindexReport:
    bag: Path
    counts: dict[str, int]
    was_complete: bool
    stop_reason: str
    backup: Path | None

    def summary(self) -> str:
        total = sum(self.counts.values())
        state = "complete" if self.was_complete else f"truncated ({self.stop_reason})"
        lines = [f"{self.bag}: {total} messages recovered, source file {state}"]
        lines += [f"  {topic}: {n}" for topic, n in sorted(self.counts.items())]
        if self.backup is not None:
            lines.append(f"  original kept as {self.backup.name}")
        return "\n".join(lines)


def reindex_bag(bag: str | Path) -> ReindexReport:
    """Rebuild ``bag``'s MCAP summary and metadata.yaml from the messages in its ``.mcap``."""
    bag = Path(bag)
    mcap = find_mcap(bag)
    if mcap.parent != bag:
        raise ReindexError(f"{bag}: give the bag directory, not the .mcap file")
    scan = scan_mcap(mcap)
    if not scan.topics and not scan.messages:
        raise ReindexError(f"{mcap}: no readable MCAP records ({scan.stop_reason or 'empty'})")

    work = bag / ".reindex"
    if work.exists():
        shutil.rmtree(work)
    work.mkdir()
    tmp_bag = work / bag.name  # rosbags names the .mcap after its directory
    rec = BagRecorder(tmp_bag, chunk_bytes=1 << 20)
    walker_json = None
    with rec:
        for topic, msgtype in scan.topics.values():
            rec.add_topic(topic, msgtype)
        for cid, t_ns, data in scan.messages:
            topic = scan.topics[cid][0]
            rec.write(topic, t_ns, data)
            if topic == WALKER_INFO_TOPIC:
                walker_json = data
        if walker_json is not None:
            rec.set_custom_data("bslip.walker", _string_from_cdr(walker_json))
        rec.set_custom_data("bslip.reindexed", json.dumps({
            "source_complete": scan.complete, "stop_reason": scan.stop_reason}))
    counts = dict(rec.counts)

    backup = mcap.with_name(mcap.name + ".orig")
    n = 0
    while backup.exists():
        n += 1
        backup = mcap.with_name(f"{mcap.name}.orig{n}")
    mcap.rename(backup)
    (tmp_bag / rec.mcap_path.name).rename(bag / f"{bag.name}.mcap")
    (tmp_bag / "metadata.yaml").replace(bag / "metadata.yaml")
    shutil.rmtree(work)
    return ReindexReport(bag, counts, scan.complete, scan.stop_reason, backup)


def _string_from_cdr(data: bytes) -> str:
    """The value of a CDR std_msgs/String (4-byte encapsulation, uint32 length incl. NUL)."""
    order = "little" if data[1] & 1 else "big"
    n = int.from_bytes(data[4:8], order)
    return bytes(data[8:8 + max(n - 1, 0)]).decode("utf-8", "replace")
