"""Bags that outlive their first chunk and are checked against themselves (issue 24).

Every command runs in-process through the ``bslip`` entry point (an uncaught exception
fails the test), except where a hang or a kill is the point: those run in a subprocess with
a timeout. Per-chunk message counts come from the mcap library (message-index records), not
from our reader; bags of foreign writers are written with mcap's own Writer.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from bag_checks import BIN, check_bag, chunk_counts, write_circle_bag
from mcap.reader import make_reader
from mcap.records import MessageIndex

from bslip_ros.bags.integrity import scan_mcap
from bslip_ros.bags.recorder import BagRecorder
from bslip_ros.cli.main import main as cli_main


def run_cli(*args: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = cli_main(list(args))
    assert "Traceback" not in err.getvalue(), err.getvalue()
    return status, out.getvalue(), err.getvalue()


def refused(result: tuple[int, str, str], *words: str) -> str:
    """Assert exit 2 with one line on stderr containing ``words``; returns the line."""
    status, out, err = result
    assert status == 2, (status, out, err)
    assert err.count("\n") == 1, err
    for w in words:
        assert w in err, (w, err)
    return err


@pytest.fixture(scope="module")
def clean(tmp_path_factory) -> dict:
    bag = tmp_path_factory.mktemp("clean") / "walk"
    info = write_circle_bag(bag, n=1200, chunk_bytes=4096)
    mcap = bag / "walk.mcap"
    return {"bag": bag, "data": mcap.read_bytes(), "info": info, "chunks": chunk_counts(mcap),
            "meta": (bag / "metadata.yaml").read_text()}


def copy_bag(clean: dict, where: Path, data: bytes | None = None, name: str = "walk") -> Path:
    bag = where / name
    shutil.rmtree(bag, ignore_errors=True)
    bag.mkdir(parents=True)
    (bag / "metadata.yaml").write_text(clean["meta"])
    (bag / f"{name}.mcap").write_bytes(clean["data"] if data is None else data)
    return bag


def flip(data: bytes, *offsets: int) -> bytes:
    out = bytearray(data)
    for o in offsets:
        out[o] ^= 0xFF
    return bytes(out)


# --------------------------------------------------------------------------------------------
# One damaged byte in the first chunk
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("cut", [0.4, 0.9, None])
def test_damaged_first_chunk_leaves_every_other_chunk_recoverable(clean, tmp_path, cut):
    """A flipped byte in chunk 1 (where rosbags writes every schema and channel) of a torn
    file (no summary) or a complete one: reindex recovers every intact chunk's messages."""
    offset, length, first = clean["chunks"][0]
    data = flip(clean["data"], offset + length - 25)
    if cut is not None:
        data = data[:int(len(data) * cut)]
    bag = copy_bag(clean, tmp_path, data)
    whole = [c for c in clean["chunks"] if c[0] + c[1] <= len(data)]
    expected = sum(n for _, _, n in whole) - first
    status, out, err = run_cli("bag-reindex", str(bag))
    assert status == 2 and f"dropped {first} messages" in err, err  # data lost: said, rc 2
    counts = check_bag(bag)
    assert sum(counts.values()) == expected > 0.3 * clean["info"]["messages"]
    report = json.loads(run_cli("analyze-bag", str(bag), "--json")[1])
    assert report["strides"]["n"] >= 3


