"""Analyzer: records the walker's topics into an MCAP bag and answers gait questions.

``bslip-analyzer`` runs two nodes in one process: the recorder
(:mod:`bslip_ros.nodes.recorder_node`, node ``bslip_analyzer``: every parameter of the
executable, ``~/start_recording``, ``~/stop_recording``) and the gait service
(:mod:`bslip_ros.nodes.gait_service`: ``~/find_periodic_solution``, ``~/walking_radius`` and
``~/periodic_solution`` under the same name, served by ``bslip_analyzer_queries`` in its own
thread from the recorder's walker parameters), so names, parameters and answers are those of
one analyzer node; a solve never delays a recorded message. docs/nodes.md.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

from rclpy.node import Node

from bslip_ros.nodes.gait_service import GaitServiceNode
from bslip_ros.nodes.recorder_node import PROG, RecorderNode, close_bags, executor_of
from bslip_ros.nodes.runner import run_nodes


def analyzer_factories(recorder_class: type[RecorderNode] = RecorderNode,
                       **kwargs: object) -> list[Callable[[], Node]]:
    """The analyzer's node factories for :func:`~bslip_ros.nodes.runner.run_nodes`: the
    recorder (``recorder_class``, e.g. the managed one; ``kwargs`` go to it), then its gait
    service (spinning in its own thread)."""
    built: list[RecorderNode] = []

    def recorder() -> RecorderNode:
        built.append(recorder_class(**kwargs))
        return built[-1]

    def gait_service() -> GaitServiceNode:
        node = GaitServiceNode(owner=built[-1])
        node.spin_in_thread()
        return node

    return [recorder, gait_service]


def main(args: list[str] | None = None) -> int:
    """Run the analyzer until SIGINT / SIGTERM; the bag is always closed. Returns exit status.
    With ``managed: true`` the recorder is a lifecycle node (:mod:`bslip_ros.nodes.managed`)."""
    from bslip_ros.nodes.managed import recorder_class

    factories = analyzer_factories(recorder_class(sys.argv if args is None else args))
    return run_nodes(factories, PROG, args, on_exit=close_bags, executor=executor_of,
                     description=__doc__.split("\n\n")[0])


if __name__ == "__main__":
    sys.exit(main())
