""":class:`RawStride`: the named view of the compiled kernel's stride tuple, built once.

The kernel (:func:`bslip_ros.model.kernel.stride_kernel`) returns ``(outcome, t_end, y_end,
foot1_end, ev_t (4,), ev_y (4, 6), ev_p (4, 3), n_rhs, dy (6, n), dfoot1 (3, n))``;
:meth:`RawStride.of` is the one place that reads it by position. Frame: world (REP 103),
states ``[x, y, z, vx, vy, vz]`` (m, m/s), time in s from the stride's start section.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .events import Event
from .schema import Record, value

#: The stride's events in the kernel's order: (kind, leg) of TD2, TO1, TD1, TO2.
EVENT_ORDER: tuple[tuple[str, int], ...] = (
    ("touchdown", 2), ("takeoff", 1), ("touchdown", 1), ("takeoff", 2))
#: The kernel's outcome of a stride that reached the next section.
OK = 0


@dataclass(frozen=True, eq=False)
class RawStride(Record):
    """One compiled stride from a Poincaré section to the next (or to its failure)."""

    KIND = "RawStride"
    ABOUT = "one compiled stride as the kernel returns it, by name"

    outcome: int = value("kernel outcome: 0 = reached the next section, else the failure "
                         "code (Failure.code)", kind="int")
    duration: float = value("time from the start section to the end (or the failure)", "s")
    y: np.ndarray = value("CoM state at the end", "m, m/s", kind="vector",
                          components=("x", "y", "z", "vx", "vy", "vz"))
    foot1: np.ndarray = value("leg 1's new stance foot at the end", "m", kind="vector",
                              components=("x", "y", "z"))
    event_t: np.ndarray = value("times of TD2, TO1, TD1, TO2 (NaN: not reached)", "s",
                                kind="vector", components=("td2", "to1", "td1", "to2"))
    n_rhs: int = value("right-hand-side evaluations", kind="int")
    #: CoM state at each event (4, 6) and contact points (4, 3), same order (not serialised)
    event_y: np.ndarray | None = None
    event_point: np.ndarray | None = None
    #: total derivatives of the end state (6, n) and of the new leg-1 foot (3, n) along the
    #: seeds, when the stride was seeded (not serialised)
    dy: np.ndarray | None = None
    dfoot1: np.ndarray | None = None

    @classmethod
    def of(cls, raw: Sequence) -> RawStride:
        """The view of a kernel tuple (8 or 10 entries)."""
        return cls(int(raw[0]), float(raw[1]), raw[2], raw[3], raw[4], int(raw[7]),
                   raw[5], raw[6], raw[8] if len(raw) > 8 else None,
                   raw[9] if len(raw) > 9 else None)

    @property
    def ok(self) -> bool:
        """Whether the stride reached the next section."""
        return self.outcome == OK

    def events(self) -> tuple[Event, ...]:
        """The events reached, in order (copies of the kernel's arrays)."""
        return tuple(
            Event(kind, leg, float(self.event_t[i]), self.event_point[i].copy(),
                  self.event_y[i].copy())
            for i, (kind, leg) in enumerate(EVENT_ORDER) if not math.isnan(self.event_t[i]))

    def footholds(self, foot1_start: np.ndarray) -> list[np.ndarray]:
        """[p1, p2, p1'] in order of contact: leg 1's start foot, then TD2's and TD1's
        points (the step width's footholds)."""
        return [np.asarray(foot1_start, dtype=float), self.event_point[0], self.event_point[2]]