def test_a_topic_added_later_survives_damage_to_its_first_chunk(tmp_path):
    """A topic that appears mid-recording: its definitions are in a later chunk; damage
    there, in a torn file, still leaves its messages of the other chunks readable."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    bag = tmp_path / "late"
    with BagRecorder(bag, chunk_bytes=2048) as rec:
        rec.add_topic("/a", "std_msgs/msg/String")
        for i in range(300):
            if i == 100:
                rec.add_topic("/late", "std_msgs/msg/String")
            rec.write("/a", i * 1000, serialize_message(String(data="a" * 40)))
            if i >= 100:
                rec.write("/late", i * 1000, serialize_message(String(data="b" * 40)))
    mcap = bag / "late.mcap"
    chunks = chunk_counts(mcap)
    with open(mcap, "rb") as f:  # the chunk where /late's channel record is (mcap's view)
        late_id = next(c.id for c in make_reader(f).get_summary().channels.values()
                       if c.topic == "/late")
    with open(mcap, "rb") as f:
        index = [i for i, (o, n, _) in enumerate(chunks)
                 if any(isinstance(r, MessageIndex) and r.channel_id == late_id
                        for r in _records_after(f, o + n))][0]
    offset, length, lost = chunks[index]
    data = flip(mcap.read_bytes(), offset + length - 20)
    data = data[:chunks[-3][0]]  # torn: no summary, last chunks gone
    mcap.write_bytes(data)
    (bag / "metadata.yaml").unlink()
    status, out, err = run_cli("bag-reindex", str(bag))
    assert status == 2 and "dropped" in err, err
    counts = check_bag(bag)
    expected = sum(n for _, _, n in chunks[:-3]) - lost
    assert sum(counts.values()) == expected and counts["/late"] > 50


def _records_after(f, pos: int):  # noqa: ANN001, ANN202
    """The message-index records right after the chunk that ends at ``pos``."""
    f.seek(pos)
    while True:
        head = f.read(9)
        if len(head) < 9 or head[0] != 0x07:
            return
        length = struct.unpack("<Q", head[1:])[0]
        body = f.read(length)
        yield MessageIndex(channel_id=struct.unpack("<H", body[:2])[0], records=[])


def test_bag_of_another_writer_with_its_first_chunk_damaged_reads_from_the_summary(tmp_path):
    """A bag whose schemas and channels are only in chunk 1 and the summary (mcap's own
    writer, as rosbags'): the summary's intact copy resolves the other chunks."""
    bag = raw_bag(tmp_path / "plain", [("/a", "std_msgs/msg/String", "string data\n")],
                  [(0, i, _string_cdr("x" * 100)) for i in range(2000)])
    mcap = bag / "plain.mcap"
    chunks = chunk_counts(mcap)
    assert len(chunks) >= 3
    offset, length, first = chunks[0]
    mcap.write_bytes(flip(mcap.read_bytes(), offset + length - 30))
    scan = scan_mcap(mcap)
    assert [c.offset for c in scan.corrupt_chunks] == [offset]
    assert scan.n_messages == 2000 - first and scan.unresolved == 0
    status, out, err = run_cli("bag-reindex", str(bag))
    assert status == 2 and f"dropped {first} messages" in err, err
    assert check_bag(bag) == {"/a": 2000 - first}


def test_allow_corrupt_never_reports_success_with_nothing_read(clean, tmp_path):
    """Every chunk holding walker data damaged: exit 2 "nothing to analyse"; with part of
    them left, the report's integrity block says what was lost."""
    chunks = clean["chunks"]
    data = flip(clean["data"], *(o + n - 20 for o, n, _ in chunks))
    bag = copy_bag(clean, tmp_path, data)
    refused(run_cli("analyze-bag", str(bag), "--allow-corrupt"), "nothing to analyse")
    refused(run_cli("analyze-bag", str(bag), "--allow-corrupt", "--json"), "nothing to analyse")
    half = flip(clean["data"], *(o + n - 20 for o, n, _ in chunks[::2]))
    bag = copy_bag(clean, tmp_path, half)
    status, out, err = run_cli("analyze-bag", str(bag), "--allow-corrupt", "--json")
    assert status == 0, err
    integrity = json.loads(out)["integrity"]
    assert integrity["corrupt_chunks"] == len(chunks[::2]) and not integrity["intact"]
    assert integrity["dropped_messages"] == sum(n for _, _, n in chunks[::2])
    status, out, err = run_cli("analyze-bag", str(bag), "--allow-corrupt")
    assert status == 0 and "integrity: damaged bag" in out, out


# --------------------------------------------------------------------------------------------
# Bags that lie: metadata.yaml against the MCAP's own summary
# --------------------------------------------------------------------------------------------
def _edit_meta(text: str, edit) -> str:  # noqa: ANN001
    tree = yaml.safe_load(text)
    edit(tree["rosbag2_bagfile_information"])
    return yaml.safe_dump(tree)


def _topic(info: dict, name: str) -> dict:
    return next(t for t in info["topics_with_message_count"]
                if t["topic_metadata"]["name"] == name)


def _move_count(info: dict) -> None:  # same total, two topics changed
    _topic(info, "/leg1/wrench")["message_count"] += 7
    _topic(info, "/leg2/wrench")["message_count"] -= 7


LIES = {
    "counts moved, same total": (_move_count, "/leg1/wrench: 1207 messages declared, 1200"),
    "total": (lambda i: i.update(message_count=123456), "message_count 123456"),
    "odom type": (lambda i: _topic(i, "/odom")["topic_metadata"].update(
        type="geometry_msgs/msg/PoseStamped"), "/odom is declared geometry_msgs/msg/PoseStamped"),
    "stride dropped": (lambda i: i["topics_with_message_count"].remove(_topic(i, "/stride")),
                       "/stride (12 messages in the .mcap) is missing"),
    "extra topic": (lambda i: i["topics_with_message_count"].append(
        {"topic_metadata": {"name": "/ghost", "type": "std_msgs/msg/String"},
         "message_count": 0}), "/ghost is not in the .mcap"),
    "file name": (lambda i: i.update(relative_file_paths=["other.mcap"]), "other.mcap"),
    "file count": (lambda i: i["files"][0].update(message_count=5), "files[].message_count"),
    "count a string": (lambda i: _topic(i, "/odom").update(message_count="many"),
                       "malformed"),
}


@pytest.mark.parametrize("lie", sorted(LIES))
def test_metadata_that_disagrees_with_the_mcap_is_refused(clean, tmp_path, lie):
    edit, words = LIES[lie]
    bag = copy_bag(clean, tmp_path)
    (bag / "metadata.yaml").write_text(_edit_meta(clean["meta"], edit))
    refused(run_cli("analyze-bag", str(bag)), words, "bag-reindex")
    refused(run_cli("replay", str(bag), "--delay", "0"), words)
    status, out, err = run_cli("bag-reindex", str(bag))  # rewritten from the .mcap
    assert status == 0, err
    assert sum(check_bag(bag).values()) == clean["info"]["messages"]


# --------------------------------------------------------------------------------------------
# Unknown types, wrong types, invalid topic names, two runs
# --------------------------------------------------------------------------------------------
def raw_bag(bag: Path, topics: list[tuple[str, str, str]],
            messages: list[tuple[int, int, bytes]]) -> Path:
    """A bag written with mcap's own Writer: ``topics`` [(name, type, msg definition)],
    ``messages`` [(topic index, t_ns, CDR)], and a metadata.yaml that agrees with it."""
    from mcap.writer import CompressionType, Writer

    bag.mkdir(parents=True)
    with open(bag / f"{bag.name}.mcap", "wb") as f:
        w = Writer(f, compression=CompressionType.NONE, chunk_size=4096)
        w.start(profile="ros2", library="test")
        ids = [w.register_channel(name, "cdr", w.register_schema(t, "ros2msg", d.encode()))
               for name, t, d in topics]
        for k, t_ns, data in messages:
            w.add_message(ids[k], t_ns, data, t_ns)
        w.finish()
    counts = [sum(1 for m in messages if m[0] == k) for k in range(len(topics))]
    info = {"version": 9, "storage_identifier": "mcap",
            "relative_file_paths": [f"{bag.name}.mcap"],
            "duration": {"nanoseconds": 1}, "starting_time": {"nanoseconds_since_epoch": 0},
            "message_count": len(messages),
            "topics_with_message_count": [
                {"topic_metadata": {"name": n, "type": t, "serialization_format": "cdr",
                                    "offered_qos_profiles": [], "type_description_hash": ""},
                 "message_count": c} for (n, t, _), c in zip(topics, counts, strict=True)],
            "compression_format": "", "compression_mode": "",
            "files": [{"path": f"{bag.name}.mcap", "message_count": len(messages),
                       "starting_time": {"nanoseconds_since_epoch": 0},
                       "duration": {"nanoseconds": 1}}]}
    (bag / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}))
    return bag


