"""Dense trajectories over several strides, for plots, bag checks and the simulator.

:func:`simulate` runs a :class:`~bslip_ros.model.walker.Walker` from the Poincaré section
for ``n_strides`` strides (or until the motion fails) and collects every sample: time (s),
CoM state (m, m/s, world), the force of each leg on the CoM (N, world; zero in swing), the
legs in contact, the events with their foot points, and the section states.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .params import WalkerParams
from .policies import BO, Policy
from .results import Event, Failure
from .walker import Walker


@dataclass(frozen=True)
class Trajectory:
    """Samples ``t`` (n,), ``y`` (n, 6), ``forces`` (n, 2, 3), ``contact`` (n, 2) bool;
    ``events`` in order; ``sections`` (m, 6) CoM states at each stride start (the first is
    the initial state) with ``section_times`` (m,); ``failure`` (None if every stride
    completed); ``initial_foot`` the leg-1 foot at the start."""

    t: np.ndarray
    y: np.ndarray
    forces: np.ndarray
    contact: np.ndarray
    events: tuple[Event, ...]
    sections: np.ndarray
    section_times: np.ndarray
    failure: Failure | None
    initial_foot: np.ndarray

    @property
    def footholds(self) -> np.ndarray:
        """(k, 3) touchdown points in order, starting with the initial leg-1 foot."""
        return np.array([self.initial_foot]
                        + [e.point for e in self.events if e.kind == "touchdown"])

    @property
    def n_strides(self) -> int:
        return len(self.sections) - 1


def simulate(params: WalkerParams, xc: Sequence[float], n_strides: int = 1,
             dt_out: float = 0.001, policy: Policy | None = None, heading: float = 0.0,
             position: Sequence[float] = (0.0, 0.0)) -> Trajectory:
    """Run ``n_strides`` strides from x_c (SS on leg 1, velocity heading ``heading`` rad,
    leg-1 foot at ``position`` m) with samples every ``dt_out`` s."""
    if int(n_strides) != n_strides or n_strides < 1:
        raise ValueError(f"n_strides = {n_strides!r} is out of range: must be an integer >= 1")
    policy = BO() if policy is None else policy
    walker = Walker.from_xc(params, xc, heading=heading, position=position)
    initial_foot = walker.feet[1].copy()
    events: list[Event] = []
    ts, ys, fs, cs = [np.array([walker.t])], [walker.y[None, :].copy()], \
        [walker.forces()[None]], [np.array([[True, False]])]
    sections, section_times = [walker.y.copy()], [walker.t]
    failure = None
    for _ in range(int(n_strides)):
        for _phase in range(4):
            leg = walker.needs_placement
            if leg is not None:
                walker.place(leg, policy(leg, walker.t, walker.y.copy(), params))
            phase = walker.run_phase(dt_out)
            contact = np.zeros((len(phase.t), 2), dtype=bool)
            for leg in phase.stance:
                contact[:, leg - 1] = True
            ts.append(phase.t)
            ys.append(phase.y)
            fs.append(phase.forces)
            cs.append(contact)
            if phase.failure is not None:
                failure = phase.failure
                break
            events.append(phase.event)
        if failure is not None:
            break
        sections.append(walker.y.copy())
        section_times.append(walker.t)
    return Trajectory(np.concatenate(ts), np.concatenate(ys), np.concatenate(fs),
                      np.concatenate(cs), tuple(events), np.array(sections),
                      np.array(section_times), failure, initial_foot)
