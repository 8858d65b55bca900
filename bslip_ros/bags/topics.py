"""Topic names and message types checked before they are used (ROS-free, rosbags only).

Used by every reader of a bag (``replay``, ``bag-reindex``, ``analyze-bag``) and by the
recorder's topic lists: a name or type that would fail deep inside rclpy, rosbags or an import
is refused here with one line naming the topic.

- :func:`topic_name_problem`: the ROS 2 rules for a fully qualified topic name (rcl's
  ``rcl_validate_topic_name`` + ``rmw_validate_full_topic_name``): starts with ``/``, tokens of
  ``[A-Za-z0-9_]`` separated by single ``/``, no token starting with a digit, no trailing
  ``/``, no ``~`` or ``{}`` substitutions (they are expanded before anything is recorded), at
  most :data:`MAX_TOPIC_LENGTH` characters.
- :func:`type_name_problem`: ``package/msg/Name`` (``srv``/``action`` types are not topic
  types): a package name of lower-case letters, digits and ``_`` and a CamelCase name.
- :func:`known_type` / :func:`type_problem`: the allow-list of message types: the types
  rosbags' ROS 2 Jazzy store defines (every message of the installed ROS message packages
  this package uses: common_interfaces, diagnostic_msgs, rosgraph_msgs, ...). Nothing is
  imported by name from a bag or a parameter.
- :func:`parse_topic_list`: the recorder's ``topics`` parameter: ``name`` (a walker topic,
  its contract type) or ``name:pkg/msg/Type``; names relative or absolute, valid after
  expansion in the node's namespace, types from the allow-list, no topic twice.
- :func:`contract_type_problem`: a walker topic (``odom``, ``leg1/wrench`` ..., matched by its
  relative name like the reader does) must carry its contract type
  (:data:`bslip_ros.interfaces.WALKER_TOPICS`).
"""

from __future__ import annotations

import re

from rosbags.typesys import Stores, get_typestore

from bslip_ros.interfaces import WALKER_TOPICS

#: the allow-list: the message types of ROS 2 Jazzy's store, taken once from a fresh store
#: (rosbags' readers add a bag's own types to the shared TYPESTORE: never trusted here)
INSTALLED_TYPES = frozenset(t for t in get_typestore(Stores.ROS2_JAZZY).fielddefs
                            if "/msg/" in t)

#: rmw's limit for a fully qualified topic name minus its DDS prefix ``rt``
MAX_TOPIC_LENGTH = 255 - 2

_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_TYPE = re.compile(r"[a-z][a-z0-9_]*/msg/[A-Z][A-Za-z0-9]*")


def topic_name_problem(name: object) -> str | None:
    """Why ``name`` is not a valid fully qualified ROS 2 topic name, or None."""
    if not isinstance(name, str) or not name:
        return "must be a non-empty string"
    if len(name) > MAX_TOPIC_LENGTH:
        return f"has {len(name)} characters, at most {MAX_TOPIC_LENGTH} allowed"
    if not name.startswith("/"):
        return "must be absolute (start with '/')"
    if name == "/":
        return "names no topic"
    if name.endswith("/"):
        return "must not end with '/'"
    for token in name[1:].split("/"):
        if not token:
            return "must not contain '//'"
        if not _TOKEN.fullmatch(token):
            bad = next((c for c in token if not (c.isascii() and (c.isalnum() or c == "_"))),
                       None)
            if bad is not None:
                return f"contains {bad!r}: only letters, digits, '_' and '/' are allowed"
            return f"has a token {token!r} that starts with a digit"
    return None


def type_name_problem(msgtype: object) -> str | None:
    """Why ``msgtype`` is not a ``package/msg/Name`` message type name, or None."""
    if not isinstance(msgtype, str) or not _TYPE.fullmatch(msgtype):
        return (f"{str(msgtype)[:80]!r} is not a message type name of the form "
                "package/msg/Name")
    return None


