"""Repair a bag: rebuild the MCAP summary and metadata.yaml from the intact chunks.

After ``kill -9`` (or a disk that filled up) the MCAP file has its header and every chunk
the recorder closed, but no data-end record, summary or footer, and the bag directory has no
metadata.yaml, so rosbags' Reader refuses it; a damaged file has chunks whose CRC fails.
:func:`reindex_bag` reads the file with our own checking reader
(:func:`bslip_ros.bags.integrity.scan_mcap`: record structure and CRCs), keeps the messages
of the intact chunks, skips the corrupt ones (and says how many messages they held, from
their message-index records), stops at a torn tail, and writes a complete bag from what was
read: a new ``.mcap`` (same messages, same order, same timestamps) and metadata.yaml with
the real per-topic counts, start time, duration and the Jazzy type hashes.

In place (default) the original file is kept next to the new one as ``<name>.mcap.orig``
(nothing that was on disk is thrown away); with ``output`` the repaired bag is written to a
new directory ``output/<bag name>`` and the source is not touched (for a full disk: write
where there is space). Without space, :class:`NoSpaceError` says so, and where; the partial
output is removed.
"""

from __future__ import annotations

import errno
import json
import shutil
from dataclasses import dataclass
from pathlib import Path

from bslip_ros.bags.integrity import BagFileError, McapScan, find_mcap, scan_mcap
from bslip_ros.bags.recorder import (
    WALKER_INFO_TOPIC,
    BagExistsError,
    BagRecorder,
    StorageError,
    describe_os_error,
)


class ReindexError(RuntimeError):
    """The bag directory holds no readable MCAP file, or the output cannot be written."""


class NoSpaceError(ReindexError):
    """No room for the rebuilt bag where it was to be written."""


@dataclass
class ReindexReport:
    bag: Path
    counts: dict[str, int]
    was_complete: bool
    stop_reason: str
    backup: Path | None
    #: chunks skipped because they are corrupt, and the messages they held (None: unknown)
    corrupt_chunks: int = 0
    dropped: int | None = 0
    source: Path | None = None

    def summary(self) -> str:
        total = sum(self.counts.values())
        state = "complete" if self.was_complete else f"damaged ({self.stop_reason})"
        lines = [f"{self.bag}: {total} messages recovered, source file {state}"]
        if self.corrupt_chunks:
            n = "an unknown number of" if self.dropped is None else str(self.dropped)
            lines.append(f"  skipped {self.corrupt_chunks} corrupt chunk(s): dropped {n} "
                         "messages")
        lines += [f"  {topic}: {n}" for topic, n in sorted(self.counts.items())]
        if self.backup is not None:
            lines.append(f"  original kept as {self.backup.name}")
        if self.source is not None:
            lines.append(f"  source {self.source} left untouched")
        return "\n".join(lines)


def _free_bytes(path: Path) -> int | None:
    try:
        return shutil.disk_usage(path).free
    except OSError:
        return None


def _write_bag(target: Path, scan: McapScan) -> dict[str, int]:
    """Write the intact messages of ``scan`` into the new bag directory ``target``."""
    rec = BagRecorder(target, chunk_bytes=1 << 20)
    walker_json = None
    with rec:
        for cid in scan.channels:
            rec.add_topic(*scan.topic_of(cid))
        for cid, t_ns, data in scan.messages:
            topic = scan.topic_of(cid)[0]
            rec.write(topic, t_ns, data)
            if topic == WALKER_INFO_TOPIC:
                walker_json = data
        if walker_json is not None:
            rec.set_custom_data("bslip.walker", _string_from_cdr(walker_json))
        rec.set_custom_data("bslip.reindexed", json.dumps({
            "source_complete": scan.complete, "problem": scan.problem(),
            "dropped_messages": scan.dropped_messages()}))
    return dict(rec.counts)


def reindex_bag(bag: str | Path, output: str | Path | None = None) -> ReindexReport:
    """Rebuild ``bag``'s MCAP summary and metadata.yaml from the intact chunks of its ``.mcap``
    (in place, or into ``output/<bag name>``; module docstring)."""
    bag = Path(bag)
    try:
        mcap = find_mcap(bag)
    except BagFileError as exc:
        raise ReindexError(str(exc)) from exc
    if mcap.parent != bag:
        raise ReindexError(f"{bag}: give the bag directory, not the .mcap file")
    try:
        scan = scan_mcap(mcap, collect=True)
    except OSError as exc:
        raise ReindexError(f"{mcap}: cannot read: {describe_os_error(exc)}") from exc
    if not scan.channels and not scan.messages:
        raise ReindexError(f"{mcap}: no readable MCAP records ({scan.problem() or 'empty'})")

    if output is not None:
        out_dir = Path(output)
        work = out_dir / bag.name
        if work.exists():
            raise ReindexError(f"--output: {work} exists already")
        tmp_bag = work
    else:
        out_dir = bag
        work = bag / ".reindex"
        if work.exists():
            shutil.rmtree(work)
        tmp_bag = work / bag.name  # rosbags names the .mcap after its directory
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        counts = _write_bag(tmp_bag, scan)
    except (StorageError, OSError) as exc:
        shutil.rmtree(work, ignore_errors=True)
        cause = exc.__cause__ if isinstance(exc, StorageError) else exc
        if isinstance(exc, BagExistsError):
            raise ReindexError(str(exc)) from exc
        if isinstance(cause, OSError) and cause.errno in (errno.ENOSPC, errno.EDQUOT) \
                or "no space left" in str(exc):
            free = _free_bytes(out_dir)
            raise NoSpaceError(
                f"no space left on device for the rebuilt bag in {out_dir} (needs about "
                f"{mcap.stat().st_size / 1e6:.1f} MB, "
                f"{'?' if free is None else f'{free / 1e6:.1f}'} MB free): free some space "
                "or give --output DIR on a filesystem with room (the source is unchanged)"
            ) from exc
        raise ReindexError(f"cannot write the rebuilt bag in {out_dir}: "
                           f"{describe_os_error(cause or exc)}") from exc
    report = ReindexReport(tmp_bag, counts, scan.intact, scan.problem(), None,
                           len(scan.corrupt_chunks), scan.dropped_messages())
    if output is not None:
        report.source = mcap
        return report

    backup = mcap.with_name(mcap.name + ".orig")
    n = 0
    while backup.exists():
        n += 1
        backup = mcap.with_name(f"{mcap.name}.orig{n}")
    mcap.rename(backup)
    (tmp_bag / f"{tmp_bag.name}.mcap").rename(bag / f"{bag.name}.mcap")
    (tmp_bag / "metadata.yaml").replace(bag / "metadata.yaml")
    shutil.rmtree(work)
    report.bag, report.backup = bag, backup
    return report


def _string_from_cdr(data: bytes) -> str:
    """The value of a CDR std_msgs/String (4-byte encapsulation, uint32 length incl. NUL)."""
    order = "little" if data[1] & 1 else "big"
    n = int.from_bytes(data[4:8], order)
    return bytes(data[8:8 + max(n - 1, 0)]).decode("utf-8", "replace")
