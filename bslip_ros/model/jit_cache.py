"""Numba's on-disk cache of the compiled kernel, kept consistent with the kernel's sources.

Numba caches each ``@njit(cache=True)`` function next to its source (``__pycache__``) and
invalidates an entry only when *that function's own file* changes. The functions of
:mod:`.sensitivity` call (and compile in) those of :mod:`.kernel`, so after an edit of
``kernel.py`` alone Numba would keep running the stale sensitivity code. Before anything is
compiled, :func:`drop_stale_caches` compares a digest of both sources with the one recorded
beside the cache and, when they differ, removes the cache files of both modules (the next
call compiles afresh, ~50 s). A read-only install (no writable ``__pycache__``) is left to
Numba (its user-wide cache, or ``NUMBA_CACHE_DIR``).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

#: the modules whose compiled functions depend on each other
SOURCES = ("kernel.py", "sensitivity.py")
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
