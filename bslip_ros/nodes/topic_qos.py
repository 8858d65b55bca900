"""QoS of the walker's topics: RELIABLE, KEEP_LAST ``depth``; VOLATILE or TRANSIENT_LOCAL.

Every writer and recorder of the walker's topics is RELIABLE with a KEEP_LAST history of
``qos_depth`` samples (the writer's repair window). Durability:

- the placement contract's topics (``leg{N}/swing``, ``leg{N}/placement``,
  :data:`bslip_ros.interfaces.TRANSIENT_LOCAL_TOPICS`) are written TRANSIENT_LOCAL: a reader
  that asks for TRANSIENT_LOCAL and matches late (a recorder started after the walk, a
  controller restarted during a hold) first gets the last ``depth`` samples the writer sent.
  A VOLATILE reader matches such a writer too and gets only what is sent after matching;
  a TRANSIENT_LOCAL reader does *not* match a VOLATILE writer (DDS: the offered durability
  must be at least the requested one), so every writer of these topics uses
  :func:`contract_qos`;
- every other topic is VOLATILE (:func:`stream_qos`).
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from bslip_ros.interfaces import is_transient_local


def stream_qos(depth: int) -> QoSProfile:
    """RELIABLE, KEEP_LAST ``depth``, VOLATILE."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(depth),
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def contract_qos(depth: int) -> QoSProfile:
    """RELIABLE, KEEP_LAST ``depth``, TRANSIENT_LOCAL: swing requests and placements."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(depth),
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def topic_qos(name: str, depth: int) -> QoSProfile:
    """The QoS of the walker topic ``name`` (any namespace): :func:`contract_qos` for the
    placement contract's topics, else :func:`stream_qos`."""
    return contract_qos(depth) if is_transient_local(name) else stream_qos(depth)
