"""What a phase or a stride of the walker produces: events, failures, results.

Frame: world (REP 103), state ``y = [x, y, z, vx, vy, vz]`` (m, m/s), time in s. Leg 1 is the
right leg, leg 2 the left leg. :class:`~bslip_ros.results.Event` and
:class:`~bslip_ros.results.Failure` are the results layer's records, shared with the walk
session; this module names the kernel's outcome codes (:class:`FailureReason`) and builds a
Failure from one (:func:`failure_from_code`).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from bslip_ros.results import Event, Failure

from . import kernel as kn

__all__ = ["Event", "Failure", "FailureReason", "Phase", "StrideResult", "failure_from_code"]


class FailureReason(IntEnum):
    """Why a motion is not a walk (the values are the compiled kernel's outcome codes)."""

    #: the stance leg unloaded in single support (the walker would fly)
    FLIGHT = kn.FAIL_FLIGHT
    #: the CoM fell below half the shorter rest length
    FALL = kn.FAIL_FALL
    #: the swing leg did not touch down within the maximum phase duration
    NO_TOUCHDOWN = kn.FAIL_NO_TOUCHDOWN
    #: the trailing leg did not take off within the maximum phase duration
    NO_TAKEOFF = kn.FAIL_NO_TAKEOFF
    #: the leading leg was unloaded (force clipped at 0) when the trailing leg took off:
    #: no leg in contact, a flight out of double support
    LEADING_LEG_UNLOADED = kn.FAIL_LEADING_LEG_UNLOADED
    #: the integration step collapsed or the state became non-finite
    NUMERICAL = kn.FAIL_NUMERICAL

    @property
    def label(self) -> str:
        """snake_case name, e.g. ``"no_touchdown"`` (a Failure's ``reason``)."""
        return self.name.lower()


_DETAILS = {
    FailureReason.FLIGHT: "stance leg {s} unloaded in single support",
    FailureReason.FALL: "CoM height fell below half the shorter rest length",
    FailureReason.NO_TOUCHDOWN: "leg {w} did not touch down within {tmax:g} s of single support",
    FailureReason.NO_TAKEOFF: "leg {s} did not take off within {tmax:g} s of double support",
    FailureReason.LEADING_LEG_UNLOADED: "leg {s} took off while leg {w} was unloaded",
    FailureReason.NUMERICAL: "integration step size underflow or non-finite state",
}


def failure_from_code(code: int, t: float, stance: int | None = None,
                      other: int | None = None) -> Failure:
    """The Failure of a kernel outcome ``code`` at model time ``t`` (s); ``stance``/``other``:
    the legs (1, 2) concerned."""
    reason = FailureReason(int(code))
    detail = _DETAILS[reason].format(s=stance, w=other, tmax=kn.T_PHASE_MAX)
    return Failure(reason.label, float(t), detail, int(reason))


@dataclass(frozen=True)
class StrideResult:
    """Result of one stride from a section: final CoM state ``y`` (6,), new leg-1 foot
    ``foot1`` (3,), ``events`` (TD2, TO1, TD1, TO2), ``duration`` (s), ``failure`` (None on a
    valid stride), ``n_rhs`` right-hand-side evaluations."""

    y: np.ndarray
    foot1: np.ndarray
    events: tuple[Event, ...]
    duration: float
    failure: Failure | None
    n_rhs: int = 0

    @property
    def ok(self) -> bool:
        return self.failure is None


@dataclass
class Phase:
    """One contact phase: samples ``t`` (n,), ``y`` (n, 6), ``forces`` (n, 2, 3) (force of
    leg 1/2 on the CoM, N, world; zero in swing or while unloaded), the legs in ``stance``
    during it, the ``event`` that ended it (None on failure) and ``failure`` (None on
    success). The end instant is the last sample."""

    t: np.ndarray
    y: np.ndarray
    forces: np.ndarray
    stance: tuple[int, ...]
    event: Event | None
    failure: Failure | None = None
    n_rhs: int = 0

    @property
    def is_double_support(self) -> bool:
        return len(self.stance) == 2
