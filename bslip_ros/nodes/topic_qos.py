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

Every one of these is overridable per topic and entity (rclpy's ``QoSOverridingOptions``,
:func:`overridable`): ``qos_overrides.<topic>.<publisher|subscription>[_<id>].<policy>``
with policy ``history``, ``depth``, ``reliability``, ``durability`` (topic = the fully
qualified name, e.g. ``qos_overrides./robot1/odom.publisher.reliability: best_effort``: the
500 Hz streams may be offered best-effort; then the recorder's subscription must ask for
best-effort too, ``...odom.subscription.reliability: best_effort``, or it does not match).
A bad override is refused at start-up (:mod:`bslip_ros.parameters.ros_args`, exit 2).
"""

from __future__ import annotations

from rcl_interfaces.msg import SetParametersResult
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSPolicyKind,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.qos_overriding_options import QoSOverridingOptions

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


#: the QoS policies a user may override on every walker topic
OVERRIDABLE = (QoSPolicyKind.HISTORY, QoSPolicyKind.DEPTH, QoSPolicyKind.RELIABILITY,
               QoSPolicyKind.DURABILITY)


def _valid(qos: QoSProfile) -> SetParametersResult:
    if qos.history == HistoryPolicy.KEEP_LAST and qos.depth < 1:
        return SetParametersResult(successful=False,
                                   reason=f"depth = {qos.depth}: KEEP_LAST needs depth >= 1")
    return SetParametersResult(successful=True)


def overridable(entity_id: str | None = None) -> QoSOverridingOptions:
    """``qos_overriding_options`` of a walker publisher or subscription: history, depth,
    reliability and durability from ``qos_overrides.<topic>...`` (module docstring);
    ``entity_id`` tells two readers of one topic apart (``subscription_<id>``)."""
    return QoSOverridingOptions(OVERRIDABLE, callback=_valid, entity_id=entity_id)
