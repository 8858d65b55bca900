"""Bags checked, not trusted (issue 14): damaged, truncated and malformed bags never give a
traceback or a silently wrong analysis.

The recorder writes real CRCs (chunk ``uncompressed_crc``, data-section and summary CRC);
mcap's own reader validates them (an independent check that they are right). Chunk offsets
and per-chunk message counts below come from the mcap library (summary chunk index,
message-index records), not from our reader. Every command runs in-process through the
``bslip`` entry point: an uncaught exception would fail the test.
"""

from __future__ import annotations

import json
import random
import shutil
from pathlib import Path

import pytest
from bag_checks import check_bag, chunk_counts, write_circle_bag
from mcap.reader import make_reader
from mcap.stream_reader import CRCValidationError

from bslip_ros.bags.integrity import scan_mcap
from bslip_ros.cli.main import main as cli_main


@pytest.fixture(scope="module")
def clean(tmp_path_factory) -> dict:
    """A clean bag, its analysis, and its chunks [(offset, length, messages)] per mcap."""
    bag = tmp_path_factory.mktemp("clean") / "walk"
    info = write_circle_bag(bag, n=1200, chunk_bytes=4096)
    mcap = bag / "walk.mcap"
    chunks = chunk_counts(mcap)
    assert len(chunks) == info["chunks"] > 20
    assert sum(c for _, _, c in chunks) == info["messages"]
    return {"bag": bag, "data": mcap.read_bytes(), "info": info, "chunks": chunks,
            "report": _json(_run(capsys=None, args=["analyze-bag", str(bag), "--json"]))}


def _run(capsys, args: list[str]) -> tuple[int, str, str]:
    if capsys is not None:
        capsys.readouterr()
    import contextlib
    import io

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = cli_main(args)
    return status, out.getvalue(), err.getvalue()


def _json(result: tuple[int, str, str]) -> dict:
    status, out, err = result
    assert status == 0, err
    report = json.loads(out)
    report.pop("bag", None)
    return report


def _copy(clean: dict, where: Path, data: bytes) -> Path:
    bag = where / "walk"
    if bag.exists():
        shutil.rmtree(bag)
    bag.mkdir(parents=True)
    shutil.copy(clean["bag"] / "metadata.yaml", bag / "metadata.yaml")
    (bag / "walk.mcap").write_bytes(data)
    return bag


def _one_line_error(result: tuple[int, str, str], *words: str) -> str:
    status, out, err = result
    assert status == 2, (status, out, err)
    assert "Traceback" not in err and err.count("\n") == 1, err
    for w in words:
        assert w in err, (w, err)
    return err


def test_recorded_crcs_are_valid_for_mcap_and_catch_a_flip(clean, tmp_path):
    with open(clean["bag"] / "walk.mcap", "rb") as f:  # mcap validates chunk + data CRCs
        assert sum(1 for _ in make_reader(f, validate_crcs=True).iter_messages()) \
            == clean["info"]["messages"]
    offset, length, _ = clean["chunks"][3]
    data = bytearray(clean["data"])
    data[offset + length - 20] ^= 0x10  # inside the chunk's records
    bag = _copy(clean, tmp_path, bytes(data))
    with open(bag / "walk.mcap", "rb") as f, pytest.raises(CRCValidationError):
        list(make_reader(f, validate_crcs=True).iter_messages())
    scan = scan_mcap(bag / "walk.mcap")
    assert [c.offset for c in scan.corrupt_chunks] == [offset]
    assert scan.corrupt_chunks[0].error == "CRC mismatch"


@pytest.mark.parametrize("seed", range(6))
def test_flips_inside_a_chunk_are_reported_by_every_command(clean, tmp_path, seed, capsys):
    """1 to 64 flipped bytes inside one chunk record (its header fields included): refused
    with the chunk's offset; reindex drops exactly that chunk's messages."""
    rnd = random.Random(1000 + seed)
    index = rnd.randrange(len(clean["chunks"]))
    offset, length, n_in_chunk = clean["chunks"][index]
    data = bytearray(clean["data"])
    for _ in range(rnd.choice((1, 2, 7, 64))):
        pos = offset + 9 + rnd.randrange(length - 9)  # the chunk's body: fields and records
        data[pos] ^= 1 << rnd.randrange(8)
    bag = _copy(clean, tmp_path, bytes(data))
    where = f"corrupt chunk at offset {offset}"
    _one_line_error(_run(capsys, ["analyze-bag", str(bag)]), where, "--allow-corrupt")
    _one_line_error(_run(capsys, ["replay", str(bag), "--delay", "0"]), where)

    status, out, err = _run(capsys, ["bag-reindex", str(bag)])
    assert status == 2 and "Traceback" not in err, err
    assert where in err and f"dropped {n_in_chunk} messages" in err, err
    assert f"dropped {n_in_chunk} messages" in out
    counts = check_bag(bag)  # rosbags + mcap read the rebuilt bag
    assert sum(counts.values()) == clean["info"]["messages"] - n_in_chunk
    assert (bag / "walk.mcap.orig").read_bytes() == bytes(data)  # the damaged original kept
    report = _json(_run(capsys, ["analyze-bag", str(bag), "--json"]))
    assert report["strides"]["n"] <= clean["report"]["strides"]["n"]


