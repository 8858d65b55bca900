"""One walker per graph unless namespaced: detect a second publisher of the walker's topics.

Two simulators started with the same names on one ROS domain (no namespace, no remap) publish
the same ``odom`` and ``leg{N}/swing`` topics, and each takes the other's controller answers
on ``leg{N}/placement``: their walks exchange foot placements silently (issue 24: a straight
walker measured r = 39.3 m next to a circle). :class:`SameNameGuard` asks the graph how many
publishers each of the simulator's own topics has; more than one (this node's included) means
another walker (or a ``bslip replay``) publishes there. The simulator's documented choice
(:mod:`bslip_ros.nodes.simulator`): it does not start walking before the guard has looked
once after a discovery window (:data:`DISCOVERY_S`), and it holds (no samples, no swing
requests), with an ERROR in the log and on ``diagnostics`` every second, while another
publisher is there; it walks on when that one is gone. Checked every :data:`PERIOD_S`.
A SIGKILLed walker stays in the graph until its DDS participant lease expires (Fast DDS:
~20 s): a simulator restarted at once holds until then, the ERROR naming the stale node.
"""

from __future__ import annotations

from collections.abc import Sequence

from rclpy.node import Node

#: wall seconds the graph is given to discover the others before the first check
DISCOVERY_S = 0.5
#: wall seconds between checks during the walk
PERIOD_S = 0.5


class SameNameGuard:
    """Counts the publishers of ``topics`` (resolved names) that only one walker may have."""

    def __init__(self, node: Node, topics: Sequence[str]) -> None:
        self._node = node
        self.topics = tuple(topics)

    def problem(self) -> str | None:
        """A one-line error naming the topic and its publishers, or None if we are alone."""
        for topic in self.topics:
            try:
                infos = self._node.get_publishers_info_by_topic(topic)
            except Exception:  # noqa: BLE001 - graph query during shutdown: nothing to say
                return None
            if len(infos) > 1:
                who = sorted(f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos)
                return (f"another walker on this graph: {len(infos)} publishers on {topic} "
                        f"({', '.join(who)}); two walkers with the same topic names answer "
                        "each other's swing requests: give each its own namespace "
                        "(--ros-args -r __ns:=/robot1) or ROS_DOMAIN_ID. Holding until it "
                        "is gone")
        return None
