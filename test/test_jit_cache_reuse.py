"""The compiled kernel is reused by identical copies of the package, or its compile announced.

``colcon test`` imports the package from its source directory while the installed tree holds
the compiled kernel: :func:`bslip_ros.model.jit_cache.prepare_cache` copies an identical
copy's Numba cache (same sources digest) instead of compiling again, and a copy with nothing
to adopt says on stderr that it compiles now ("about a minute, once"). ROS-free, no Numba
compile: fake cache files in temporary copies.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest

from bslip_ros.model import jit_cache
from bslip_ros.model.jit_cache import STAMP, prepare_cache, sources_digest

MODEL = Path(jit_cache.__file__).parent


def _copy(root: Path, compiled: bool, edit: str = "") -> Path:
    """root/bslip_ros/model with the kernel's sources (+ fake compiled entries)."""
    model = root / "bslip_ros" / "model"
    (model / "__pycache__").mkdir(parents=True)
    for name in jit_cache.SOURCES:
        shutil.copy2(MODEL / name, model / name)
    if edit:
        with open(model / "kernel.py", "a") as fh:
            fh.write(edit)
    if compiled:
        cache = model / "__pycache__"
        (cache / "kernel._advance-529.py311.nbi").write_bytes(b"index")
        (cache / "kernel._advance-529.py311.1.nbc").write_bytes(b"code")
        (cache / "sensitivity.stride_jac-10.py311.nbi").write_bytes(b"index")
        (cache / STAMP).write_text(sources_digest(model) + "\n")
    return model


def test_a_copy_adopts_the_compiled_kernel_of_an_identical_copy(tmp_path, monkeypatch, capsys):
    installed = _copy(tmp_path / "install" / "lib" / "python3.11" / "site-packages", True)
    source = _copy(tmp_path / "src", False)
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "install"))
    assert prepare_cache(source) == "adopted"
    got = sorted(p.name for p in (source / "__pycache__").iterdir())
    assert got == sorted(p.name for p in (installed / "__pycache__").iterdir())
    assert "compiling" not in capsys.readouterr().err
    assert prepare_cache(source) == "fresh"  # and it stays (the stamp fits)


def test_a_copy_on_sys_path_is_found_too(tmp_path, monkeypatch):
    _copy(tmp_path / "site", True)
    source = _copy(tmp_path / "src", False)
    monkeypatch.setattr(sys, "path", [str(tmp_path / "site"), *sys.path])
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    assert prepare_cache(source) == "adopted"


@pytest.mark.parametrize("other", ["none", "different sources"])
def test_without_an_identical_copy_the_compile_is_announced(tmp_path, monkeypatch, capsys,
                                                            other):
    if other != "none":
        _copy(tmp_path / "install" / "lib" / "python3.11" / "site-packages", True,
              edit="\n# another version\n")
    source = _copy(tmp_path / "src", False)
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "install"))
    assert prepare_cache(source) == "compiling"
    err = capsys.readouterr().err
    assert "compiling the numerical kernel" in err and "about a minute, once" in err
    assert not list((source / "__pycache__").glob("*.nb[ic]"))
