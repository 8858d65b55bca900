"""Reads that always end: regular files only, opened without blocking, with size limits; YAML
with an alias limit (ROS-free, PyYAML only).

A path that is a FIFO would block ``open()`` until a writer appears (and a blocked ``open``
ignores SIGINT's KeyboardInterrupt until it returns); ``/dev/zero`` or ``/dev/urandom`` never
end. :func:`open_regular` opens with ``O_NONBLOCK`` (so a FIFO's open returns at once) and
refuses by type (:func:`os.fstat` of the opened descriptor, so a symlink to a device is
refused too) anything that is not a regular file. :func:`read_limited` reads at most
``max_bytes``. :func:`load_yaml` refuses alias bombs (more than :data:`MAX_YAML_ALIASES`
aliases, a nested alias that expands to more than :data:`MAX_YAML_NODES` nodes) and
recursive aliases (``&a [*a]``), which PyYAML's ``safe_load`` accepts and turns into
structures that every traversal expands without end (or recurses on until RecursionError).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import BinaryIO

import yaml

#: Aliases (``*name``) a YAML file may hold: the params files and metadata.yaml we write use
#: none; a few for a hand-written params file are fine.
MAX_YAML_ALIASES = 100
#: Nodes a YAML document may expand to (aliases counted with everything under their anchor).
MAX_YAML_NODES = 200_000


class BoundedReadError(ValueError):
    """A file that is not a regular file, too large, or YAML that would expand without bound;
    the message names the file and the reason (no traceback text)."""


def file_kind(mode: int) -> str:
    """``'a directory'``, ``'a FIFO'``, ``'a character device'`` ... of an ``st_mode``."""
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISREG, "a regular file")):
        if test(mode):
            return name
    return "not a regular file"


def open_regular(path: str | Path, what: str = "file") -> BinaryIO:
    """Open ``path`` for binary reading if it is a regular file (symlinks followed), without
    ever blocking; else :class:`BoundedReadError` naming its kind. ``OSError`` (missing,
    permission) passes through."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | getattr(os, "O_CLOEXEC", 0))
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise BoundedReadError(f"{what} {path} is {file_kind(mode)}, not a regular file")
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def regular_file_problem(path: str | Path) -> str | None:
    """Why ``path`` (symlinks followed) is not a regular file ('is a FIFO ...'), or None if it
    is one or does not exist. Never opens it."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return None
    return None if stat.S_ISREG(mode) else f"is {file_kind(mode)}, not a regular file"


def read_limited(path: str | Path, max_bytes: int, what: str = "file") -> bytes:
    """The bytes of the regular file ``path``; :class:`BoundedReadError` if it is not one or
    holds more than ``max_bytes``."""
    with open_regular(path, what) as f:
        data = f.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise BoundedReadError(f"{what} {path} is larger than the limit of "
                               f"{max_bytes // 1024} KiB")
    return data


class _LimitedLoader(yaml.SafeLoader):
    """SafeLoader that counts aliases and expanded nodes and refuses recursive aliases."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._aliases = 0
        self._open: set[str] = set()  # anchors whose node is being composed
        self._sizes: dict[str, int] = {}  # anchor -> expanded node count
        self._nodes = 0

    def compose_node(self, parent, index):  # noqa: ANN001, ANN201 - PyYAML's signature
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            self._aliases += 1
            if event.anchor in self._open:
                raise BoundedReadError(f"recursive alias *{event.anchor} (line "
                                       f"{event.start_mark.line + 1})")
            if self._aliases > MAX_YAML_ALIASES:
                raise BoundedReadError(f"more than {MAX_YAML_ALIASES} aliases")
            self._count(self._sizes.get(event.anchor, 1))
            return super().compose_node(parent, index)
        event = self.peek_event()
        anchor = getattr(event, "anchor", None)
        before = self._nodes
        self._count(1)
        if anchor is not None:
            self._open.add(anchor)
        try:
            return super().compose_node(parent, index)
        finally:
            if anchor is not None:
                self._open.discard(anchor)
                self._sizes[anchor] = self._nodes - before

    def _count(self, n: int) -> None:
        self._nodes += n
        if self._nodes > MAX_YAML_NODES:
            raise BoundedReadError(f"expands to more than {MAX_YAML_NODES} nodes "
                                   "(an alias bomb?)")


def load_yaml(text: str) -> object:
    """``yaml.safe_load`` with the alias limits of the module docstring; raises
    :class:`BoundedReadError` (limits) or ``yaml.YAMLError`` (syntax)."""
    loader = _LimitedLoader(text)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()