def _string_cdr(text: str) -> bytes:
    raw = text.encode() + b"\0"
    return b"\x00\x01\x00\x00" + struct.pack("<I", len(raw)) + raw


def _int_cdr(x: int) -> bytes:
    return b"\x00\x01\x00\x00" + struct.pack("<i", x)


def test_foreign_message_type(tmp_path):
    """A type no installed package defines: replay refuses it in one line (naming the
    topic); reindex keeps it, rebuilt from the bag's own schema; analyze-bag ignores it."""
    bag = raw_bag(tmp_path / "foreign", [("/data", "lab_msgs/msg/Reading", "int32 x\n"),
                                         ("/note", "std_msgs/msg/String", "string data\n")],
                  [(0, i, _int_cdr(i)) for i in range(50)] + [(1, 60, _string_cdr("hi"))])
    refused(run_cli("replay", str(bag), "--delay", "0"), "/data", "lab_msgs/msg/Reading",
            "--topics")
    status, out, err = run_cli("bag-reindex", str(bag))
    assert status == 0, err
    assert not (bag / ".reindex").exists()
    scan = scan_mcap(bag / "foreign.mcap")
    assert scan.intact and scan.topic_counts() == {"/data": 50, "/note": 1}
    from mcap_ros2.decoder import DecoderFactory

    with open(bag / "foreign.mcap", "rb") as f:
        xs = [m.x for _, c, _, m in make_reader(f, decoder_factories=[DecoderFactory()])
              .iter_decoded_messages() if c.topic == "/data"]
    assert xs == list(range(50))


