"""The ROS-free walk session: a walker, its swing requests and placements, typed records.

See :mod:`bslip_ros.session.walk` and docs/placement.md. Front ends (the simulator node, the
Gymnasium env, the client's offline runs) sit on :class:`WalkSession`; none of them knows
contact, which is the kernel's (:class:`bslip_ros.model.Walker`).
"""

from bslip_ros.results import Event, EventKind, Failure

from .records import (
    TERMINATIONS,
    DisturbanceKind,
    DisturbanceRecord,
    EventRecord,
    FailureRecord,
    PlacementRecord,
    PlacementSource,
    Record,
    Refusal,
    Sample,
    SessionState,
    StrideRecord,
    SwingRequest,
)
from .walk import PlacementPolicy, SwingHook, WalkSession, frame_name, make_placement

__all__ = [
    "TERMINATIONS", "DisturbanceKind", "DisturbanceRecord", "Event", "EventKind", "EventRecord",
    "Failure", "FailureRecord", "PlacementPolicy", "PlacementRecord", "PlacementSource", "Record",
    "Refusal", "Sample", "SessionState", "StrideRecord", "SwingHook", "SwingRequest",
    "WalkSession", "frame_name", "make_placement",
]