def test_allow_corrupt_analyses_the_intact_chunks(clean, tmp_path, capsys):
    data = bytearray(clean["data"])
    damaged = clean["chunks"][5], clean["chunks"][-4]
    for offset, length, _ in damaged:
        data[offset + length // 2] ^= 0xFF
    bag = _copy(clean, tmp_path, bytes(data))
    report = _json(_run(capsys, ["analyze-bag", str(bag), "--json", "--allow-corrupt"]))
    lost = sum(n for _, _, n in damaged)
    assert sum(t["count"] for t in report["topics"].values()) \
        == clean["info"]["messages"] - lost
    assert 0 < report["strides"]["n"] <= clean["report"]["strides"]["n"]
    rad = report["radius"]  # the walk's circle is still measured from what is left
    assert rad["radius_mean"] == pytest.approx(clean["report"]["radius"]["radius_mean"],
                                               rel=1e-9)


def test_random_flips_anywhere_never_a_traceback(clean, tmp_path, capsys):
    """Fuzz: 48 damaged copies, 1 to 200 flipped bytes anywhere in the .mcap. Each command
    either exits 0 with the clean bag's exact analysis, or 2 with one clear line."""
    clear = ("corrupt", "CRC", "truncated", "not an MCAP", "bad closing magic")
    size = len(clean["data"])
    for seed in range(48):
        rnd = random.Random(seed * 7919 + 11)
        data = bytearray(clean["data"])
        flips = rnd.choice((1, 1, 3, 20, 200))
        for _ in range(flips):
            data[rnd.randrange(size)] ^= 1 << rnd.randrange(8)
        bag = _copy(clean, tmp_path / str(seed), bytes(data))
        status, out, err = _run(capsys, ["analyze-bag", str(bag), "--json"])
        if status == 0:  # only if nothing that matters changed
            assert _json((status, out, err)) == clean["report"], seed
            continue
        err = _one_line_error((status, out, err))
        assert any(w in err for w in clear), (seed, err)
        _one_line_error(_run(capsys, ["replay", str(bag), "--delay", "0"]))
        status, out, err = _run(capsys, ["analyze-bag", str(bag), "--json", "--allow-corrupt"])
        assert status in (0, 2) and "Traceback" not in err, (seed, err)
        if seed % 3 == 0:
            status, out, err = _run(capsys, ["bag-reindex", str(bag)])
            assert status in (0, 2) and "Traceback" not in err, (seed, err)
            if status == 0 or "dropped" in err:
                check_bag(bag)


@pytest.mark.parametrize("fraction", [0.0003, 0.13, 0.5, 0.77, 0.999])
def test_truncated_file(clean, tmp_path, fraction, capsys):
    cut = max(1, int(len(clean["data"]) * fraction))
    bag = _copy(clean, tmp_path, clean["data"][:cut])
    err = _one_line_error(_run(capsys, ["analyze-bag", str(bag)]))
    assert "truncated at offset" in err or "bad closing magic" in err, err
    _one_line_error(_run(capsys, ["replay", str(bag)]), "truncated")
    status, out, err = _run(capsys, ["analyze-bag", str(bag), "--json", "--allow-corrupt"])
    assert status in (0, 2) and "Traceback" not in err, err
    if status == 0:
        assert json.loads(out)["strides"]["n"] <= clean["report"]["strides"]["n"]
    status, out, err = _run(capsys, ["bag-reindex", str(bag)])
    first_offset, first_length, _ = clean["chunks"][0]
    if cut < first_offset + first_length:  # no complete chunk: no message left
        _one_line_error((status, out, err), "no readable MCAP records")
        return
    assert status == 0, err  # a torn tail is what a kill leaves: repaired, not an error
    counts = check_bag(bag)
    assert 0 < sum(counts.values()) <= clean["info"]["messages"]


def test_mcap_that_is_a_directory_empty_or_foreign(clean, tmp_path, capsys):
    bag = tmp_path / "walk"
    (bag / "walk.mcap").mkdir(parents=True)
    shutil.copy(clean["bag"] / "metadata.yaml", bag / "metadata.yaml")
    for cmd in (["analyze-bag"], ["replay"], ["bag-reindex"], ["analyze-bag", "--allow-corrupt"]):
        _one_line_error(_run(capsys, [*cmd, str(bag)]), "is a directory")
    shutil.rmtree(bag / "walk.mcap")
    (bag / "walk.mcap").write_bytes(b"")
    _one_line_error(_run(capsys, ["analyze-bag", str(bag)]), "truncated at offset 0")
    (bag / "walk.mcap").write_bytes(b"PK\x03\x04 this is a zip file" * 10)
    for cmd in (["analyze-bag"], ["replay"], ["bag-reindex"]):
        _one_line_error(_run(capsys, [*cmd, str(bag)]), "not an MCAP file")


def test_random_flips_in_metadata_yaml_never_a_traceback(clean, tmp_path, capsys):
    """metadata.yaml carries no checksum: a flipped byte there is refused (YAML error, a
    count that disagrees with the .mcap, an unknown type) or harmless, never a traceback."""
    meta = (clean["bag"] / "metadata.yaml").read_bytes()
    for seed in range(30):
        rnd = random.Random(seed + 500)
        data = bytearray(meta)
        for _ in range(rnd.choice((1, 2, 5))):
            data[rnd.randrange(len(data))] ^= 1 << rnd.randrange(8)
        bag = _copy(clean, tmp_path / str(seed), clean["data"])
        (bag / "metadata.yaml").write_bytes(bytes(data))
        status, out, err = _run(capsys, ["analyze-bag", str(bag), "--json"])
        if status == 0:
            report = _json((status, out, err))
            assert report["strides"] == clean["report"]["strides"], seed
            assert report["radius"] == clean["report"]["radius"], seed
        else:
            _one_line_error((status, out, err), "cannot open bag")
