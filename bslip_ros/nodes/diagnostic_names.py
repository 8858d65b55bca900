"""Diagnostics by the ROS conventions: where, under which name, for which hardware.

Every bslip node publishes ``diagnostic_msgs/DiagnosticArray`` on the absolute
``/diagnostics`` (:data:`bslip_ros.interfaces.DIAGNOSTICS`), where diagnostic_aggregator and
monitors listen, also for a walker in a namespace. A status is named ``<node>: <what>``
(:func:`status_name`: the node's fully qualified name without the leading slash, so two
walkers' ``robot1/bslip_simulator: walker`` and ``robot2/bslip_simulator: walker`` stay apart
in an aggregator, which keys statuses by name) and its ``hardware_id`` is the walker: the
namespace of its nodes (:func:`hardware_id`, ``/robot1``; ``/`` in the root namespace).
Levels as diagnostic_aggregator reads them: OK (walking, waiting for subscribers, done),
WARN (a refused placement or parameter update: the walk goes on), ERROR (a failed walk, an
overdue placement, a storage failure); STALE is left to the aggregator (no update).

A recorder keeps no other walker's statuses (:func:`own_statuses`): a bag of ``/robot1``
holds no ``/robot2`` diagnostics although both are on one topic.
"""

from __future__ import annotations

from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.serialization import deserialize_message


def status_name(node: Node, what: str) -> str:
    """``<namespace/node>: <what>``, e.g. ``robot1/bslip_simulator: walker``."""
    return f"{node.get_fully_qualified_name().lstrip('/')}: {what}"


def hardware_id(node: Node) -> str:
    """The walker of ``node``: its namespace (``/robot1``; ``/`` for the root namespace)."""
    return node.get_namespace()


def own_statuses(node: Node) -> Callable[[bytes], bool]:
    """A filter of serialized DiagnosticArray messages: False only when every status is of
    another walker (a ``hardware_id`` that is a namespace, ``/...``, not ``node``'s); a
    status of this walker or of no walker (another package's, a test's) is kept."""
    mine = hardware_id(node)

    def keep(data: bytes) -> bool:
        try:
            msg = deserialize_message(data, DiagnosticArray)
        except Exception:  # noqa: BLE001 - not ours to judge: record it
            return True
        return not msg.status or any(
            s.hardware_id == mine or not s.hardware_id.startswith("/") for s in msg.status)

    return keep
