"""Start-up check of the ``--ros-args`` of a bslip executable: params files and ``-p``.

ROS-free (PyYAML only). rclpy keeps no public accessor for the overrides a node was given
(only the private ``Node._parameter_overrides``), and ``rclpy.init`` reads a params file that
is not UTF-8 as empty. So this module is the one place that reads the command line's ROS
arguments itself, before ``rclpy.init``. A params file is one a lab shares between its nodes
(docs/nodes.md "Params files"), so only what is certainly a mistake for *our* nodes is refused
(:class:`RosArgsError`, exit status 2); the rest is returned as notes (printed once, on
stderr) or left alone:

- refused: a params file that cannot be read, is not a regular file (a FIFO or device: by
  type, without blocking), is larger than :data:`MAX_PARAMS_FILE_BYTES`, holds an alias
  bomb or a recursive alias (:func:`bslip_ros.bounded_io.load_yaml`), is not UTF-8 text,
  is not valid YAML, has no
  ``<node>: ros__parameters:`` block, or whose blocks match no node of this process although
  they name bslip nodes (a namespace mismatch: ``bslip_simulator:`` under ``__ns:=/robot1``;
  the hint says ``/**/bslip_simulator:``);
- refused: a block name that is a near miss of one of our node names (``bslip_simulatr``;
  :func:`near_miss`: a typo, not another package's ``controller_server``);
- refused: in a block of one of our nodes (``/**/bslip_simulator:``, ``/robot1/bslip_simulator:``),
  a parameter that node does not take, with "did you mean '<closest>'?";
- refused: in a wildcard block (``/**:``) a key that is a near miss of a bslip parameter
  (``enrgy``); any other unknown key there (``robot_name``) belongs to other nodes and is
  noted once;
- refused: a malformed ``qos_overrides.<topic>.<publisher|subscription>[_<id>].<policy>`` key
  or value (rclpy would ignore the first and raise on the second); well-formed ones are
  accepted anywhere (the nodes apply them, :mod:`bslip_ros.nodes.topic_qos`);
- noted: a block that names one of this process's nodes (its last token) but matches none of
  them (another walker's ``/robot2/bslip_simulator`` or a namespace mistake);
- left alone: other nodes' blocks (``controller_server:``) and their keys; rclpy's own
  parameters (``use_sim_time``, ``start_type_description_service``), so the output of
  ``ros2 param dump`` of our nodes loads back;
- ``-p name:=value``: checked against the nodes of this process, ``-p node:name:=value``
  against that node (a near miss or unknown name refused).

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


def _suggest(word: str, candidates: Iterable[str]) -> str:
    close = difflib.get_close_matches(word, sorted(set(candidates)), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def edit_distance(a: str, b: str) -> int:
    """Optimal-string-alignment distance: insertions, deletions, substitutions and swaps of
    two neighbours each count 1 (``dbeta_dge`` -> ``dbeta_deg`` is 1)."""
    prev2: list[int] = []
    prev = list(range(len(b) + 1))
    for i, ca in enumerate(a, 1):
        row = [i] + [0] * len(b)
        for j, cb in enumerate(b, 1):
            row[j] = min(prev[j] + 1, row[j - 1] + 1, prev[j - 1] + (ca != cb))
            if i > 1 and j > 1 and ca == b[j - 2] and a[i - 2] == cb:
                row[j] = min(row[j], prev2[j - 2] + 1)
        prev2, prev = prev, row
    return prev[-1]


def near_miss(word: str, candidates: Iterable[str]) -> str | None:
    """The candidate ``word`` is a typo of, or None: ignoring case, at most one edit for words
    of 4..7 characters, two from 8 on; shorter words (``k``, ``dt``) are never taken for typos
    (another node's ``k`` is not our ``k1``)."""
    if len(word) < 4:
        return None
    budget = 1 if len(word) < 8 else 2
    best = None
    for cand in sorted(set(candidates)):
        if cand == word:
            return None
        d = edit_distance(word.lower(), cand.lower())
        if d <= budget and (best is None or d < best[0]):
            best = (d, cand)
    return None if best is None else best[1]


#: QoS policies of a ``qos_overrides`` key (rclpy.qos.QoSPolicyKind, lower case) -> the
#: allowed values ("int" for a count, "ns" for a duration in nanoseconds, both >= 0)
QOS_POLICIES: dict[str, tuple[str, ...] | str] = {
    "history": ("keep_last", "keep_all", "system_default"),
    "depth": "int",
    "reliability": ("reliable", "best_effort", "system_default", "best_available"),
    "durability": ("volatile", "transient_local", "system_default", "best_available"),
    "deadline": "ns",
    "lifespan": "ns",
    "liveliness": ("automatic", "manual_by_topic", "system_default", "best_available"),
    "liveliness_lease_duration": "ns",
    "avoid_ros_namespace_conventions": "bool",
}
QOS_PREFIX = "qos_overrides."
_ENTITY = re.compile(r"(publisher|subscription)(_[A-Za-z0-9_]+)?\Z")


def check_qos_override(name: str, value: object = None, where: str = "") -> None:
    """Refuse (:class:`RosArgsError`) a malformed ``qos_overrides.<topic>.<publisher|
    subscription>[_<id>].<policy>`` parameter or a value that policy does not take
    (``value`` None: the name only)."""
    parts = name[len(QOS_PREFIX):].rsplit(".", 2)
    form = ("must be qos_overrides.<topic>.<publisher|subscription>[_<id>].<policy>, "
            "e.g. qos_overrides./odom.publisher.reliability")
    if len(parts) != 3 or not parts[0]:
        raise RosArgsError(f"{where}'{name}': {form}")
    _topic, entity, policy = parts
    if not _ENTITY.match(entity):
        raise RosArgsError(f"{where}'{name}': '{entity}' {form}"
                           f"{_suggest(entity, ('publisher', 'subscription'))}")
    if policy not in QOS_POLICIES:
        raise RosArgsError(f"{where}'{name}': unknown QoS policy '{policy}'"
                           f"{_suggest(policy, QOS_POLICIES)}; one of {', '.join(QOS_POLICIES)}")
    if value is None:
        return
    allowed = QOS_POLICIES[policy]
    if isinstance(allowed, tuple):
        ok = isinstance(value, str) and value.lower() in allowed
        words = "one of " + ", ".join(allowed)
    elif allowed == "bool":
        ok, words = isinstance(value, bool), "true or false"
    else:
        ok = isinstance(value, int) and not isinstance(value, bool) and value >= 0
        words = "an integer >= 0" + (" (nanoseconds)" if allowed == "ns" else "")
    if not ok:
        raise RosArgsError(f"{where}'{name}' = {value!r}: {policy} must be {words}")


def _values(params: dict, prefix: str = "") -> dict[str, object]:
    """Parameter name -> value of a ``ros__parameters`` mapping (nested maps as ``a.b``)."""
    out: dict[str, object] = {}
    for key, value in params.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_values(value, name + "."))
        else:
            out[name] = value
    return out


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