@pytest.mark.parametrize("msgtype", ["os/path/join", "this/msg/Foo", "std_msgs/msg/Nope"])
def test_malformed_or_unknown_type_names_are_refused(tmp_path, msgtype):
    """Types that name modules (os/path/join, this) are never imported: replay refuses
    them; reindex refuses a malformed name (nothing left behind) or, for a well-formed one,
    rebuilds it from the bag's schema."""
    bag = raw_bag(tmp_path / "t", [("/x", msgtype, "int32 x\n")],
                  [(0, i, _int_cdr(i)) for i in range(5)])
    before = sorted(p.name for p in bag.iterdir())
    sys.modules.pop("this", None)
    refused(run_cli("replay", str(bag), "--delay", "0"), "/x", msgtype[:12])
    assert "this" not in sys.modules
    status, out, err = run_cli("bag-reindex", str(bag))
    if msgtype == "os/path/join":
        refused((status, out, err), "package/msg/Name")
        assert sorted(p.name for p in bag.iterdir()) == before
    else:
        assert status == 0, err


def test_walker_topic_of_the_wrong_type_is_refused(tmp_path):
    bag = raw_bag(tmp_path / "w", [("/odom", "std_msgs/msg/String", "string data\n")],
                  [(0, i, _string_cdr("x")) for i in range(5)])
    for cmd in (["analyze-bag"], ["replay", "--delay", "0"]):
        refused(run_cli(*cmd[:1], str(bag), *cmd[1:]), "/odom has type std_msgs/msg/String",
                "nav_msgs/msg/Odometry")


@pytest.mark.parametrize("name", ["/bad topic!", "/9lives", "/a//b", "/odom/"])
def test_invalid_topic_names_are_refused(tmp_path, name):
    bag = raw_bag(tmp_path / "n", [(name, "std_msgs/msg/String", "string data\n")],
                  [(0, i, _string_cdr("x")) for i in range(5)])
    for cmd in ("analyze-bag", "replay", "bag-reindex"):
        refused(run_cli(cmd, str(bag)), "not a valid ROS 2 topic name")
    assert not (bag / ".reindex").exists()


