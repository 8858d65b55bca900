"""Start-up check of the ``--ros-args`` of a bslip executable: params files and ``-p``.

ROS-free (PyYAML only). rclpy keeps no public accessor for the overrides a node was given
(only the private ``Node._parameter_overrides``), and ``rclpy.init`` reads a params file that
is not UTF-8 as empty. So this module is the one place that reads the command line's ROS
arguments itself, before ``rclpy.init``, and refuses (:class:`RosArgsError`, exit status 2):

- a params file that cannot be read, is not a regular file (a FIFO or device: refused by
  type, without blocking), is larger than :data:`MAX_PARAMS_FILE_BYTES`, holds an alias
  bomb or a recursive alias (:func:`bslip_ros.bounded_io.load_yaml`), is not UTF-8 text,
  is not valid YAML, has no
  ``<node>: ros__parameters:`` block, or whose blocks name no node this executable runs;
- a block name close to one of our node names but not equal (``bslip_simulatr``);
- a parameter that no node accepts: in a node's own block (``bslip_simulator:``), checked
  against that node; in a wildcard block (``/**:``), against every bslip node (one file is
  shared); in ``-p name:=value``, against the nodes of this process, in
  ``-p node:name:=value`` against that node. Each with "did you mean '<closest>'?".

The values themselves are applied by rclpy and validated by the nodes
(:func:`bslip_ros.nodes.parameters.declare_node_parameters`). Node names follow
``-r __node:=`` / ``-r __ns:=`` remaps (optionally ``node:`` prefixed).
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml

from bslip_ros.bounded_io import BoundedReadError, load_yaml, read_limited
from bslip_ros.parameters.nodes import NODES, known_names

#: largest params file read (ours are ~2 KB)
MAX_PARAMS_FILE_BYTES = 1 << 20

#: ROS options that take one argument (everything else after --ros-args is a flag)
_WITH_ARGUMENT = {"-r", "--remap", "-p", "--param", "--params-file", "-e", "--enclave",
                  "--log-level", "--log-config-file", "--log-file-name"}


class RosArgsError(ValueError):
    """A refused command line or params file (the message says which and why)."""


@dataclass
class RosArgs:
    """What the ROS arguments of one command line set."""

    params_files: list[str]
    #: (node name or "" for every node, parameter name) of each ``-p``
    params: list[tuple[str, str]]
    #: (node name or "", "__node" | "__ns", value) of each name remap
    remaps: list[tuple[str, str, str]]


def parse_ros_args(argv: Sequence[str]) -> RosArgs:
    """The params files, ``-p`` names and node/namespace remaps in ``argv``."""
    out = RosArgs([], [], [])
    inside = False
    args = list(argv)
    i = 0
    while i < len(args):
        arg = args[i]
        if arg == "--ros-args":
            inside = True
        elif arg == "--":
            inside = False
        elif inside and arg in _WITH_ARGUMENT:
            value = args[i + 1] if i + 1 < len(args) else ""
            i += 1
            if arg == "--params-file":
                out.params_files.append(value)
            elif arg in ("-p", "--param") and ":=" in value:
                left = value.split(":=", 1)[0]
                node, _, name = left.rpartition(":")
                out.params.append((node, name))
            elif arg in ("-r", "--remap") and ":=" in value:
                left, target = value.split(":=", 1)
                node, _, what = left.rpartition(":")
                if what in ("__node", "__name", "__ns"):
                    out.remaps.append((node, "__node" if what == "__name" else what, target))
        i += 1
    return out


def node_fqn(name: str, remaps: Iterable[tuple[str, str, str]]) -> str:
    """The fully qualified name of node ``name`` after the ``__node`` / ``__ns`` remaps."""
    ns, new = "/", name
    for node, what, target in remaps:
        if node not in ("", name):
            continue
        if what == "__node":
            new = target
        else:
            ns = target if target.startswith("/") else "/" + target
    return ns.rstrip("/") + "/" + new


def _pattern(block: str) -> re.Pattern[str]:
    """rcl's node-name matching of a params-file block: ``/**`` any namespaces, ``*`` one
    token; a name without a leading slash is relative to the root namespace."""
    tokens = block.strip("/").split("/")
    parts = []
    for token in tokens:
        if token == "**":
            parts.append(r"(?:/[^/]+)*")
        else:
            parts.append("/" + re.escape(token).replace(r"\*", "[^/]+"))
    return re.compile("".join(parts) + r"\Z")


def _blocks(tree: object, prefix: str = "") -> list[tuple[str, dict]]:
    """(node name pattern, ros__parameters mapping) of every block in a params file tree."""
    found = []
    if isinstance(tree, dict):
        for key, value in tree.items():
            if key == "ros__parameters":
                found.append((prefix or "/", value if isinstance(value, dict) else {}))
            elif isinstance(value, dict):
                found += _blocks(value, f"{prefix}/{str(key).strip('/')}")
    return found


def _flat(params: dict, prefix: str = "") -> list[str]:
    """Parameter names of a ``ros__parameters`` mapping (nested maps as ``a.b``)."""
    names = []
    for key, value in params.items():
        name = f"{prefix}{key}"
        names += _flat(value, name + ".") if isinstance(value, dict) else [name]
    return names


def _suggest(word: str, candidates: Iterable[str]) -> str:
    close = difflib.get_close_matches(word, sorted(set(candidates)), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def load_params_file(path: str) -> list[tuple[str, dict]]:
    """The blocks of one params file; :class:`RosArgsError` unless it is UTF-8 YAML with at
    least one ``<node>: ros__parameters:`` block."""
    try:
        raw = read_limited(Path(path), MAX_PARAMS_FILE_BYTES, "params file")
    except BoundedReadError as exc:
        raise RosArgsError(f"{exc}: refused") from None
    except OSError as exc:
        raise RosArgsError(f"params file {path}: cannot read it: {exc.strerror}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RosArgsError(
            f"params file {path}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset "
            f"{exc.start}); save it as UTF-8 YAML") from None
    try:
        tree = load_yaml(text)
    except BoundedReadError as exc:
        raise RosArgsError(f"params file {path}: refused: {exc}") from None
    except yaml.YAMLError as exc:
        where = getattr(exc, "problem_mark", None)
        line = f" (line {where.line + 1})" if where is not None else ""
        raise RosArgsError(f"params file {path}: not valid YAML{line}: "
                           f"{getattr(exc, 'problem', None) or exc}") from None
    blocks = _blocks(tree)
    if not blocks:
        raise RosArgsError(f"params file {path}: no '<node name>: ros__parameters:' block "
                           "(e.g. '/**:' for every node)")
    return blocks


def check_ros_args(argv: Sequence[str], nodes: Sequence[str]) -> None:
    """Refuse (:class:`RosArgsError`) what ``argv`` gives the ``nodes`` (names from
    :data:`~bslip_ros.parameters.nodes.NODES`) that they cannot take (see module docstring)."""
    ros = parse_ros_args(argv)
    fqns = {node: node_fqn(node, ros.remaps) for node in nodes}
    every_node = set().union(*(known_names(n) for n in NODES))
    ours = set().union(*(known_names(n) for n in nodes))
    for path in ros.params_files:
        blocks = load_params_file(path)
        matched = False
        for block, params in blocks:
            pattern = _pattern(block)
            targets = [n for n, fqn in fqns.items() if pattern.match(fqn)]
            wildcard = "*" in block
            if not targets:
                name = block.strip("/").split("/")[-1]
                hint = _suggest(name, NODES)
                if hint and name not in NODES:
                    raise RosArgsError(f"params file {path}: block '{block.lstrip('/')}' names "
                                       f"no bslip node{hint}")
                continue
            matched = True
            for key in _flat(params):
                allowed = every_node if wildcard else set().union(
                    *(known_names(n) for n in targets))
                if key not in allowed:
                    where = "/**" if wildcard else ", ".join(targets)
                    raise RosArgsError(
                        f"params file {path}: unknown parameter '{key}' in the {where} block"
                        f"{_suggest(key, allowed)}")
        if not matched:
            names = ", ".join(b.lstrip("/") or "/" for b, _ in blocks)
            raise RosArgsError(f"params file {path} names no node this executable runs "
                               f"({', '.join(fqns.values())}); its blocks: {names}")
    for node, name in ros.params:
        if node:
            targets = [n for n, fqn in fqns.items() if node in (n, fqn, fqn.lstrip("/"))]
            if not targets:
                continue  # -p for a node of another process
            allowed = set().union(*(known_names(n) for n in targets))
        else:
            allowed = ours
        if name not in allowed:
            raise RosArgsError(f"-p {(node + ':') if node else ''}{name}: unknown parameter"
                               f"{_suggest(name, allowed)}")