def check_ros_args(argv: Sequence[str], nodes: Sequence[str]) -> list[str]:
    """Refuse (:class:`RosArgsError`) what ``argv`` gives the ``nodes`` (names from
    :data:`~bslip_ros.parameters.nodes.NODES`) that they cannot take; return the notes
    (each once) on what is left to other nodes (see module docstring)."""
    ros = parse_ros_args(argv)
    fqns = {node: node_fqn(node, ros.remaps) for node in nodes}
    every_node = set().union(*(known_names(n) for n in NODES))
    ours = set().union(*(known_names(n) for n in nodes))
    notes: list[str] = []
    for path in ros.params_files:
        blocks = load_params_file(path)
        matched = False
        foreign_keys: list[str] = []
        for block, params in blocks:
            values = _values(params)
            for key, value in values.items():
                if key.startswith(QOS_PREFIX):
                    check_qos_override(key, value, f"params file {path}: block "
                                       f"'{block.lstrip('/')}': ")
            pattern = _pattern(block)
            targets = [n for n, fqn in fqns.items() if pattern.match(fqn)]
            name = block.strip("/").split("/")[-1]
            wildcard = "*" in name  # any node (/**, /robot1/*); /**/bslip_simulator is one
            if not targets:
                typo = near_miss(name, NODES)
                if typo:
                    raise RosArgsError(f"params file {path}: block '{block.lstrip('/')}' names "
                                       f"no bslip node (did you mean '{typo}'?)")
                if name in fqns:
                    notes.append(f"params file {path}: block '{block}' matches no node of this "
                                 f"process ({', '.join(fqns.values())}): left to other nodes"
                                 f"{_namespace_hint(block, name)}")
                continue
            matched = True
            allowed = every_node if wildcard else set().union(*(known_names(n) for n in targets))
            for key in values:
                if key in allowed or key.startswith(QOS_PREFIX):
                    continue
                if not wildcard:
                    raise RosArgsError(
                        f"params file {path}: unknown parameter '{key}' in the "
                        f"{', '.join(targets)} block{_suggest(key, allowed)}")
                typo = near_miss(key, allowed)
                if typo:
                    raise RosArgsError(
                        f"params file {path}: unknown parameter '{key}' in the {block} block "
                        f"(did you mean '{typo}'?)")
                foreign_keys.append(key)
        if foreign_keys:
            notes.append(f"params file {path}: no bslip node takes "
                         f"{', '.join(sorted(set(foreign_keys)))} (wildcard block): left to "
                         "other nodes")
        if not matched:
            names = ", ".join(b.lstrip("/") or "/" for b, _ in blocks)
            mine = [b for b, _ in blocks if b.strip("/").split("/")[-1] in NODES]
            if mine:
                hint = _namespace_hint(mine[0], mine[0].strip("/").split("/")[-1])
                raise RosArgsError(f"params file {path} names no node this executable runs "
                                   f"({', '.join(fqns.values())}); its blocks: {names}{hint}")
            notes.append(f"params file {path} sets nothing for this process "
                         f"({', '.join(fqns.values())}); its blocks: {names}")
    for node, name in ros.params:
        if node:
            targets = [n for n, fqn in fqns.items() if node in (n, fqn, fqn.lstrip("/"))]
            if not targets:
                continue  # -p for a node of another process
            allowed = set().union(*(known_names(n) for n in targets))
        else:
            allowed = ours
        if name.startswith(QOS_PREFIX):
            check_qos_override(name, None, "-p ")
        elif name not in allowed:
            raise RosArgsError(f"-p {(node + ':') if node else ''}{name}: unknown parameter"
                               f"{_suggest(name, allowed)}")
    return list(dict.fromkeys(notes))


