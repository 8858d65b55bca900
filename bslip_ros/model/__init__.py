"""The numerical core of bslip_ros: the 3D BSLIP walker of Maus & Seyfarth.

Pure Python + NumPy/SciPy/Numba, never rclpy. SI units, angles in radians, REP 103 world
frame (x forward, y left, z up); leg 1 = the right leg, leg 2 = the left leg; azimuths β, ζ
towards the right (docs/model.md). One compiled kernel (:mod:`.kernel`) holds contact, events,
failure reasons and sensitivities. See docs/core_api.md.
"""

from .coords import energy, heading, reduced, state_to_xc, wrap_angle, xc_from_reduced, xc_to_state
from .disturbance import (
    DIRECTIONS,
    DisturbanceError,
    GroundProfile,
    GroundStep,
    Push,
    Schedule,
)
from .gait import GaitMetrics, curvature_from_sections, gait_metrics, radius_from_curvature
from .jit_cache import prepare_cache as _prepare_cache
from .mirror import mirror_section, mirrored
from .params import CONFIGS, ParameterError, WalkerParams, reference_walker
from .periodic import (
    BranchPath,
    NoSolutionError,
    PeriodicSensitivity,
    PeriodicSolution,
    ReducedMap,
    continue_to,
    find_periodic,
    find_periodic_all,
    newton,
    periodic_sensitivity,
    reference_solution,
    solution_at,
    solve_from,
    solve_from_mirror,
)
from .policies import (
    BO,
    WO,
    Frame,
    Placement,
    PlacementError,
    Policy,
    heading_direction,
    leg_direction,
    policy_from_name,
    validate_placement,
)
from .results import Event, Failure, FailureReason, Phase, StrideResult, failure_from_code
from .sensitivity import StrideSensitivity, stride_sensitivity
from .stability import FullStability, WOTransfer, full_state_eigenvalues, stability_6d, wo_transfer
from .stride import stride
from .trajectory import Trajectory, simulate
from .walker import Walker, leg_forces

# the kernel compiles lazily, on first call: before that, reuse the compiled kernel of an
# identical copy (colcon test) or say on stderr that it compiles now (jit_cache)
_prepare_cache()

__all__ = [
    "BO", "BranchPath", "CONFIGS", "DIRECTIONS", "DisturbanceError", "GroundProfile",
    "GroundStep", "Push", "Schedule", "Event", "Failure", "FailureReason", "Frame",
    "FullStability", "GaitMetrics",
    "NoSolutionError", "ParameterError", "PeriodicSensitivity", "PeriodicSolution", "Phase",
    "Placement", "PlacementError", "Policy", "ReducedMap", "StrideResult",
    "StrideSensitivity", "Trajectory", "WO", "WOTransfer", "Walker", "WalkerParams", "continue_to",
    "curvature_from_sections", "energy", "failure_from_code", "find_periodic",
    "find_periodic_all",
    "full_state_eigenvalues", "gait_metrics",
    "heading", "heading_direction", "leg_direction", "leg_forces", "mirror_section", "mirrored",
    "newton", "periodic_sensitivity", "policy_from_name", "radius_from_curvature", "reduced",
    "reference_solution", "reference_walker", "simulate", "solution_at", "solve_from",
    "solve_from_mirror",
    "stability_6d", "state_to_xc", "stride", "stride_sensitivity", "validate_placement",
    "wo_transfer", "wrap_angle", "xc_from_reduced", "xc_to_state",
]
