"""The ``reset(options=...)`` keys of the walker envs: one small, extensible table.

Each entry of :data:`RESET_OPTIONS` names an option, says what it takes, and parses its
value into a :class:`StartSpec` change (raising ValueError naming the option and the
allowed values). :func:`parse_reset_options` refuses an unknown key with the known ones
listed. To add an option (e.g. a disturbance), add one :class:`ResetOption` to the table and
read its field where the env starts the walk.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np


@dataclass(frozen=True)
class StartSpec:
    """How an episode starts: section state ``xc`` (5,) = [z, zdot, |v|, l1, zeta] (None: the
    env's default start), velocity ``heading`` (rad, None: 0 plus the env's heading noise);
    ``extra`` holds parsed values of options added to the table later."""

    xc: np.ndarray | None = None
    heading: float | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class ResetOption:
    """One ``reset`` option: its ``name``, the ``takes`` text for messages and docs, and
    ``apply(spec, value) -> spec``."""

    name: str
    takes: str
    apply: Callable[[StartSpec, Any], StartSpec]


def _finite_float(name: str, value: Any) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if not math.isfinite(number):
        raise ValueError(f"reset option {name!r} = {value!r} is out of range: must be a "
                         "finite number")
    return number


def _heading(spec: StartSpec, value: Any) -> StartSpec:
    return replace(spec, heading=_finite_float("heading", value))


def _xc(spec: StartSpec, value: Any) -> StartSpec:
    try:
        xc = np.array(value, dtype=float).reshape(5)
    except (TypeError, ValueError):
        raise ValueError(f"reset option 'xc' = {value!r}: must be 5 numbers [z (m), zdot "
                         "(m/s), |v| (m/s), l1 (m), zeta (rad)]") from None
    if not (np.all(np.isfinite(xc)) and xc[0] > 0.0 and xc[2] > 0.0 and xc[3] > 0.0):
        raise ValueError(f"reset option 'xc' = {xc.tolist()} is out of range: must be finite "
                         "with z, |v|, l1 > 0")
    return replace(spec, xc=xc)


def _pushes(spec: StartSpec, value: Any) -> StartSpec:
    from bslip_ros.model.disturbance import DisturbanceError, Push, push_from_dict

    items = [value] if isinstance(value, (Push, Mapping)) else list(value)
    try:
        pushes = tuple(push_from_dict(dict(i) if isinstance(i, Mapping) else i)
                       for i in items)
    except DisturbanceError as exc:
        raise ValueError(f"reset option 'pushes': {exc}") from None
    return replace(spec, extra={**spec.extra, "pushes": pushes})


def _ground(spec: StartSpec, value: Any) -> StartSpec:
    from bslip_ros.model.disturbance import DisturbanceError, ground_from_dict

    try:
        ground = ground_from_dict(dict(value) if isinstance(value, Mapping) else value)
    except DisturbanceError as exc:
        raise ValueError(f"reset option 'ground': {exc}") from None
    return replace(spec, extra={**spec.extra, "ground": ground})


#: the known options, by name (extend here)
RESET_OPTIONS: dict[str, ResetOption] = {
    option.name: option for option in (
        ResetOption("heading", "the start heading of the CoM velocity (rad, CCW from world x)",
                    _heading),
        ResetOption("xc", "the start section state [z, zdot, |v|, l1, zeta] (m, m/s, m/s, m, "
                    "rad)", _xc),
        ResetOption("pushes", "pushes of the episode (bslip_ros.model.Push or dicts: dv, "
                    "frame, t or leg/phase/stride; docs/robustness.md)", _pushes),
        ResetOption("ground", "the ground under each touchdown (bslip_ros.model.GroundProfile "
                    "or a dict of steps [[dh, from_step]] and heights)", _ground),
    )
}


def parse_reset_options(options: Mapping[str, Any] | None) -> StartSpec:
    """The :class:`StartSpec` of ``options`` (None or {}: the defaults). Raises ValueError
    for an unknown key (listing the known ones) or a bad value."""
    spec = StartSpec()
    if not options:
        return spec
    if not isinstance(options, Mapping):
        raise ValueError(f"reset options = {options!r}: must be a dict")
    unknown = sorted(str(key) for key in options if key not in RESET_OPTIONS)
    if unknown:
        known = "; ".join(f"{o.name!r}: {o.takes}" for o in RESET_OPTIONS.values())
        raise ValueError(f"reset option(s) {', '.join(map(repr, unknown))} unknown: the known "
                         f"options are {known}")
    for key, value in options.items():
        spec = RESET_OPTIONS[key].apply(spec, value)
    return spec
