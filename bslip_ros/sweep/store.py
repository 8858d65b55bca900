"""Append-as-you-go CSV results files that a sweep can resume from.

File layout (read it with ``pandas.read_csv(path, comment="#")`` or
``numpy.genfromtxt(path, delimiter=",", names=True, skip_header=1, dtype=None,
encoding="utf-8")``)::

    # bslip-sweep {"kind": "map", ...}      <- one comment line: JSON metadata of the sweep
    col1,col2,...                           <- header
    ...                                     <- one row per computed point, appended as computed

Floats are written with ``repr`` (exact round trip, ``nan``/``inf`` spelled out), booleans
as 0/1, None as an empty field (read back as NaN in a float column). On ``resume`` the
metadata must equal the new sweep's; an incomplete last line (an interrupted write) is
dropped and the file is rewritten cleanly before appending.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

MAGIC = "# bslip-sweep "
#: appended rows are flushed to the OS at once (a killed process loses nothing) and fsync'ed
#: at most this often (s) and on close: a power loss loses at most this much. (One fsync
#: per map half-row cost the map's parent process 2.5 s of waiting.)
SYNC_INTERVAL_S = 1.0


class ResumeMismatchError(ValueError):
    """``--resume`` on a file written by a different sweep (other parameters or columns)."""


def _format(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    return str(value)


def _parse(value: str, kind: type) -> Any:
    if kind is bool:
        return value.strip() in ("1", "True", "true")
    if kind is float and not value.strip():
        return math.nan
    return kind(value)


class ResultsFile:
    """A CSV results file with typed columns, written row by row.

    ``columns`` is a sequence of ``(name, type)`` with type in {float, int, bool, str};
    ``meta`` a JSON-serialisable dict describing the sweep (checked on resume).
    """

    def __init__(self, path: str | os.PathLike, columns: Sequence[tuple[str, type]],
                 meta: dict[str, Any]) -> None:
        self.path = Path(path)
        self.columns = list(columns)
        self.meta = json.loads(json.dumps(meta))  # normalised (tuples -> lists)
        self._handle: io.TextIOBase | None = None
        self._synced = 0.0  # time.monotonic() of the last fsync

    # -- reading -------------------------------------------------------------------------
    def read_rows(self) -> list[dict[str, Any]]:
        """Rows of an existing file (typed dicts); raises ResumeMismatchError if foreign."""
        with open(self.path, encoding="utf-8", newline="") as f:
            text = f.read()
        lines = text.split("\n")
        if not lines or not lines[0].startswith(MAGIC):
            raise ResumeMismatchError(f"{self.path} is not a bslip sweep file")
        meta = json.loads(lines[0][len(MAGIC):])
        if meta != self.meta:
            raise ResumeMismatchError(
                f"{self.path} was written by a different sweep ({meta}); "
                f"this one is {self.meta}: use another --out or drop --resume")
        names = [name for name, _ in self.columns]
        if len(lines) < 2 or lines[1].strip() != ",".join(names):
            raise ResumeMismatchError(f"{self.path} has other columns than {names}")
        complete = lines[2:-1] if not text.endswith("\n") else lines[2:]
        rows = []
        for record in csv.reader(line for line in complete if line):
            if len(record) != len(names):
                continue
            try:
                rows.append({name: _parse(v, kind)
                             for (name, kind), v in zip(self.columns, record, strict=True)})
            except ValueError:
                continue
        return rows

    # -- writing -------------------------------------------------------------------------
    def open(self, resume: bool = False) -> list[dict[str, Any]]:
        """Open for appending; return the rows kept from a previous run (``resume``) or []."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        rows: list[dict[str, Any]] = []
        if resume and self.path.exists():
            rows = self.read_rows()
        self.rewrite(rows)
        return rows

    def _line(self, row: dict[str, Any]) -> str:
        return ",".join(_format(row[name]) for name, _ in self.columns) + "\n"

    def append(self, rows: Iterable[dict[str, Any]]) -> None:
        """Write rows and flush them to the OS now (fsync: at most every SYNC_INTERVAL_S,
        and on close)."""
        if self._handle is None:
            raise RuntimeError("ResultsFile.append before open()")
        self._handle.write("".join(self._line(row) for row in rows))
        self._handle.flush()
        now = time.monotonic()
        if now - self._synced >= SYNC_INTERVAL_S:
            os.fsync(self._handle.fileno())
            self._synced = now

    def rewrite(self, rows: Iterable[dict[str, Any]]) -> None:
        """Replace the file's rows by ``rows`` (atomically), e.g. sorted once a sweep is done;
        the file stays open for appending."""
        self.close()
        tmp = self.path.with_name(self.path.name + ".tmp")
        with open(tmp, "w", encoding="utf-8", newline="") as f:
            f.write(MAGIC + json.dumps(self.meta, sort_keys=True) + "\n")
            f.write(",".join(name for name, _ in self.columns) + "\n")
            f.write("".join(self._line(row) for row in rows))
        os.replace(tmp, self.path)
        self._handle = open(self.path, "a", encoding="utf-8", newline="")  # noqa: SIM115

    def close(self) -> None:
        if self._handle is not None:
            self._handle.flush()
            os.fsync(self._handle.fileno())
            self._handle.close()
            self._handle = None

    def __enter__(self) -> ResultsFile:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
