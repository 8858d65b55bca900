"""Who walked and what went wrong, read back from a bag (ROS-free: rosbags only).

``bslip analyze-bag`` prints this before the gait summary (:func:`format_walk_log`):

- **who walked** (:data:`PROVENANCE_SCHEMA`): the walker, the placement source (``bo``,
  ``wo``, or the external controller: its ``module:Class`` / node name and parameters),
  lockstep, the noise seed and the package version, from the bag's metadata.yaml
  ``custom_data`` (key :data:`PROVENANCE_KEY`, JSON) or, for a bag whose recorder was
  killed, the ``who_walked`` entry of the last ``/bslip/walker`` message;
- **what went wrong**, from the simulator's diagnostics statuses in the bag (``<node>:
  walker``, docs/simulator.md): the failure (``state`` = failed, its ``reason``), the holds
  (a wait for a placement: ``hold`` values) and the refusals (``last_refusal`` values and the
  ``refusals`` count), each with its model time.

The provenance JSON, schema ``bslip.who_walked/1``::

    {"schema": "bslip.who_walked/1", "package_version": "0.1.0",
     "walker": {...walker parameters...}, "placement_source": "bo" | "wo" | "external",
     "controller": {"node": "/bslip_controller", "source": "module:Class",
                    "parameters": {...}} | null,
     "lockstep": true, "noise_seed": 7 | null}
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

#: metadata.yaml custom_data key of the provenance JSON
PROVENANCE_KEY = "bslip.who_walked"
#: its schema name and version
PROVENANCE_SCHEMA = "bslip.who_walked/1"
#: the simulator's diagnostics status names end so (``/bslip_simulator: walker``)
WALKER_STATUS_SUFFIX = ": walker"


@dataclass
class WalkEvent:
    """One thing that happened: ``kind`` ("failure" | "hold" | "refusal"), the model time
    ``t`` (s, the status's ``model_time``) and the ``text``."""

    kind: str
    t: float | None
    text: str


@dataclass
class WalkLog:
    """Who walked (``who``: the provenance dict, None if not recorded) and the events."""

    who: dict | None = None
    failure: WalkEvent | None = None
    holds: list[WalkEvent] = field(default_factory=list)
    refusals: list[WalkEvent] = field(default_factory=list)
    refusal_count: int = 0

    def summary(self) -> dict:
        """The ``walk`` mapping of :class:`~bslip_ros.results.BagReport`."""

        def event(e: WalkEvent | None) -> dict | None:
            return None if e is None else {"t": e.t, "text": e.text}

        return {"who_walked": self.who, "failure": event(self.failure),
                "holds": [event(e) for e in self.holds],
                "refusals": {"count": self.refusal_count,
                             "distinct": [event(e) for e in self.refusals]}}


def _values(status) -> dict[str, str]:  # noqa: ANN001
    return {kv.key: kv.value for kv in status.values}


def _time(values: dict[str, str]) -> float | None:
    try:
        return float(values["model_time"])
    except (KeyError, ValueError):
        return None


def events_from_statuses(statuses) -> WalkLog:  # noqa: ANN001
    """The :class:`WalkLog` events of the simulator's diagnostics statuses, in bag order."""
    log = WalkLog()
    seen_holds: set[str] = set()
    seen_refusals: set[str] = set()
    for status in statuses:
        if not status.name.endswith(WALKER_STATUS_SUFFIX):
            continue
        values = _values(status)
        t = _time(values)
        if values.get("state") == "failed" and log.failure is None:
            log.failure = WalkEvent("failure", t, values.get("reason") or status.message)
        hold = values.get("hold", "")
        if hold and hold not in seen_holds:
            seen_holds.add(hold)
            log.holds.append(WalkEvent("hold", t, hold))
        refusal = values.get("last_refusal", "")
        if refusal and refusal not in seen_refusals:
            seen_refusals.add(refusal)
            log.refusals.append(WalkEvent("refusal", t, refusal))
        count = values.get("refusals", "0")
        if count.isdigit():
            log.refusal_count = max(log.refusal_count, int(count))
    return log


def provenance_from_metadata(path: Path) -> dict | None:
    """The provenance JSON of metadata.yaml's custom_data, or None."""
    from bslip_ros.bounded_io import BoundedReadError, load_yaml

    meta = Path(path) / "metadata.yaml"
    if not meta.exists():
        return None
    try:
        doc = load_yaml(meta.read_text(encoding="utf-8"))
    except (BoundedReadError, OSError, ValueError):
        return None
    info = (doc or {}).get("rosbag2_bagfile_information") or {}
    custom = info.get("custom_data") or {}
    text = custom.get(PROVENANCE_KEY)
    try:
        return json.loads(text) if text else None
    except ValueError:
        return None


def read_walk_log(path: str | Path, walker_json: dict | None = None) -> WalkLog:
    """The walk log of the bag directory ``path`` (its diagnostics; provenance from
    metadata.yaml, else ``walker_json``'s ``who_walked``: the recorded /bslip/walker)."""
    from bslip_ros.bags.reader import check_bag
    from bslip_ros.bags.recorder import TYPESTORE
    from bslip_ros.interfaces import DIAGNOSTICS, DIAGNOSTICS_TYPE

    path = Path(path)
    scan = check_bag(path, collect=True)
    statuses = []
    for cid, _t_ns, raw in scan.messages:
        topic, msgtype = scan.topic_of(cid)
        if msgtype != DIAGNOSTICS_TYPE or not topic.endswith(DIAGNOSTICS):
            continue
        try:
            msg = TYPESTORE.deserialize_cdr(raw, msgtype)
        except Exception:  # noqa: BLE001, S112 - a damaged message: the others still count
            continue
        statuses.extend(msg.status)
    log = events_from_statuses(statuses)
    log.who = provenance_from_metadata(path)
    if log.who is None and walker_json:
        log.who = walker_json.get("who_walked")
    return log


def _placement_text(who: dict) -> str:
    source = who.get("placement_source")
    controller = who.get("controller")
    if source == "external" and controller:
        params = controller.get("parameters") or {}
        shown = ", ".join(f"{k}={v}" for k, v in sorted(params.items()))
        return (f"external controller {controller.get('source', '?')} (node "
                f"{controller.get('node', '?')}" + (f"; {shown}" if shown else "") + ")")
    if source == "external":
        return "external controller (not identified: no controller info recorded)"
    return f"built-in {source} policy"


def _at(t: float | None) -> str:
    return "" if t is None else f" (model time {t:.4f} s)"


def format_walk_log(log: WalkLog) -> list[str]:
    """The lines analyze-bag prints first: the failure, who walked, refusals, holds."""
    lines = []
    if log.failure is not None:
        lines.append(f"walk failed{_at(log.failure.t)}: {log.failure.text}")
    who = log.who
    if who:
        seed = who.get("noise_seed")
        lines.append(f"walked by: {_placement_text(who)}; lockstep "
                     f"{str(who.get('lockstep')).lower()}; noise seed "
                     f"{'none' if seed is None else seed}; bslip_ros "
                     f"{who.get('package_version', '?')}")
    else:
        lines.append("walked by: not recorded (a bag from before bslip_ros recorded it)")
    if log.refusal_count or log.refusals:
        lines.append(f"refusals: {log.refusal_count}")
        lines += [f"  refused{_at(e.t)}: {e.text}" for e in log.refusals]
    if log.holds:
        lines.append(f"holds: {len(log.holds)}")
        lines += [f"  held{_at(e.t)}: {e.text}" for e in log.holds]
    return lines
