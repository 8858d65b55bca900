"""Numba's on-disk cache of the compiled kernel, kept consistent with the kernel's sources.

Numba caches each ``@njit(cache=True)`` function next to its source (``__pycache__``) and
invalidates an entry only when *that function's own file* changes. The functions of
:mod:`.sensitivity` call (and compile in) those of :mod:`.kernel`, so after an edit of
``kernel.py`` alone Numba would keep running the stale sensitivity code. Before anything is
compiled, :func:`drop_stale_caches` compares a digest of both sources with the one recorded
beside the cache and, when they differ, removes the cache files of both modules (the next
call compiles afresh, ~50 s). A read-only install (no writable ``__pycache__``) is left to
Numba (its user-wide cache, or ``NUMBA_CACHE_DIR``).

:func:`prepare_cache` (run when :mod:`bslip_ros.model` is imported) does that and then, when
this copy has no compiled kernel yet, first adopts the cache of an identical copy on ``sys.path`` or
under ``AMENT_PREFIX_PATH`` (same sources digest: Numba keys its entries by the source text,
so they fit; e.g. ``colcon test`` imports the package from its source directory and reuses
what the installed tree compiled), else says once on stderr that it is compiling now (about a
minute, once) - never a silent wait.
"""

from __future__ import annotations

import glob
import hashlib
import os
import shutil
import sys
from pathlib import Path

#: the modules whose compiled functions depend on each other (half_stride compiles in the
#: kernel's phase: the env's and the session's step; half_row the map's half-rows)
SOURCES = ("kernel.py", "sensitivity.py", "half_row.py", "half_stride.py")
STAMP = "bslip_jit_sources.sha256"


def sources_digest(directory: Path) -> str:
    """SHA-256 of the :data:`SOURCES` in ``directory``, in order."""
    digest = hashlib.sha256()
    for name in SOURCES:
        digest.update((directory / name).read_bytes())
    return digest.hexdigest()


def drop_stale_caches(directory: Path | None = None) -> bool:
    """Remove the Numba cache files of :data:`SOURCES` in ``directory``/__pycache__ (default:
    this package) when the sources changed since the recorded digest; record the new one.
    Returns whether files were removed."""
    directory = Path(__file__).parent if directory is None else directory
    cache = directory / "__pycache__"
    stamp = cache / STAMP
    try:
        digest = sources_digest(directory)
    except OSError:
        return False
    try:
        if stamp.read_text(encoding="ascii").strip() == digest:
            return False
    except OSError:  # no stamp yet
        pass
    removed = False
    try:
        for name in SOURCES:
            for path in cache.glob(f"{Path(name).stem}.*.nb[ic]"):
                path.unlink(missing_ok=True)
                removed = True
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest + "\n", encoding="ascii")
    except OSError:  # read-only: nothing of ours to keep consistent here
        pass
    return removed


def _has_kernel_cache(cache: Path) -> bool:
    return any(cache.glob("kernel.*.nbi"))


def _copies() -> list[Path]:
    """``bslip_ros/model`` directories of other copies of the package: on sys.path, and in
    the site-packages of every AMENT_PREFIX_PATH prefix (colcon install trees)."""
    roots = [Path(p or ".") for p in sys.path]
    for prefix in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        roots += [Path(p) for p in glob.glob(f"{prefix}/lib/python3*/site-packages")]
    return [r / "bslip_ros" / "model" for r in roots if (r / "bslip_ros" / "model").is_dir()]


def adopt_cache(directory: Path) -> Path | None:
    """Copy the compiled kernel of an identical copy (:func:`_copies`, same sources digest)
    into ``directory``/__pycache__; returns where it came from (None: none found / read-only)."""
    cache = directory / "__pycache__"
    digest = sources_digest(directory)
    for other in _copies():
        theirs = other / "__pycache__"
        try:
            if other.resolve() == directory.resolve() or not _has_kernel_cache(theirs) or \
                    (theirs / STAMP).read_text(encoding="ascii").strip() != digest:
                continue
            cache.mkdir(exist_ok=True)
            for name in SOURCES:
                for path in theirs.glob(f"{Path(name).stem}.*.nb[ic]"):
                    shutil.copy2(path, cache / path.name)
            (cache / STAMP).write_text(digest + "\n", encoding="ascii")
            return other
        except OSError:
            continue
    return None


def prepare_cache(directory: Path | None = None) -> str:
    """Before anything compiles (see module docstring): ``"fresh"`` (a compiled kernel is
    cached here), ``"adopted"`` (copied from an identical copy) or ``"compiling"`` (announced
    on stderr)."""
    directory = Path(__file__).parent if directory is None else directory
    drop_stale_caches(directory)
    cache = directory / "__pycache__"
    if _has_kernel_cache(cache):
        return "fresh"
    if adopt_cache(directory) is not None:
        return "adopted"
    print(f"bslip_ros: compiling the numerical kernel (Numba) into {cache}: about a minute, "
          "once (later runs load it; `python -m bslip_ros.warmup` compiles every path now)",
          file=sys.stderr, flush=True)
    return "compiling"
