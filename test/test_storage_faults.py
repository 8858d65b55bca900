"""A recorder that survives its storage (issue 14): full disk, I/O errors, a vanished bag.

Real small filesystems: a tmpfs of a few MB mounted for the test (needs root / CAP_SYS_ADMIN,
as in CI; skipped with the reason where ``mount`` is refused). I/O errors the kernel will not
produce on demand (EIO) are injected by a file wrapper around the recorder's real file.
Every bag left behind is read back with the mcap library (an independent reader) up to its
torn tail, and repaired with ``bslip bag-reindex`` where there is room.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from bag_checks import bslip, call_trigger, check_bag
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from mcap.records import Message
from mcap.stream_reader import StreamReader
from rclpy.serialization import serialize_message
from ros_helpers import node_output, spin_until, stop
from std_msgs.msg import String

from bslip_ros.bags.integrity import scan_mcap
from bslip_ros.bags.recorder import BagRecorder, StorageError, create_bag

REPO = Path(__file__).resolve().parents[1]
FAKE = [sys.executable, str(REPO / "test" / "fake_walker.py")]


@pytest.fixture
def small_fs(tmp_path):
    """``small_fs(megabytes) -> Path``: a fresh tmpfs of that size, unmounted at teardown."""
    mounted: list[Path] = []

    def _mount(megabytes: float) -> Path:
        where = tmp_path / f"fs{len(mounted)}"
        where.mkdir()
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={int(megabytes * 1024)}k",
                            "tmpfs", str(where)], capture_output=True, text=True)
        if r.returncode != 0:
            pytest.skip(f"cannot mount a small tmpfs here (needs root/CAP_SYS_ADMIN): "
                        f"{r.stderr.strip()}")
        mounted.append(where)
        return where

    yield _mount
    for where in mounted:
        subprocess.run(["umount", "-l", str(where)], capture_output=True)


def mcap_messages(path: Path) -> int:
    """Messages mcap's own stream reader finds before the torn tail (or the footer)."""
    n = 0
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, validate_crcs=True).records:
                n += isinstance(record, Message)
        except Exception:  # noqa: BLE001 - the torn tail: end of what is readable
            pass
    return n


def _fill(rec: BagRecorder, payload: int, limit: int = 200_000) -> tuple[int, StorageError]:
    """Write until the recorder fails; returns (messages accepted, the error)."""
    rec.add_topic("/data", "std_msgs/msg/String")
    msg = serialize_message(String(data="x" * payload))
    for i in range(limit):
        try:
            rec.write("/data", i * 1000, msg)
        except StorageError as exc:
            return i, exc
    raise AssertionError("the filesystem never filled up")


@pytest.mark.parametrize(("megabytes", "chunk_bytes", "payload"),
                         [(2, 16384, 300), (3, 131072, 1500)])
def test_full_disk_stops_the_bag_readable_up_to_the_last_chunk(small_fs, tmp_path, megabytes,
                                                              chunk_bytes, payload, capsys):
    fs = small_fs(megabytes)
    rec = create_bag(fs, "full", chunk_bytes=chunk_bytes)
    accepted, exc = _fill(rec, payload)
    assert "no space left on device" in str(exc) and rec.failure == str(exc)
    with pytest.raises(StorageError, match="no space"):  # stopped for good, every call
        rec.write("/data", 0, b"")
    with pytest.raises(StorageError, match="no space"):
        rec.close()
    mcap = rec.mcap_path
    scan = scan_mcap(mcap)  # torn after the last complete chunk: nothing corrupt
    assert not scan.damaged and scan.truncated_at is None and not scan.complete
    written = mcap_messages(mcap)  # the independent reader agrees
    assert written == scan.n_messages and 0 < written <= accepted
    assert accepted - written <= chunk_bytes // payload + 1  # at most the chunk in flight
    assert not (rec.path / "metadata.yaml").exists()

    # in place: no room for the rebuilt copy -> a clear error, nothing changed
    before = mcap.read_bytes()
    status, err = _cli(capsys, "bag-reindex", str(rec.path))
    assert status == 2 and "no space left on device" in err and "--output" in err, err
    assert mcap.read_bytes() == before and sorted(p.name for p in rec.path.iterdir()) \
        == ["full.mcap"]
    # elsewhere: a complete bag with every message of the complete chunks
    status, err = _cli(capsys, "bag-reindex", str(rec.path), "--output", str(tmp_path / "ok"))
    assert status == 0, err
    assert check_bag(tmp_path / "ok" / "full") == {"/data": written}

    # space again: a new bag can be created and completed on the same filesystem
    shutil.rmtree(rec.path)
    again = create_bag(fs, "full")
    assert again.path.name == "full"
    again.add_topic("/data", "std_msgs/msg/String")
    again.write("/data", 1, serialize_message(String(data="ok")))
    again.close()
    assert check_bag(again.path) == {"/data": 1}


def _cli(capsys, *args: str) -> tuple[int, str]:
    from bslip_ros.cli.main import main as cli_main

    capsys.readouterr()
    status = cli_main(list(args))
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return status, err


class _FailingFile:
    """Wraps the recorder's real file: ``OSError(errno)`` once ``budget`` bytes were written."""

    def __init__(self, real, budget: int, err: int) -> None:  # noqa: ANN001
        self.real, self.budget, self.err = real, budget, err

    def write(self, data) -> int:  # noqa: ANN001
        if self.budget < len(data):
            raise OSError(self.err, os.strerror(self.err))  # as the kernel says it
        self.budget -= len(data)
        return self.real.write(data)

    def __getattr__(self, name: str):  # noqa: ANN204 - tell, seek, flush, fileno, raw, ...
        return getattr(self.real, name)