def known_type(msgtype: str) -> bool:
    """True if ``msgtype`` is in the allow-list (module docstring)."""
    return type_name_problem(msgtype) is None and msgtype in INSTALLED_TYPES


def type_problem(msgtype: object) -> str | None:
    """Why ``msgtype`` cannot be used (bad form, or not in the allow-list), or None."""
    problem = type_name_problem(msgtype)
    if problem is not None:
        return problem
    if not known_type(str(msgtype)):
        return (f"{msgtype} is not a message type of the installed ROS 2 Jazzy message "
                "packages")
    return None


def contract_type(topic: str) -> str | None:
    """The contract type of a walker topic (``/ns/odom`` -> nav_msgs/msg/Odometry), or None
    for a topic that is not one of the walker's."""
    for name, msgtype in WALKER_TOPICS.items():
        rel = name.lstrip("/")
        if topic == "/" + rel or (not name.startswith("/") and topic.endswith("/" + rel)):
            return msgtype
    return None


def contract_type_problem(topic: str, msgtype: str) -> str | None:
    """Why ``topic`` may not carry ``msgtype`` (a walker topic of another type), or None."""
    expected = contract_type(topic)
    if expected is not None and msgtype != expected:
        return f"{topic} has type {msgtype}, the walker's {topic.rsplit('/', 1)[-1]} is " \
               f"{expected}"
    return None


def check_topics(topics: dict[str, str], known_types: bool = True,
                 contract: bool = True) -> str | None:
    """The first problem of a topic -> type table (invalid name, bad or unknown type, a
    walker topic of the wrong type), as one line naming the topic; None if all are fine."""
    for topic, msgtype in sorted(topics.items()):
        problem = topic_name_problem(topic)
        if problem is not None:
            return f"topic {topic[:80]!r} is not a valid ROS 2 topic name: it {problem}"
        problem = type_problem(msgtype) if known_types else type_name_problem(msgtype)
        if problem is not None:
            return f"topic {topic}: {problem}"
        if contract:
            problem = contract_type_problem(topic, msgtype)
            if problem is not None:
                return problem
    return None


def expand_topic(name: str, namespace: str = "/") -> str:
    """The absolute name of ``name`` in ``namespace`` (``odom`` in ``/robot1`` ->
    ``/robot1/odom``; an absolute name stays)."""
    if name.startswith("/"):
        return name
    return namespace.rstrip("/") + "/" + name


def parse_topic_list(entries: list[str], namespace: str = "/") -> list[tuple[str, str]]:
    """[(name as given, type)] of the ``topics`` entries (module docstring); ValueError
    naming the first bad entry: invalid name, unknown or malformed type, a duplicate."""
    out: list[tuple[str, str]] = []
    seen: dict[str, str] = {}
    for entry in entries:
        if not isinstance(entry, str):
            raise ValueError(f"topics entry {entry!r} is not a string")
        name, sep, msgtype = entry.partition(":")
        if not sep:
            msgtype = WALKER_TOPICS.get(name, "")
            if not msgtype:
                raise ValueError(f"topics entry {entry!r} refused: give a walker topic "
                                 f"({', '.join(WALKER_TOPICS)}) or 'name:pkg/msg/Type'")
        full = expand_topic(name, namespace)
        problem = topic_name_problem(full) if name and not name.startswith("~") \
            else "must be a plain topic name"
        if problem is not None:
            raise ValueError(f"topics entry {entry!r} refused: {name!r} is not a valid topic "
                             f"name: it {problem}")
        problem = type_problem(msgtype) or contract_type_problem(full, msgtype)
        if problem is not None:
            raise ValueError(f"topics entry {entry!r} refused: {problem}")
        if full in seen:
            raise ValueError(f"topics entry {entry!r} refused: {full} is listed twice "
                             f"({seen[full]!r} and {entry!r}); each topic is recorded once")
        seen[full] = entry
        out.append((name, msgtype))
    return out
