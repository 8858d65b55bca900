"""The heading-feedback law (:mod:`examples.heading_feedback`) as a controller node.

Run from the repository root (one command; the law straightens config/circle.yaml)::

    bslip-bringup --controller examples.heading_controller:HeadingController --strides 60 \\
        --ros-args --params-file config/circle.yaml

The class is a :class:`bslip_ros.nodes.controller.PlacementController`: the built-in node
does the topics, stamps and parameters and calls :meth:`HeadingController.placement` at
every swing request. It answers in the ``heading`` frame with the walker's own alpha_i and
beta_i, the azimuth corrected by the law; it holds the heading of the first section (the
start). On a walker parameter update the law is derived anew for the new walker and keeps
its target and learnt correction.
"""

from __future__ import annotations

import sys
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
        """A law for the new walker; the target and the learnt correction carry over. If the
        new walker has no periodic gait to derive the law from, the old law stays."""
        try:
            law = HeadingFeedback(params)
        except Exception as exc:  # noqa: BLE001 - e.g. NoSolutionError; never kill the node
            if self.law is None:
                raise
            print(f"HeadingController: kept the previous law: {type(exc).__name__}: {exc}",
                  file=sys.stderr)
            return
        if self.law is not None:
            law.carry_over(self.law)
        self.params = params
        self.law = law

    def placement(self, leg: int, state: SwingRequest) -> PlacementAnswer:
        return self.law.direction(leg, state.heading), "heading"

    def __repr__(self) -> str:
        return f"HeadingController({self.law!r})"
