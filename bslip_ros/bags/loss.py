"""Messages lost between the simulator and a recorder, counted from the recording itself.

The simulator counts every message it publishes per topic and puts the counts into each of its
``diagnostics`` messages (``published <topic>`` keys, the message stamped with the latest
published stamp, :mod:`bslip_ros.nodes.simulator`). A recorder (the analyzer live, or
``analyze-bag`` offline from the bag) feeds :class:`LossCounter` every message it records, in
arrival (file) order: each simulator diagnostics message is a *checkpoint* (N published on
topic X up to stamp t); once the recorder has a message of X stamped after t (messages of one
topic arrive in order), every message of X up to t that will ever arrive has arrived, so

    lost_X = (N - N_0) - (recorded_X(<= t) - recorded_X(<= t_0))

with checkpoint 0 the first one recorded after the topic's first message (a recorder that
starts or matches late does not count what was published before it as lost).
:meth:`LossCounter.finish` evaluates the checkpoints still open with everything recorded so
far (the end of a bag, a stopped recorder). The count is exact
when the simulator's diagnostics themselves arrive; messages published after the last
recorded checkpoint are not covered (at most one ``diagnostics_period``). ``/diagnostics``
itself is not checked (other nodes publish there too).

ROS-free: the caller extracts ``published`` counts from a DiagnosticArray
(:func:`published_counts`, any object with ``status[].name/values[].key/value``).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

#: status names that carry the simulator's counts (``bslip_simulator`` or a renamed node)
SOURCE_MARK = "simulator"
PUBLISHED = "published "
#: topics never checked (shared by several publishers)
UNCHECKED = ("diagnostics",)


def published_counts(msg: object) -> dict[str, int] | None:
    """``{topic: published}`` of a simulator DiagnosticArray, or None if it holds none."""
    for status in getattr(msg, "status", ()):
        if SOURCE_MARK not in str(getattr(status, "name", "")):
            continue
        counts = {}
        for kv in getattr(status, "values", ()):
            key = str(kv.key)
            if key.startswith(PUBLISHED):
                try:
                    counts[key[len(PUBLISHED):]] = int(kv.value)
                except ValueError:
                    continue
        if counts:
            return counts
    return None


#: recent stamps kept per topic, to count the messages recorded after a checkpoint that
#: arrived late (its diagnostics message overtaken by the topic's own messages)
RECENT = 20_000


@dataclass
class _Topic:
    recorded: int = 0
    pending: deque = field(default_factory=deque)  # (published, stamp_ns)
    recent: deque = field(default_factory=lambda: deque(maxlen=RECENT))  # stamps, in order
    baseline: tuple[int, int] | None = None  # (published, recorded) at checkpoint 0
    lost: int = 0
    first: int = 0  # stamp of the first recorded message

    def evaluate(self, published: int, stamp_ns: int) -> None:
        """Checkpoint (``published`` up to ``stamp_ns``) against what was recorded. A message
        stamped exactly ``stamp_ns`` counts as published before the diagnostics (the
        simulator stamps them with its last sample's stamp); the baseline's recorded count
        is capped at its published count (the status that ends a hold says 0 published and
        precedes the first sample, stamped alike)."""
        if self.baseline is None:
            self.baseline = (published, min(published, self.recorded_up_to(stamp_ns)))
            return
        n0, r0 = self.baseline
        self.lost = max(self.lost, (published - n0) - (self.recorded_up_to(stamp_ns) - r0))

    def recorded_up_to(self, stamp_ns: int) -> int:
        """Messages recorded with a stamp <= ``stamp_ns`` (from the recent stamps)."""
        later = 0
        for s in reversed(self.recent):
            if s <= stamp_ns:
                break
            later += 1
        return self.recorded - later


class LossCounter:
    """Online loss count per topic (module docstring). Not thread-safe."""

    def __init__(self) -> None:
        self._topics: dict[str, _Topic] = {}
        self.checkpoints = 0

    def message(self, topic: str, stamp_ns: int) -> None:
        """A recorded message of ``topic`` (absolute name) with bag stamp ``stamp_ns``."""
        state = self._topics.get(topic)
        if state is None:
            state = self._topics[topic] = _Topic()
        while state.pending and stamp_ns > state.pending[0][1]:
            state.evaluate(*state.pending.popleft())
        if not state.recorded:
            state.first = stamp_ns
        state.recorded += 1
        state.recent.append(stamp_ns)

    def checkpoint(self, published: dict[str, int], stamp_ns: int) -> None:
        """A simulator diagnostics message: ``published`` per topic up to ``stamp_ns``."""
        self.checkpoints += 1
        for topic, n in published.items():
            if topic.rsplit("/", 1)[-1] in UNCHECKED:
                continue
            state = self._topics.get(topic)
            if state is None:
                state = self._topics[topic] = _Topic()
            if state.recorded and stamp_ns < state.first:
                continue  # before the recorder had this topic (matched late): no baseline
            if state.recent and state.recent[-1] > stamp_ns and not state.pending:
                state.evaluate(n, stamp_ns)  # overtaken by the topic's messages: count back
            else:
                state.pending.append((n, stamp_ns))

    def finish(self) -> None:
        """Evaluate every open checkpoint with what was recorded so far."""
        for state in self._topics.values():
            while state.pending:
                state.evaluate(*state.pending.popleft())

    @property
    def lost(self) -> dict[str, int]:
        """Messages lost so far per checked topic (0 included)."""
        return {t: s.lost for t, s in sorted(self._topics.items()) if s.baseline is not None}

    def total(self) -> int:
        return sum(self.lost.values())

    def report(self) -> dict:
        """JSON-ready: ``{"lost": {topic: n}, "total": n, "checkpoints": n}``."""
        return {"lost": self.lost, "total": self.total(), "checkpoints": self.checkpoints}