def _two_run_bag(path: Path, radii: tuple[float, float]) -> list[int]:
    """Two walks on circles of ``radii`` in one bag (the second restarts at t = 0, as a
    restarted simulator does); returns the stride count of each."""
    one, two = path.parent / "r1", path.parent / "r2"
    infos = [write_circle_bag(p, n=800, radius=r) for p, r in zip((one, two), radii,
                                                                   strict=True)]
    scans = [scan_mcap(p / f"{p.name}.mcap") for p in (one, two)]
    with BagRecorder(path, chunk_bytes=4096) as rec:
        for scan in scans:
            for cid in scan.channels:
                rec.add_topic(*scan.topic_of(cid))
            for cid, t_ns, data in scan.messages:
                rec.write(scan.topic_of(cid)[0], t_ns, data)
    return [i["strides"] for i in infos]


def test_a_bag_with_two_runs_is_analysed_run_by_run(tmp_path):
    bag = tmp_path / "twice"
    strides = _two_run_bag(bag, (9.0, 4.0))
    refused(run_cli("analyze-bag", str(bag)), "2 runs", "--run", "goes back in time")
    refused(run_cli("replay", str(bag), "--delay", "0"), "2 runs")
    for run, radius, n in ((1, 9.0, strides[0]), (2, 4.0, strides[1])):
        status, out, err = run_cli("analyze-bag", str(bag), "--json", "--run", str(run))
        assert status == 0, err
        report = json.loads(out)
        assert report["run"] == {"n": run, "of": 2}
        assert report["strides"]["n"] == n - 1
        assert report["radius"]["radius_of_mean_curvature"] == pytest.approx(radius, rel=1e-6)
    refused(run_cli("analyze-bag", str(bag), "--run", "3"), "--run = 3", "2 run")


# --------------------------------------------------------------------------------------------
# Bounded reads
# --------------------------------------------------------------------------------------------
def _bslip(*args: str, timeout: float = 60.0, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / "bslip"), *args], capture_output=True, text=True,
                          timeout=timeout, **kw)


def test_metadata_yaml_that_never_ends_is_refused_without_blocking(clean, tmp_path):
    bag = copy_bag(clean, tmp_path)
    (bag / "metadata.yaml").unlink()
    os.mkfifo(bag / "metadata.yaml")
    for cmd in ("analyze-bag", "replay"):
        r = _bslip(cmd, str(bag), timeout=30)
        assert r.returncode == 2 and "FIFO" in r.stderr and "Traceback" not in r.stderr, r.stderr
    (bag / "metadata.yaml").unlink()
    (bag / "metadata.yaml").symlink_to("/dev/zero")
    refused(run_cli("analyze-bag", str(bag)), "character device")
    (bag / "metadata.yaml").unlink()
    bomb = "a: &a [x,x,x,x,x,x,x,x,x,x]\n" + "".join(
        f"{c}: &{c} [" + ",".join([f"*{p}"] * 10) + "]\n" for p, c in zip("abcdefgh", "bcdefghi",
                                                                         strict=True))
    (bag / "metadata.yaml").write_text(bomb)
    refused(run_cli("analyze-bag", str(bag)), "alias bomb")
    (bag / "metadata.yaml").write_text("a: &a [*a]\n")
    refused(run_cli("analyze-bag", str(bag)), "recursive alias")


@pytest.mark.parametrize("kind", ["fifo", "zero"])
def test_a_mcap_that_is_a_fifo_or_a_device_is_named_so(clean, tmp_path, kind):
    bag = copy_bag(clean, tmp_path)
    (bag / "walk.mcap").unlink()
    if kind == "fifo":
        os.mkfifo(bag / "walk.mcap")
        what = "FIFO"
    else:
        (bag / "walk.mcap").symlink_to("/dev/zero")
        what = "character device"
    for cmd in ("analyze-bag", "replay", "bag-reindex"):
        r = _bslip(cmd, str(bag), timeout=30)
        assert r.returncode == 2 and what in r.stderr and "directory" not in r.stderr, r.stderr


