"""Typed Python access to a running walker's nodes: ``from bslip_ros.client import WalkerClient``.

See :mod:`bslip_ros.client.walker_client` (the calls) and :mod:`bslip_ros.client.results`
(the answers), and docs/client.md.
"""

from bslip_ros.client.results import (
    CallResult,
    GetParametersResult,
    Outcome,
    ParameterOutcome,
    ParametersResult,
    PeriodicSolutionResult,
    RecordingResult,
    ResetResult,
    WalkingRadiusResult,
)
from bslip_ros.client.walker_client import WalkerClient

__all__ = [
    "CallResult", "GetParametersResult", "Outcome", "ParameterOutcome", "ParametersResult",
    "PeriodicSolutionResult", "RecordingResult", "ResetResult", "WalkerClient",
    "WalkingRadiusResult",
]