def _namespace_hint(block: str, name: str) -> str:
    """For a block of a bare node name: how to write it for any namespace."""
    if block.strip("/") != name:
        return ""
    return (f" (a bare '{name}:' block matches that node in the root namespace only; "
            f"write '/**/{name}:' to match it in any namespace)")


#: the remap that gives every node its walker's clock: ``/clock`` -> ``clock``, relative, so
#: a node in namespace ``/robot1`` publishes and reads ``/robot1/clock`` (its TimeSource
#: too) and a node in ``/`` keeps ``/clock`` (docs/nodes.md "Several walkers")
WALKER_CLOCK_REMAP = ("-r", "/clock:=clock")


def _rules(argv: Sequence[str], options: tuple[str, ...]) -> list[tuple[int, str, str, str]]:
    """(index of the option, node prefix or "", name, value) of every ``options`` rule
    ``[node:]name:=value`` inside ``--ros-args`` sections of ``argv``."""
    out = []
    inside = False
    for i, arg in enumerate(argv):
        if arg == "--ros-args":
            inside = True
        elif arg == "--":
            inside = False
        elif inside and arg in options and i + 1 < len(argv) and ":=" in argv[i + 1]:
            left, value = argv[i + 1].split(":=", 1)
            node, _, name = left.rpartition(":")
            out.append((i, node, name, value))
    return out


def _yaml_value(text: str) -> object:
    """A ``-p`` value as rcl reads it (YAML), the text itself if it is no YAML."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def with_walker_clock(argv: Sequence[str]) -> list[str]:
    """``argv`` plus ``--ros-args -r /clock:=clock`` unless it remaps ``/clock`` itself (the
    user's choice wins: ``-r /clock:=/sim/clock``, ``-r bslip_simulator:/clock:=...``)."""
    if any(name in ("/clock", "clock") for _, _, name, _ in _rules(argv, ("-r", "--remap"))):
        return list(argv)
    return [*argv, "--ros-args", *WALKER_CLOCK_REMAP]


def namespaced_node_params(argv: Sequence[str], nodes: Sequence[str]) -> tuple[list[str], str]:
    """rcl matches the node prefix of ``-p node:name:=value`` only against a node in the root
    namespace, so under ``-r __ns:=/robot1`` ``-p bslip_simulator:publish_rate:=50.0`` would
    be dropped without a word. Returns ``argv`` without those rules for our ``nodes`` that
    run in a namespace, and the text of a params file that sets them instead (blocks
    ``/**/<node>:``; "" when there is none): the caller writes it and appends
    ``--params-file``. Values are YAML, as rcl reads them."""
    ros = parse_ros_args(argv)
    fqns = {node: node_fqn(node, ros.remaps) for node in nodes}
    moved: dict[str, dict[str, object]] = {}
    dropped: set[int] = set()
    for i, node, name, value in _rules(argv, ("-p", "--param")):
        if node in fqns and fqns[node] != f"/{node}":
            moved.setdefault(f"/**/{node}", {})[name] = _yaml_value(value)
            dropped |= {i, i + 1}
    out = [arg for i, arg in enumerate(argv) if i not in dropped]
    if not moved:
        return out, ""
    text = yaml.safe_dump({block: {"ros__parameters": values} for block, values in moved.items()},
                          default_flow_style=False)
    return out, text


def param_value(argv: Sequence[str], node: str, name: str, default: object = None) -> object:
    """The value ``argv`` gives parameter ``name`` of our node ``node`` (as rcl will: the
    params files in order, a later matching block winning, then ``-p name:=v`` and
    ``-p node:name:=v``), or ``default``; read before the node exists (e.g. ``managed``,
    which decides the node's class). Files are assumed checked (:func:`check_ros_args`)."""
    ros = parse_ros_args(argv)
    fqn = node_fqn(node, ros.remaps)
    value = default
    for path in ros.params_files:
        for block, params in load_params_file(path):
            values = _values(params)
            if name in values and _pattern(block).match(fqn):
                value = values[name]
    for _, target, key, text in _rules(argv, ("-p", "--param")):
        if key == name and target in ("", node):
            value = _yaml_value(text)
    return value