@pytest.mark.parametrize(("err", "budget", "words"), [
    (errno.EIO, 50_000, "input/output error"),
    (errno.ENOSPC, 123_457, "no space left on device"),
    (errno.EROFS, 9_000, "read-only file system"),
])
def test_io_error_stops_the_bag_and_keeps_the_complete_chunks(tmp_path, err, budget, words):
    rec = create_bag(tmp_path, "eio", chunk_bytes=4096)
    storage = rec._writer.storage
    storage.bio = _FailingFile(storage.bio, budget, err)
    accepted, exc = _fill(rec, 100)
    assert words in str(exc), exc
    with pytest.raises(StorageError):
        rec.tick()
    assert mcap_messages(rec.mcap_path) == scan_mcap(rec.mcap_path).n_messages > 0
    assert rec.mcap_path.stat().st_size <= budget + 8 + 1000  # cut back: no partial chunk
    r = bslip("bag-reindex", str(rec.path))
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    assert 0 < check_bag(rec.path)["/data"] <= accepted


def test_vanished_bag_directory_is_noticed(tmp_path):
    rec = create_bag(tmp_path, "gone", chunk_bytes=1 << 20, chunk_seconds=10.0)
    rec.add_topic("/data", "std_msgs/msg/String")
    rec.write("/data", 1, serialize_message(String(data="a")))
    rec.tick()
    shutil.rmtree(rec.path)  # writes to the open file would now go nowhere
    with pytest.raises(StorageError, match="vanished"):
        rec.tick()
    with pytest.raises(StorageError, match="vanished"):
        rec.write("/data", 2, b"")


# ------------------------------------------------------------------------------------------
@pytest.mark.ros
def test_analyzer_recording_into_a_full_disk_stays_up(launch, ros_node, small_fs, tmp_path):
    """The analyzer records the 1 kHz stand-in walker into a 2 MB tmpfs: the bag stops with
    'no space' in its log and an ERROR on diagnostics, no traceback; services answer;
    start_recording says why it cannot; after space is freed it records again."""
    fs = small_fs(2)
    statuses: list[DiagnosticStatus] = []
    ros_node.node.create_subscription(
        DiagnosticArray, "diagnostics",
        lambda m: statuses.extend(s for s in m.status if "recorder" in s.name), 10)
    ana = launch(["bslip-analyzer", "--ros-args", "-p", f"output_dir:={fs}", "-p",
                  "bag_name:=walk", "-p", "chunk_seconds:=0.1"], "analyzer")
    fake = launch([*FAKE, "--rate", "1000", "--duration", "4"], "fake")
    assert spin_until(ros_node.executor, lambda: bool(statuses), 60.0), \
        node_output(ana) + node_output(fake)
    status = statuses[0]
    assert status.level == DiagnosticStatus.ERROR and "no space left" in status.message
    ok, msg = call_trigger(ros_node, "/bslip_analyzer/stop_recording")
    assert not ok and msg == "not recording"
    ok, msg = call_trigger(ros_node, "/bslip_analyzer/start_recording")
    assert not ok and "no space left on device" in msg, msg
    ok, msg = call_trigger(ros_node, "/bslip_analyzer/walking_radius")
    assert ok, msg  # still measuring from the live strides

    bag = fs / "walk"
    scan = scan_mcap(bag / "walk.mcap")
    assert not scan.damaged and mcap_messages(bag / "walk.mcap") == scan.n_messages > 1000
    r = bslip("bag-reindex", str(bag), "--output", str(tmp_path / "repaired"))
    assert r.returncode == 0, r.stderr
    counts = check_bag(tmp_path / "repaired" / "walk")
    assert counts["/odom"] > 300
    shutil.rmtree(bag)  # space again: recording resumes on request
    ok, msg = call_trigger(ros_node, "/bslip_analyzer/start_recording")
    assert ok, msg
    assert json.loads(msg)["bag"].endswith("/walk")
    fake.wait(timeout=60)
    time.sleep(0.5)
    assert ana.poll() is None, node_output(ana)
    assert stop(ana) == 0, node_output(ana)
    log = node_output(ana)
    assert "Traceback" not in log and "recording stopped: writing walk.mcap failed: no space " \
        "left on device" in log, log[-3000:]


@pytest.mark.ros
def test_bringup_recording_into_a_full_disk_stays_up(launch, small_fs, tmp_path):
    fs = small_fs(1.5)
    params = tmp_path / "p.yaml"
    params.write_text(f"bslip_analyzer:\n  ros__parameters:\n    output_dir: {fs}\n"
                      "    bag_name: run\n")
    proc = launch(["bslip-bringup", "--ros-args", "--params-file",
                   str(REPO / "config" / "walker.yaml"), "--params-file", str(params)],
                  "bringup")
    deadline = time.monotonic() + 90
    while "recording stopped" not in proc.stderr_path.read_text(errors="replace"):
        assert proc.poll() is None and time.monotonic() < deadline, node_output(proc)
        time.sleep(0.3)
    time.sleep(1.0)
    assert proc.poll() is None, node_output(proc)  # simulator, controller, analyzer still up
    assert stop(proc) == 0, node_output(proc)
    log = node_output(proc)
    assert "no space left on device" in log and "Traceback" not in log, log[-3000:]
    assert mcap_messages(fs / "run" / "run.mcap") > 500
