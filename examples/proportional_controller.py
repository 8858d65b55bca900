"""The proportional heading law of :mod:`examples.session_heading` as a controller node.

    bslip-controller --controller examples.proportional_controller:ProportionalHeading \\
        --ros-args --params-file config/circle.yaml

(docs/session.md). The node gives the class the walker (``self.params``) and itself
(``self.node``: logger, parameters, publishers); the law is the session's, unchanged.
"""

from bslip_ros.nodes.controller import PlacementAnswer, PlacementController
from bslip_ros.session import SwingRequest
from examples.session_heading import heading_law


class ProportionalHeading(PlacementController):
    """:func:`examples.session_heading.heading_law` at every swing request."""

    def placement(self, leg: int, state: SwingRequest) -> PlacementAnswer:
        return heading_law(leg, state.t, state.y, self.params).direction, "heading"

    def __repr__(self) -> str:
        return "ProportionalHeading()"
