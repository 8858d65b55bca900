"""QoS of every bslip service: a request queue deep enough for a burst of callers.

rclpy's default service QoS keeps the last 10 requests: a burst of more callers than that,
arriving while the node is busy for a moment (a solve, a loaded machine), loses the rest
silently and their clients wait forever. With :data:`SERVICE_QUEUE_DEPTH` the DDS reader of
each service keeps up to 1000 requests (a few hundred bytes each for std_srvs/Trigger) until
the node takes them, and the response writer keeps as many answers until they are delivered.
The documented burst: up to 1000 outstanding requests per service, from any number of
clients; the nodes take a request in microseconds (heavy work goes to a bounded worker,
:mod:`bslip_ros.nodes.request_worker`), so every one of them gets exactly one answer.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: KEEP_LAST depth of every service's request and response queues
SERVICE_QUEUE_DEPTH = 1000


def service_qos() -> QoSProfile:
    """RELIABLE, VOLATILE, KEEP_LAST :data:`SERVICE_QUEUE_DEPTH` (the ROS services default
    apart from the depth)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SERVICE_QUEUE_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
