"""The recorder's topics: which topics, with which message class and readers (QoS).

``topics`` entries (:func:`parse_topic_entries`): a walker topic name (its type is known,
:data:`bslip_ros.interfaces.WALKER_TOPICS`) or ``name:pkg/msg/Type``, validated
(names, allow-listed types, no duplicates). Readers
(:func:`topic_readers`): all RELIABLE, KEEP_LAST ``qos_depth``; VOLATILE, except the
placement contract's ``leg{N}/swing`` and ``leg{N}/placement``, each read twice:
TRANSIENT_LOCAL (requests and placements that a TRANSIENT_LOCAL writer sent before the
recorder matched it are recorded too) and VOLATILE (a user's VOLATILE writer, which a
TRANSIENT_LOCAL reader cannot match), each message recorded once (:class:`RecentMessages`;
:mod:`bslip_ros.nodes.topic_qos`). ``/clock`` is recorded RELIABLE too (the simulator and
``bslip replay`` publish it reliably), unless ``clock_best_effort``.
"""

from __future__ import annotations

import importlib
import threading
from collections import deque

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from bslip_ros.bags.topics import parse_topic_list
from bslip_ros.interfaces import is_transient_local
from bslip_ros.nodes.parameters import NodeParameterError
from bslip_ros.nodes.topic_qos import contract_qos, stream_qos

#: A reader of one topic: (QoS, event callbacks or None).
Reader = tuple[QoSProfile, SubscriptionEventCallbacks | None]


def msg_class(msgtype: str) -> type:
    """The rclpy message class of ``pkg/msg/Name``."""
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def parse_topic_entries(entries: list[str], namespace: str = "/") -> list[tuple[str, str]]:
    """[(name, type)] of the ``topics`` entries: a walker topic (``odom``: its contract type)
    or ``name:pkg/msg/Type``; names valid after expansion in ``namespace``, types from the
    allow-list of installed message types (nothing is imported by a name from a parameter),
    no topic twice (:func:`bslip_ros.bags.topics.parse_topic_list`)."""
    try:
        specs = parse_topic_list([str(e) for e in entries], namespace)
        for _name, msgtype in specs:
            msg_class(msgtype)
    except ValueError as exc:
        raise NodeParameterError("topics", str(exc)) from None
    except (ImportError, AttributeError) as exc:
        raise NodeParameterError("topics", f"topics: message type {msgtype!r} has no "
                                 f"installed Python class ({type(exc).__name__})") from None
    return specs


def topic_readers(name: str, msgtype: str, depth: int, clock_best_effort: bool) -> list[Reader]:
    """The readers of topic ``name`` (see module docstring)."""
    if msgtype == "rosgraph_msgs/msg/Clock":
        reliability = (ReliabilityPolicy.BEST_EFFORT if clock_best_effort
                       else ReliabilityPolicy.RELIABLE)
        return [(QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                            reliability=reliability), None)]
    if is_transient_local(name):
        # the TRANSIENT_LOCAL reader expects VOLATILE writers it cannot match (its VOLATILE
        # twin records those): no incompatible-QoS warning for them
        quiet = SubscriptionEventCallbacks(incompatible_qos=lambda _status: None)
        return [(contract_qos(depth), quiet), (stream_qos(depth), None)]
    return [(stream_qos(depth), None)]


class RecentMessages:
    """The last ``size`` messages (serialized bytes) of one topic that has two readers (a
    TRANSIENT_LOCAL and a VOLATILE one): a TRANSIENT_LOCAL writer reaches both, and its
    message is recorded only the first time. (An exact repeat of a message within the last
    ``size`` is recorded once too.) Thread-safe."""

    def __init__(self, size: int = 4096) -> None:
        self._order: deque[bytes] = deque()
        self._set: set[bytes] = set()
        self._size = size
        self._lock = threading.Lock()

    def first(self, data: bytes) -> bool:
        """Whether ``data`` is new (and remember it)."""
        with self._lock:
            if data in self._set:
                return False
            self._set.add(data)
            self._order.append(data)
            if len(self._order) > self._size:
                self._set.discard(self._order.popleft())
            return True
