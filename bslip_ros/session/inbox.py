"""Placements received from outside, matched to swing requests by stamp (ROS-free).

A front end that gets its placements over a transport (the simulator node over DDS) puts
every answer here with its stamp (integer ns, as on the wire) and takes the one for the
open request: in ``lockstep`` the answer stamped exactly with the request (the offline
stride map, deterministically), otherwise the latest answer received for that leg. When
nothing fits, :meth:`PlacementInbox.diagnose` says precisely why ("placements for leg 2
arrive stamped 12.301 s, the request was 0.274 s").
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

#: answers remembered per leg for stamp matching
MEMORY = 256


@dataclass(frozen=True)
class Answer:
    """A placement as received: ``stamp_ns``, ``direction`` (3 floats), ``frame`` name."""

    stamp_ns: int
    direction: tuple[float, float, float]
    frame: str


def seconds(stamp_ns: int) -> str:
    """A stamp for a message: ``"12.301 s"`` (ms resolution; more digits if needed)."""
    text = f"{stamp_ns * 1e-9:.3f}"
    if int(round(float(text) * 1e9)) != stamp_ns:
        text = f"{stamp_ns * 1e-9:.9f}"
    return f"{text} s"


class PlacementInbox:
    """Answers per leg, by stamp (see module docstring)."""

    def __init__(self, memory: int = MEMORY) -> None:
        self.memory = int(memory)
        self._by_stamp: dict[int, OrderedDict[int, Answer]] = {1: OrderedDict(),
                                                               2: OrderedDict()}
        self._latest: dict[int, Answer | None] = {1: None, 2: None}
        #: answers received per leg (since the start)
        self.received = {1: 0, 2: 0}

    def put(self, leg: int, answer: Answer) -> None:
        memory = self._by_stamp[leg]
        memory[answer.stamp_ns] = answer
        memory.move_to_end(answer.stamp_ns)
        while len(memory) > self.memory:
            memory.popitem(last=False)
        self._latest[leg] = answer
        self.received[leg] += 1

    def take(self, leg: int, stamp_ns: int, lockstep: bool) -> Answer | None:
        """The answer for leg ``leg``'s request stamped ``stamp_ns``: exactly that stamp in
        lockstep (consumed), else the latest received (kept for later requests)."""
        if lockstep:
            return self._by_stamp[leg].pop(stamp_ns, None)
        return self._latest[leg]

    def forget_latest(self, leg: int) -> None:
        """Drop the latest answer of ``leg`` (it was refused: do not apply it again)."""
        self._latest[leg] = None

    def diagnose(self, leg: int, stamp_ns: int) -> str:
        """Why no answer fits leg ``leg``'s request stamped ``stamp_ns``."""
        latest = self._latest[leg]
        if latest is None:
            return f"no placement for leg {leg} has arrived yet"
        return (f"placements for leg {leg} arrive stamped {seconds(latest.stamp_ns)}, "
                f"the request was {seconds(stamp_ns)}")