@pytest.mark.parametrize("content", ["fifo", "bomb", "recursive", "zero"])
def test_params_files_that_never_end_are_refused(tmp_path, content):
    params = tmp_path / "p.yaml"
    if content == "fifo":
        os.mkfifo(params)
    elif content == "zero":
        params.symlink_to("/dev/zero")
    elif content == "recursive":
        params.write_text("/**:\n  ros__parameters: &p\n    k1: 1.0\n    more: *p\n")
    else:
        params.write_text("x: &a [1,1,1,1,1,1,1,1,1,1]\n" + "".join(
            f"x{i}: &{c} [" + ",".join([f"*{p}"] * 10) + "]\n"
            for i, (p, c) in enumerate(zip("abcdefgh", "bcdefghi", strict=True)))
            + "/**:\n  ros__parameters:\n    k1: 1.0\n")
    r = subprocess.run([str(BIN / "bslip-controller"), "--ros-args", "--params-file",
                        str(params)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert str(params) in r.stderr and ("FIFO" in r.stderr or "alias" in r.stderr
                                        or "character device" in r.stderr), r.stderr


def _bomb_bag(bag: Path, compression: str, declared: int) -> None:
    """A one-chunk MCAP whose chunk decompresses to 512 MiB but declares ``declared``."""
    bag.mkdir(parents=True)
    zeros = bytes(1 << 20)
    if compression == "zstd":
        import zstandard

        c = zstandard.ZstdCompressor().compressobj(size=512 << 20)
        packed = b"".join(c.compress(zeros) for _ in range(512)) + c.flush()
    else:
        import lz4.frame

        c = lz4.frame.LZ4FrameCompressor()
        packed = c.begin(512 << 20) + b"".join(c.compress(zeros) for _ in range(512)) \
            + c.flush()
    body = struct.pack("<QQQI", 0, 0, declared, 0)
    body += struct.pack("<I", len(compression)) + compression.encode()
    body += struct.pack("<Q", len(packed)) + packed
    header = b"\x01" + struct.pack("<Q", 12) + struct.pack("<I", 4) + b"ros2" + b"\0" * 4
    data = b"\x89MCAP0\r\n" + header + b"\x06" + struct.pack("<Q", len(body)) + body
    (bag / f"{bag.name}.mcap").write_bytes(data)


def _scan_peak_rss(mcap: Path) -> tuple[str, int]:
    """(first chunk's error, peak RSS in MB) of scan_mcap(mcap) in a fresh interpreter."""
    code = ("import resource, sys; from bslip_ros.bags.integrity import scan_mcap; "
            f"s = scan_mcap({str(mcap)!r}); "
            "print(s.chunks[0].error if s.chunks else s.problem()); "
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss // 1024)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    error, rss_mb = r.stdout.split("\n")[:2]
    return error, int(rss_mb)


@pytest.mark.parametrize(("compression", "declared"),
                         [("zstd", 4096), ("lz4", 4096), ("zstd", 512 << 20)])
def test_decompression_bombs_are_bounded(clean, tmp_path, compression, declared):
    """A chunk that inflates to 512 MiB: the scan stops at its declared size (or refuses a
    declared size above the per-chunk limit); the scanning process never holds the 512 MiB
    (its peak RSS stays within 150 MB of a scan of a clean 1.3 MB bag, measured alike)."""
    bag = tmp_path / "bomb"
    _bomb_bag(bag, compression, declared)
    error, rss_mb = _scan_peak_rss(bag / "bomb.mcap")
    assert "decompressed size" in error or "above the limit" in error, error
    _, baseline_mb = _scan_peak_rss(clean["bag"] / "walk.mcap")
    assert rss_mb < baseline_mb + 150, f"peak RSS {rss_mb} MB, clean scan {baseline_mb} MB"


# --------------------------------------------------------------------------------------------
# Reindex: path forms, leftovers, kills at every step, a bag being recorded
# --------------------------------------------------------------------------------------------
def _torn(clean: dict, where: Path) -> tuple[Path, int]:
    """A bag killed mid-recording (no summary, no metadata.yaml) and its complete-chunk
    message count."""
    cut = clean["chunks"][-5][0] + 3
    bag = copy_bag(clean, where, clean["data"][:cut])
    (bag / "metadata.yaml").unlink()
    return bag, sum(n for _, _, n in clean["chunks"][:-5])


def _only_one_mcap(bag: Path) -> None:
    assert [p.name for p in bag.iterdir() if p.name.endswith(".mcap")] == [f"{bag.name}.mcap"]
    assert not os.path.lexists(bag / ".reindex")


@pytest.mark.parametrize("form", [".", "./", "BAG/", "../BAG", "abs"])
def test_reindex_takes_any_path_form(clean, tmp_path, form):
    bag, n = _torn(clean, tmp_path / "sub")
    arg = {"BAG/": "walk/", "../BAG": "../sub/walk", "abs": str(bag)}.get(form, form)
    cwd = bag if form in (".", "./") else bag.parent
    r = _bslip("bag-reindex", arg, cwd=cwd)
    assert r.returncode == 0, r.stderr
    _only_one_mcap(bag)
    assert sum(check_bag(bag).values()) == n


@pytest.mark.parametrize("leftover", ["dir", "file", "symlink-dir", "symlink-file",
                                      "dangling", "fifo"])
def test_reindex_handles_any_leftover(clean, tmp_path, leftover):
    bag, n = _torn(clean, tmp_path)
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "keep.txt").write_text("precious")
    work = bag / ".reindex"
    if leftover == "dir":
        (work / "walk").mkdir(parents=True)
        (work / "walk" / "walk.mcap").write_bytes(b"half")
    elif leftover == "file":
        work.write_text("junk")
    elif leftover == "symlink-dir":
        work.symlink_to(outside)
    elif leftover == "symlink-file":
        work.symlink_to(outside / "keep.txt")
    elif leftover == "dangling":
        work.symlink_to(tmp_path / "nowhere")
    else:
        os.mkfifo(work)
    status, out, err = run_cli("bag-reindex", str(bag))
    assert status == 0, err
    _only_one_mcap(bag)
    assert sum(check_bag(bag).values()) == n
    assert (outside / "keep.txt").read_text() == "precious"


KILL_POINTS = ["writing", "written", "renamed", "linked", "replaced", "metadata"]


@pytest.mark.parametrize("step", KILL_POINTS)
def test_a_kill_at_any_reindex_step_leaves_a_bag_a_rerun_repairs(clean, tmp_path, step):
    """reindex SIGKILLed at each step (injected: BSLIP_REINDEX_KILL_AT), then run again:
    the bag is complete, holds every message of the complete chunks, one .mcap, and the
    torn original is kept (the same file linked once, not copied twice)."""
    bag, n = _torn(clean, tmp_path)
    original = (bag / "walk.mcap").read_bytes()
    if step == "renamed":  # only taken when the .mcap is not named after its directory
        (bag / "walk.mcap").rename(bag / "old_name.mcap")
    env = {**os.environ, "BSLIP_REINDEX_KILL_AT": step}
    r = _bslip("bag-reindex", str(bag), env=env)
    assert r.returncode == -9, (r.returncode, r.stderr)
    assert len([p for p in bag.iterdir() if p.name.endswith(".mcap")]) == 1  # never 0 or 2
    status, out, err = run_cli("bag-reindex", str(bag))
    assert status == 0, err
    _only_one_mcap(bag)
    assert sum(check_bag(bag).values()) == n
    backups = sorted(p.name for p in bag.iterdir() if ".orig" in p.name)
    assert (bag / backups[0]).read_bytes() == original
    if step != "replaced":  # killed after the swap: the rerun backs up the new file too
        assert backups == ["walk.mcap.orig"]


def test_kill_while_reindexing_to_output_leaves_nothing_a_rerun_trips_over(clean, tmp_path):
    bag, n = _torn(clean, tmp_path)
    out = tmp_path / "out"
    for step in ("writing", "output-written"):
        env = {**os.environ, "BSLIP_REINDEX_KILL_AT": step}
        assert _bslip("bag-reindex", str(bag), "--output", str(out), env=env).returncode == -9
        assert not (out / "walk").exists()
    status, _, err = run_cli("bag-reindex", str(bag), "--output", str(out))
    assert status == 0, err
    assert sum(check_bag(out / "walk").values()) == n
    assert sorted(p.name for p in out.iterdir()) == ["walk"]


def test_a_bag_being_recorded_is_refused_and_keeps_recording(tmp_path):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    bag = tmp_path / "live"
    msg = serialize_message(String(data="x" * 50))
    with BagRecorder(bag, chunk_bytes=1024) as rec:
        rec.add_topic("/a", "std_msgs/msg/String")
        for i in range(500):
            rec.write("/a", i, msg)
        r = _bslip("bag-reindex", str(bag))  # another process, as a user would
        assert r.returncode == 2 and "being recorded" in r.stderr, r.stderr
        for i in range(500, 1000):
            rec.write("/a", i, msg)
    assert check_bag(bag) == {"/a": 1000}
    assert sorted(p.name for p in bag.iterdir()) == ["live.mcap", "metadata.yaml"]
    status, out, err = run_cli("bag-reindex", str(bag))  # closed: the lock is gone
    assert status == 0, err


# --------------------------------------------------------------------------------------------
# The smaller items
# --------------------------------------------------------------------------------------------
def test_broken_pipe_gives_no_traceback(clean):
    r = subprocess.run(f"{BIN / 'bslip'} analyze-bag {clean['bag']} --json | head -c 10",
                       shell=True, capture_output=True, text=True, timeout=60)
    assert "Traceback" not in r.stderr and "BrokenPipe" not in r.stderr, r.stderr

    class Closed(io.StringIO):
        def write(self, s: str) -> int:
            raise BrokenPipeError(32, "Broken pipe")

    err = io.StringIO()
    with contextlib.redirect_stdout(Closed()), contextlib.redirect_stderr(err):
        status = cli_main(["analyze-bag", str(clean["bag"]), "--json"])
    assert status == 141 and "Traceback" not in err.getvalue()


def test_inode_full_disk_is_named_so(clean, tmp_path):
    """ENOSPC with bytes free but no inode: reindex says 'no free inode', not 'needs 0.8 MB,
    7.6 MB free' (a real tmpfs with 40 inodes, filled with empty files)."""
    fs = tmp_path / "fs"
    fs.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=20m,nr_inodes=40", "tmpfs",
                        str(fs)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    try:
        bag, _ = _torn(clean, tmp_path / "src")
        n = 0
        with contextlib.suppress(OSError):
            while n < 1000:
                (fs / f"f{n}").touch()
                n += 1
        err = refused(run_cli("bag-reindex", str(bag), "--output", str(fs)), "no free inode")
        assert "MB free" not in err
        assert sorted(p.name for p in fs.iterdir() if not p.name.startswith("f")) == []
    finally:
        subprocess.run(["umount", "-l", str(fs)], capture_output=True)


def test_a_symlink_planted_at_metadata_tmp_is_not_written_through(tmp_path):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    outside = tmp_path / "outside.txt"
    outside.write_text("precious")
    rec = BagRecorder(tmp_path / "out" / "b").open()
    rec.add_topic("/a", "std_msgs/msg/String")
    rec.write("/a", 1, serialize_message(String(data="x")))
    (rec.path / "metadata.yaml.tmp").symlink_to(outside)
    rec.close()
    assert outside.read_text() == "precious"
    assert check_bag(rec.path) == {"/a": 1}
    assert not os.path.lexists(rec.path / "metadata.yaml.tmp")


def test_scan_checks_chunk_crcs_of_repeated_definitions(clean):
    """The recorder's repeated schema/channel records are valid MCAP: mcap's reader (CRCs
    validated) reads every message, and they cost little."""
    with open(clean["bag"] / "walk.mcap", "rb") as f:
        n = sum(1 for _ in make_reader(f, validate_crcs=True).iter_messages())
    assert n == clean["info"]["messages"]
