"""QoS profiles between rclpy and a bag's ``offered_qos_profiles`` (rosbags' ``Qos``).

rosbag2 records, per topic, the QoS its publishers offered (metadata.yaml
``offered_qos_profiles``; the enum values are rmw's, the same in rclpy and rosbags); ``ros2
bag play`` and ``bslip replay`` offer them again. :func:`offered_profiles` reads them from the
graph (the publishers of a topic, this node's own excepted), :func:`to_bag_qos` converts one,
:func:`replay_qos` turns the recorded profiles back into the QoS a replaying writer offers
(their reliability and durability; history KEEP_LAST ``depth``: the graph does not tell a
writer's depth).
"""

from __future__ import annotations

from collections.abc import Sequence

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)


def _time(duration) -> QosTime:  # noqa: ANN001 - rclpy Duration
    return QosTime(*divmod(int(duration.nanoseconds), 1_000_000_000))


def to_bag_qos(qos: QoSProfile) -> Qos:
    """rosbags' ``Qos`` of an rclpy profile (as rosbag2 writes it)."""
    return Qos(history=QosHistory(int(qos.history)), depth=int(qos.depth),
               reliability=QosReliability(int(qos.reliability)),
               durability=QosDurability(int(qos.durability)), deadline=_time(qos.deadline),
               lifespan=_time(qos.lifespan), liveliness=QosLiveliness(int(qos.liveliness)),
               liveliness_lease_duration=_time(qos.liveliness_lease_duration),
               avoid_ros_namespace_conventions=bool(qos.avoid_ros_namespace_conventions))


def offered_profiles(node: Node, topic: str) -> list[Qos]:
    """The QoS offered by the publishers of ``topic`` now (``node``'s own excepted)."""
    own = (node.get_name(), node.get_namespace())
    return [to_bag_qos(info.qos_profile) for info in node.get_publishers_info_by_topic(topic)
            if (info.node_name, info.node_namespace) != own]


def replay_qos(recorded: Sequence[Qos], depth: int, fallback: QoSProfile) -> QoSProfile:
    """The QoS to replay a topic with: reliable only if every recorded publisher was (else
    best-effort), transient-local only if every one was; ``fallback`` when none was
    recorded."""
    if not recorded:
        return fallback
    reliable = all(q.reliability == QosReliability.RELIABLE for q in recorded)
    latched = all(q.durability == QosDurability.TRANSIENT_LOCAL for q in recorded)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(depth),
                      reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)
