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
where there is space). Without space, :class:`NoSpaceError` says so, and where (bytes or
inodes); the partial output is removed.

Safe at every step, for any path form (``.``, ``BAG/``, relative): the new bag is written
into ``BAG/.reindex/`` (``--output``: ``DIR/.reindex-<name>/``), a leftover there of any kind
(directory, file, symlink: never followed) is removed first; then the original ``.mcap`` is
hard-linked to its backup name (both names exist), the new file atomically *replaces* it
(``os.replace``), then metadata.yaml, then the work directory is removed. The bag directory
holds exactly one ``.mcap`` at every instant, so a kill at any step leaves a bag that a
rerun repairs (tested with kills injected at each step: ``BSLIP_REINDEX_KILL_AT``). A
backup already linked to the same file is reused, not duplicated. A bag whose recorder is
still running (it holds the ``.mcap``'s lock: :func:`~bslip_ros.bags.recorder.
bag_is_being_recorded`) is refused; reindex holds the same lock while it works.

Checked before anything is written: valid topic names, message types of the form
``pkg/msg/Name``; a type this installation does not know is rebuilt from the schema stored
in the bag (its ``ros2msg`` definition), or refused with one line if that does not parse.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import shutil
import signal
from dataclasses import dataclass
from pathlib import Path

from bslip_ros.bags.integrity import BagFileError, McapScan, find_mcap, scan_mcap
from bslip_ros.bags.recorder import (
    TYPESTORE,
    WALKER_INFO_TOPIC,
    BagExistsError,
    BagRecorder,
    StorageError,
    describe_os_error,
    inodes_exhausted,
)
from bslip_ros.bags.topics import topic_name_problem, type_name_problem
from bslip_ros.bounded_io import BoundedReadError, open_regular

#: environment variable naming a step at which reindex kills itself with SIGKILL (tests of
#: the crash safety only): writing, written, renamed, linked, replaced, metadata,
#: output-written
KILL_AT_ENV = "BSLIP_REINDEX_KILL_AT"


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
    #: False: the bag was intact and its metadata.yaml agreed, nothing was rewritten
    rewritten: bool = True

    def summary(self) -> str:
        total = sum(self.counts.values())
        state = "complete" if self.was_complete else f"damaged ({self.stop_reason})"
        lines = [f"{self.bag}: {total} messages recovered, source file {state}"]
        if not self.rewritten:
            lines[0] = (f"{self.bag}: intact, {total} messages, metadata.yaml agrees with the "
                        ".mcap: nothing to rebuild")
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


def _kill_point(step: str) -> None:
    """SIGKILL this process at ``step`` if :data:`KILL_AT_ENV` names it (crash tests)."""
    if os.environ.get(KILL_AT_ENV) == step:
        os.kill(os.getpid(), signal.SIGKILL)


def _remove(path: Path) -> None:
    """Remove whatever ``path`` is (a symlink is unlinked, never followed)."""
    if os.path.islink(path) or (os.path.lexists(path) and not os.path.isdir(path)):
        os.unlink(path)
    elif os.path.isdir(path):
        shutil.rmtree(path)


def _typestore_for(scan: McapScan):  # noqa: ANN202
    """TYPESTORE, or a copy extended by the bag's own schemas of the types it lacks."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    missing = {}
    for cid in scan.channels:
        topic, msgtype = scan.topic_of(cid)
        problem = topic_name_problem(topic)
        if problem is not None:
            raise ReindexError(f"{scan.path}: topic {topic[:80]!r} is not a valid ROS 2 topic "
                               f"name: it {problem}")
        problem = type_name_problem(msgtype)
        if problem is not None:
            raise ReindexError(f"{scan.path}: topic {topic}: {problem}")
        if msgtype not in TYPESTORE.fielddefs:
            missing[msgtype] = scan.channels[cid][1]
    if not missing:
        return TYPESTORE
    store = get_typestore(Stores.ROS2_JAZZY)
    for msgtype, sid in missing.items():
        encoding = scan.schemas.get(sid, ("", ""))[1]
        try:
            if encoding != "ros2msg":
                raise ValueError(f"schema encoding {encoding!r}, not ros2msg")
            text = scan.schema_data.get(sid, b"").decode("utf-8")
            store.register(get_types_from_msg(text, msgtype))
            if msgtype not in store.fielddefs:
                raise ValueError("the schema does not define it")
        except Exception as exc:  # noqa: BLE001 - rosbags' parser raises several types
            why = " ".join(str(exc).split())[:200] or type(exc).__name__
            raise ReindexError(f"{scan.path}: type {msgtype} is not installed and its schema "
                               f"in the bag cannot be used: {why}") from None
    return store


def _write_bag(target: Path, scan: McapScan, store) -> dict[str, int]:  # noqa: ANN001
    """Write the intact messages of ``scan`` (types from ``store``) into the new bag
    directory ``target``."""
    rec = BagRecorder(target, chunk_bytes=1 << 20)
    walker_json = None
    with rec:
        for cid in scan.channels:
            rec.add_topic(*scan.topic_of(cid), typestore=store)
        for i, (cid, t_ns, data) in enumerate(scan.messages):
            topic = scan.topic_of(cid)[0]
            rec.write(topic, t_ns, data)
            if topic == WALKER_INFO_TOPIC:
                walker_json = data
            if i == len(scan.messages) // 2:
                _kill_point("writing")
        if walker_json is not None:
            rec.set_custom_data("bslip.walker", _string_from_cdr(walker_json))
        rec.set_custom_data("bslip.reindexed", json.dumps({
            "source_complete": scan.complete, "problem": scan.problem(),
            "dropped_messages": scan.dropped_messages()}))
    return dict(rec.counts)


def _lock_source(mcap: Path, bag: Path):  # noqa: ANN202
    """The open source file, exclusively locked; refuses a bag that is being recorded."""
    try:
        f = open_regular(mcap, "MCAP file")
    except BoundedReadError as exc:
        raise ReindexError(str(exc)) from None
    except OSError as exc:
        raise ReindexError(f"{mcap}: cannot read: {describe_os_error(exc)}") from exc
    try:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.close()
        raise ReindexError(f"{bag}: the bag is being recorded (its recorder holds the lock "
                           f"of {mcap.name}) or reindexed by another process: stop the "
                           "recording first") from None
    return f


def _backup_link(mcap: Path) -> Path:
    """A hard link (a copy where links are not supported) of ``mcap`` named
    ``<name>.orig[N]``; an existing backup of the same file is reused."""
    n, backup = 0, mcap.with_name(mcap.name + ".orig")
    while os.path.lexists(backup):
        try:
            if os.path.samefile(backup, mcap):
                return backup
        except OSError:
            pass
        n += 1
        backup = mcap.with_name(f"{mcap.name}.orig{n}")
    try:
        os.link(mcap, backup)
    except OSError as exc:
        if exc.errno not in (errno.EPERM, errno.EXDEV, errno.EMLINK, errno.ENOTSUP):
            raise
        shutil.copy2(mcap, backup)
    return backup


def _no_space(exc: BaseException, out_dir: Path, mcap: Path) -> ReindexError:
    """The error for a failed write: NoSpaceError (bytes or inodes) or ReindexError."""
    cause = exc.__cause__ if isinstance(exc, StorageError) and exc.__cause__ else exc
    if isinstance(cause, OSError) and cause.errno in (errno.ENOSPC, errno.EDQUOT) \
            or "no space left" in str(exc) or "no free inode" in str(exc):
        if inodes_exhausted(out_dir):
            what = "no free inode left on the filesystem (every inode in use; the bag needs 3)"
        else:
            free = _free_bytes(out_dir)
            what = (f"no space left on device (needs about {mcap.stat().st_size / 1e6:.1f} "
                    f"MB, {'?' if free is None else f'{free / 1e6:.1f}'} MB free)")
        return NoSpaceError(f"{what} for the rebuilt bag in {out_dir}: free some space or "
                            "give --output DIR on a filesystem with room (the source is "
                            "unchanged)")
    return ReindexError(f"cannot write the rebuilt bag in {out_dir}: "
                        f"{describe_os_error(cause)}")


def _finish_intact(bag: Path, scan: McapScan) -> ReindexReport | None:
    """A bag whose .mcap is intact and whose metadata.yaml (or the one a killed run left in
    ``.reindex``) agrees with it needs no rewrite: move that metadata.yaml in, remove the
    work directory, report. None if a rewrite is needed."""
    from bslip_ros.bags.reader import BagReadError, metadata_problem, read_metadata

    work = bag / ".reindex"
    for where in (bag, work / bag.name):
        try:
            if os.path.islink(where / "metadata.yaml") or metadata_problem(
                    read_metadata(where), scan) is not None:
                continue
        except BagReadError:
            continue
        if where != bag:
            os.replace(where / "metadata.yaml", bag / "metadata.yaml")
        _remove(work)
        return ReindexReport(bag, scan.topic_counts(), True, "", None, rewritten=False)
    return None


def reindex_bag(bag: str | Path, output: str | Path | None = None) -> ReindexReport:
    """Rebuild ``bag``'s MCAP summary and metadata.yaml from the intact chunks of its ``.mcap``
    (in place, or into ``output/<bag name>``; module docstring)."""
    bag = Path(os.path.abspath(bag))  # '.', 'BAG/', 'a/../BAG': the directory's own name
    try:
        mcap = find_mcap(bag)
    except BagFileError as exc:
        raise ReindexError(str(exc)) from exc
    if mcap.parent != bag:
        raise ReindexError(f"{bag}: give the bag directory, not the .mcap file")
    source = _lock_source(mcap, bag)
    try:
        return _reindex(bag, mcap, output)
    finally:
        source.close()


def _reindex(bag: Path, mcap: Path, output: str | Path | None) -> ReindexReport:
    try:
        scan = scan_mcap(mcap, collect=True)
    except BagFileError as exc:
        raise ReindexError(str(exc)) from None
    except OSError as exc:
        raise ReindexError(f"{mcap}: cannot read: {describe_os_error(exc)}") from exc
    if not scan.messages:
        raise ReindexError(f"{mcap}: no readable MCAP records with a message to recover "
                           f"({scan.problem() or 'the file holds none'})")
    store = _typestore_for(scan)  # refuses bad names and unusable types before any write
    if output is None and scan.intact:
        done = _finish_intact(bag, scan)
        if done is not None:
            return done
    if output is not None:
        out_dir = Path(output)
        final = out_dir / bag.name
        if os.path.lexists(final):
            raise ReindexError(f"--output: {final} exists already")
        work = out_dir / f".reindex-{bag.name}"
    else:
        out_dir = bag
        work = bag / ".reindex"
    tmp_bag = work / bag.name  # rosbags names the .mcap after its directory
    try:
        _remove(work)  # a leftover of an interrupted run, whatever it is
        out_dir.mkdir(parents=True, exist_ok=True)
        work.mkdir()
        counts = _write_bag(tmp_bag, scan, store)
    except BaseException as exc:
        shutil.rmtree(work, ignore_errors=True)
        if not isinstance(exc, (StorageError, OSError)):
            raise
        if isinstance(exc, BagExistsError):
            raise ReindexError(str(exc)) from exc
        raise _no_space(exc, out_dir, mcap) from exc
    _kill_point("written")
    report = ReindexReport(tmp_bag, counts, scan.intact, scan.problem(), None,
                           len(scan.corrupt_chunks), scan.dropped_messages())
    if output is not None:
        _kill_point("output-written")
        os.rename(tmp_bag, final)
        shutil.rmtree(work)
        report.bag, report.source = final, mcap
        return report

    target = bag / f"{bag.name}.mcap"
    if mcap != target:  # e.g. a renamed bag directory: one atomic rename, still one .mcap
        os.rename(mcap, target)
        mcap = target
        _kill_point("renamed")
    backup = _backup_link(mcap)
    _kill_point("linked")
    os.replace(tmp_bag / f"{bag.name}.mcap", target)
    _kill_point("replaced")
    os.replace(tmp_bag / "metadata.yaml", bag / "metadata.yaml")
    _kill_point("metadata")
    shutil.rmtree(work)
    report.bag, report.backup = bag, backup
    return report


def _string_from_cdr(data: bytes) -> str:
    """The value of a CDR std_msgs/String (4-byte encapsulation, uint32 length incl. NUL)."""
    order = "little" if data[1] & 1 else "big"
    n = int.from_bytes(data[4:8], order)
    return bytes(data[8:8 + max(n - 1, 0)]).decode("utf-8", "replace")
