"""The results layer: every solved or measured quantity of bslip_ros as a typed record.

ROS-free and model-free (NumPy only): the model, the walk session, the CLI, the figures, the
bag analysis, the client and the nodes all build and read these records, and each record has
exactly one way to become JSON, a flat CSV row or a labelled array (a ROS
``Float64MultiArray``), and one way back (:class:`~.schema.Record`). Every JSON document has
a ``schema_version`` (:data:`SCHEMA_VERSION`). The schema, generated from the records, is
docs/results.md (``python -m bslip_ros.results.docs > docs/results.md``).
"""

from .events import FAILURE_REASONS, Event, EventKind, Failure
from .monitor import (
    CURVATURE_RESOLUTION,
    STRAIGHT_HEADING_CHANGE,
    STRAIGHT_SIGMAS,
    GaitMonitor,
    RadiusSummary,
    StrideGeometry,
    WalkingRadius,
    heading,
    stride_curvature,
    wrap_angle,
    yaw_from_quaternion,
)
from .reports import BagReport, EnergyCheck, StabilityReport, Stats, StrideTimes, Table1
from .schema import SCHEMA_VERSION, XC_FIELDS, XC_UNITS, Record, SchemaError, document
from .solution import Found, Solution
from .stride import EVENT_ORDER, RawStride

#: every record type, in the order of docs/results.md
RECORDS: tuple[type[Record], ...] = (
    Solution, Found, RawStride, Event, Failure, StrideGeometry, RadiusSummary, WalkingRadius,
    BagReport, StrideTimes, Stats, EnergyCheck, StabilityReport, Table1)

__all__ = [
    "CURVATURE_RESOLUTION", "EVENT_ORDER", "FAILURE_REASONS", "RECORDS", "SCHEMA_VERSION",
    "STRAIGHT_HEADING_CHANGE", "STRAIGHT_SIGMAS", "XC_FIELDS", "XC_UNITS", "BagReport",
    "EnergyCheck", "Event", "EventKind", "Failure", "Found", "GaitMonitor", "RadiusSummary",
    "RawStride", "Record", "SchemaError", "Solution", "StabilityReport", "Stats",
    "StrideGeometry", "StrideTimes", "Table1", "WalkingRadius", "document", "heading",
    "stride_curvature", "wrap_angle", "yaw_from_quaternion",
]
