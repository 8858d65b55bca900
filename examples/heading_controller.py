"""The heading-feedback law (:mod:`examples.heading_feedback`) as a controller node.

Run from the repository root (one command; the law straightens config/circle.yaml)::

    bslip-bringup --controller examples.heading_controller:HeadingController --strides 60 \\
        --ros-args --params-file config/circle.yaml

The class is a :class:`bslip_ros.nodes.controller.PlacementController`: the built-in node
does the topics, stamps and parameters and calls :meth:`HeadingController.placement` at
every swing request. It answers in the ``heading`` frame with the walker's own alpha_i and
beta_i, the azimuth corrected by the law. Parameter ``heading_target_deg`` is not needed:
the heading at the first section is held.
"""

from __future__ import annotations

from collections.abc import Mapping

from bslip_ros.model import WalkerParams
from bslip_ros.nodes.controller import PlacementAnswer, PlacementController
from bslip_ros.session import SwingRequest
from examples.heading_feedback import HeadingFeedback


class HeadingController(PlacementController):
    """BO placement with the PI heading correction of :class:`HeadingFeedback`."""

    def __init__(self) -> None:
        self.law: HeadingFeedback | None = None

    def configure(self, params: WalkerParams, values: Mapping[str, object]) -> None:
        target = self.law.target if self.law is not None else None
        self.params = params
        self.law = HeadingFeedback(params, target=target)

    def placement(self, leg: int, state: SwingRequest) -> PlacementAnswer:
        return self.law.direction(leg, state.heading), "heading"

    def __repr__(self) -> str:
        return f"HeadingController({self.law!r})"
