"""The walker for Foxglove over WebSocket (foxglove-sdk): what is shown, ROS-free.

:class:`WalkerState` collects what a running walker publishes (CoM state, leg forces, the
feet in stance, footholds, stride events, diagnostics) from plain numbers;
:class:`FoxgloveView` serves it with foxglove-sdk's WebSocket server (the Foxglove
WebSocket protocol: Foxglove desktop / app, "Open connection", ``ws://HOST:PORT``) on these
channels, all in frame ``world`` (REP 103, z up) and stamped with the walker's model time:

============================  =====================  =======================================
channel (``<base>`` = the     schema                 content
walker namespace or /walker)
============================  =====================  =======================================
``<base>/scene``              foxglove.SceneUpdate   CoM sphere, legs in stance (CoM -> foot),
                                                     force arrows at the feet (the ground
                                                     reaction force, 1 m per ``force_scale``
                                                     N), recent footholds (leg 1 blue, leg 2
                                                     orange)
``<base>/com_pose``           foxglove.PoseInFrame   CoM, yaw = heading of the velocity
``<base>/com_path``           foxglove.PosesInFrame  the CoM path (last ``trail_length`` poses)
``<base>/transforms``         foxglove.FrameTransforms  world -> com (``<base>`` prefixed)
``<base>/events``             foxglove.Log           touchdowns, takeoffs, strides (Info)
``<base>/diagnostics``        foxglove.Log           each diagnostic status (its level)
``<base>/state``              JSON (schema below)    t, CoM, velocity, speed, leg forces,
                                                     strides: for Plot panels
============================  =====================  =======================================

The view shows the latest sample at ``rate`` Hz (it is a view: intermediate samples of the
500 Hz streams are skipped on purpose; :attr:`WalkerState.samples` counts what arrived,
:attr:`FoxgloveView.logged` what was sent per channel). foxglove-sdk is optional at run time:
:func:`require_foxglove` raises :class:`LiveUnavailable` with the install line.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from bslip_ros import results

#: the pinned foxglove-sdk (requirements.txt); only needed by ``bslip live`` / ``--live``
FOXGLOVE_REQUIREMENT = "foxglove-sdk==0.30.3"
#: N drawn as 1 m by the force arrows here and on ``markers`` (the weight, 785 N: ~0.8 m)
FORCE_SCALE = 1000.0
#: default WebSocket port of Foxglove's bridges
DEFAULT_PORT = 8765
#: the ``<base>/state`` JSON schema (version 1)
STATE_SCHEMA = {
    "$id": "bslip_ros/live_state/v1",
    "title": "bslip walker state (v1)",
    "type": "object",
    "properties": {
        "version": {"const": 1},
        "t": {"type": "number", "description": "model time [s]"},
        "com": {"type": "array", "items": {"type": "number"}, "description": "CoM [m], world"},
        "velocity": {"type": "array", "items": {"type": "number"}, "description": "[m/s]"},
        "speed": {"type": "number", "description": "|v| [m/s]"},
        "force1": {"type": "array", "items": {"type": "number"}, "description": "leg 1 [N]"},
        "force2": {"type": "array", "items": {"type": "number"}, "description": "leg 2 [N]"},
        "strides": {"type": "integer"},
    },
}
LEG_RGB = {1: (0.1, 0.5, 1.0), 2: (1.0, 0.35, 0.1)}
#: diagnostic_msgs/DiagnosticStatus level -> foxglove LogLevel name
DIAGNOSTIC_LEVELS = {0: "Info", 1: "Warning", 2: "Error", 3: "Warning"}  # 3 = STALE


class LiveUnavailable(RuntimeError):
    """foxglove-sdk is not installed (the message says how to install it)."""


def require_foxglove():  # noqa: ANN201 - the module
    """The ``foxglove`` module, or :class:`LiveUnavailable` naming the pip requirement."""
    try:
        import foxglove
    except ImportError:
        raise LiveUnavailable(
            "the live view needs foxglove-sdk, which is not installed: "
            f".venv/bin/pip install {FOXGLOVE_REQUIREMENT} (pinned in requirements.txt)"
        ) from None
    return foxglove


@dataclass
class WalkerState:
    """What the view knows of the walker; fed by the ROS adapter (world frame, SI units)."""

    trail_length: int = 400
    t_ns: int = 0
    com: np.ndarray = field(default_factory=lambda: np.full(3, math.nan))
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    forces: dict[int, np.ndarray] = field(
        default_factory=lambda: {1: np.zeros(3), 2: np.zeros(3)})
    #: foot point of each leg in stance (touchdown seen, takeoff not yet)
    feet: dict[int, np.ndarray] = field(default_factory=dict)
    footholds: deque = field(default_factory=lambda: deque(maxlen=20))
    trail: deque = field(init=False)
    strides: int = 0
    #: CoM / force samples received
    samples: int = 0
    #: (stamp ns, level name, name, message) not yet sent
    pending_logs: list[tuple[int, str, str, str]] = field(default_factory=list)
    #: (stamp ns, level name, name, message) of diagnostics not yet sent
    pending_diagnostics: list[tuple[int, str, str, str]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.trail = deque(maxlen=max(1, int(self.trail_length)))

    def com_sample(self, t_ns: int, com: Sequence[float], velocity: Sequence[float]) -> None:
        self.t_ns = int(t_ns)
        self.com = np.asarray(com, dtype=float)
        self.velocity = np.asarray(velocity, dtype=float)
        self.samples += 1

    def force_sample(self, leg: int, force: Sequence[float]) -> None:
        self.forces[leg] = np.asarray(force, dtype=float)

    def touchdown(self, leg: int, t_ns: int, point: Sequence[float]) -> None:
        p = np.asarray(point, dtype=float)
        self.feet[leg] = p
        self.footholds.append((leg, p))
        self.pending_logs.append((int(t_ns), "Info", "touchdown",
                                  f"leg {leg} touchdown at ({p[0]:.3f}, {p[1]:.3f}) m"))

    def takeoff(self, leg: int, t_ns: int, point: Sequence[float]) -> None:
        self.feet.pop(leg, None)
        self.forces[leg] = np.zeros(3)
        p = np.asarray(point, dtype=float)
        self.pending_logs.append((int(t_ns), "Info", "takeoff",
                                  f"leg {leg} takeoff at ({p[0]:.3f}, {p[1]:.3f}) m"))

    def stride(self, t_ns: int, com: Sequence[float], yaw: float) -> None:
        self.strides += 1
        self.pending_logs.append((int(t_ns), "Info", "stride",
                                  f"stride {self.strides} at ({com[0]:.3f}, {com[1]:.3f}) m, "
                                  f"heading {math.degrees(yaw):.2f} deg"))

    def diagnostic(self, t_ns: int, level: int, name: str, message: str,
                   values: Sequence[tuple[str, str]] = ()) -> None:
        text = message + "".join(f"; {k} = {v}" for k, v in values)
        self.pending_diagnostics.append(
            (int(t_ns), DIAGNOSTIC_LEVELS.get(int(level), "Unknown"), name, text))

    def heading(self) -> float:
        return results.heading(self.velocity)

    def has_com(self) -> bool:
        return bool(np.all(np.isfinite(self.com)))


def _yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    return 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


def arrow_quaternion(direction: Sequence[float]) -> tuple[float, float, float, float]:
    """(x, y, z, w) turning +x (a Foxglove arrow's axis) onto ``direction``."""
    d = np.asarray(direction, dtype=float)
    n = float(np.linalg.norm(d))
    if n == 0.0:
        return 0.0, 0.0, 0.0, 1.0
    d = d / n
    c = float(np.clip(d[0], -1.0, 1.0))  # cos of the angle to +x
    axis = np.array([0.0, -d[2], d[1]])  # x cross d
    s = float(np.linalg.norm(axis))
    if s < 1e-12:
        return (0.0, 0.0, 0.0, 1.0) if c > 0 else (0.0, 0.0, 1.0, 0.0)
    axis /= s
    half = 0.5 * math.atan2(s, c)
    return (*(float(a) * math.sin(half) for a in axis), math.cos(half))


class FoxgloveView:
    """A foxglove-sdk WebSocket server showing one :class:`WalkerState` (module docstring).

    ``port`` 0 picks a free port (:attr:`port` tells which). ``force_scale`` N are drawn as
    1 m. Call :meth:`frame` at the view rate and :meth:`close` at the end."""

    def __init__(self, base: str = "/walker", host: str = "127.0.0.1",
                 port: int = DEFAULT_PORT, force_scale: float = FORCE_SCALE,
                 name: str = "bslip_ros walker") -> None:
        fg = require_foxglove()
        from foxglove import channels as ch

        self._fg = fg
        self._m = __import__("foxglove.messages", fromlist=["messages"])
        self.base = "/" + base.strip("/") if base.strip("/") else "/walker"
        self.force_scale = float(force_scale)
        self.host = host
        self.context = fg.Context()
        b, ctx = self.base, self.context
        self.channels = {
            "scene": ch.SceneUpdateChannel(f"{b}/scene", context=ctx),
            "com_pose": ch.PoseInFrameChannel(f"{b}/com_pose", context=ctx),
            "com_path": ch.PosesInFrameChannel(f"{b}/com_path", context=ctx),
            "transforms": ch.FrameTransformsChannel(f"{b}/transforms", context=ctx),
            "events": ch.LogChannel(f"{b}/events", context=ctx),
            "diagnostics": ch.LogChannel(f"{b}/diagnostics", context=ctx),
            "state": fg.Channel(f"{b}/state", schema=STATE_SCHEMA, context=ctx),
        }
        #: messages sent per channel key
        self.logged = dict.fromkeys(self.channels, 0)
        self.server = fg.start_server(name=name, host=host, port=int(port), context=ctx)

    @property
    def port(self) -> int:
        return int(self.server.port)

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def close(self) -> None:
        self.server.stop()

    # --- messages ---------------------------------------------------------------------------
    def _stamp(self, ns: int):  # noqa: ANN202
        return self._m.Timestamp(*divmod(int(ns), 1_000_000_000))

    def _v(self, p: Sequence[float]):  # noqa: ANN202
        return self._m.Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2]))

    def _p(self, p: Sequence[float]):  # noqa: ANN202
        return self._m.Point3(x=float(p[0]), y=float(p[1]), z=float(p[2]))

    def _q(self, q: Sequence[float]):  # noqa: ANN202
        return self._m.Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])

    def _color(self, rgb: Sequence[float], a: float = 1.0):  # noqa: ANN202
        return self._m.Color(r=rgb[0], g=rgb[1], b=rgb[2], a=a)

    def _pose(self, p: Sequence[float], yaw: float = 0.0):  # noqa: ANN202
        return self._m.Pose(position=self._v(p), orientation=self._q(_yaw_quaternion(yaw)))

    def scene(self, s: WalkerState):  # noqa: ANN201 - foxglove.messages.SceneUpdate
        """CoM, legs in stance, force arrows at the feet, footholds (one entity)."""
        m = self._m
        spheres = [m.SpherePrimitive(pose=self._pose(s.com), size=self._v((0.15, 0.15, 0.15)),
                                     color=self._color((0.9, 0.9, 0.9)))]
        spheres += [m.SpherePrimitive(pose=self._pose(p), size=self._v((0.06, 0.06, 0.02)),
                                      color=self._color(LEG_RGB[leg], 0.8))
                    for leg, p in s.footholds]
        lines, arrows = [], []
        for leg, foot in sorted(s.feet.items()):
            lines.append(m.LinePrimitive(
                type=m.LinePrimitiveLineType.LineList, thickness=0.03,
                points=[self._p(s.com), self._p(foot)], color=self._color(LEG_RGB[leg])))
            force = s.forces.get(leg, np.zeros(3))
            length = float(np.linalg.norm(force)) / self.force_scale
            if length > 0.0:
                head = min(0.1, 0.5 * length)
                arrows.append(m.ArrowPrimitive(
                    pose=m.Pose(position=self._v(foot),
                                orientation=self._q(arrow_quaternion(force))),
                    shaft_length=length - head, shaft_diameter=0.02, head_length=head,
                    head_diameter=0.05, color=self._color(LEG_RGB[leg])))
        entity = m.SceneEntity(timestamp=self._stamp(s.t_ns), frame_id="world", id="walker",
                               spheres=spheres, lines=lines, arrows=arrows)
        return m.SceneUpdate(entities=[entity])

    def frame(self, s: WalkerState) -> None:
        """Send the walker's current state on every channel (events and diagnostics: what
        came since the last frame)."""
        m, t = self._m, s.t_ns
        for key, pending in (("events", s.pending_logs), ("diagnostics", s.pending_diagnostics)):
            for ns, level, name, text in pending:
                self._log(key, m.Log(timestamp=self._stamp(ns), level=getattr(m.LogLevel, level),
                                     message=text, name=name), ns)
            pending.clear()
        if not s.has_com():
            return
        yaw = s.heading()
        if not s.trail or float(np.linalg.norm(s.trail[-1][0] - s.com)) > 0.01:
            s.trail.append((s.com.copy(), yaw))
        self._log("scene", self.scene(s), t)
        self._log("com_pose", m.PoseInFrame(timestamp=self._stamp(t), frame_id="world",
                                            pose=self._pose(s.com, yaw)), t)
        self._log("com_path", m.PosesInFrame(
            timestamp=self._stamp(t), frame_id="world",
            poses=[self._pose(p, a) for p, a in s.trail]), t)
        self._log("transforms", m.FrameTransforms(transforms=[m.FrameTransform(
            timestamp=self._stamp(t), parent_frame_id="world",
            child_frame_id=f"{self.base.strip('/')}/com", translation=self._v(s.com),
            rotation=self._q(_yaw_quaternion(yaw)))]), t)
        self._log("state", {
            "version": 1, "t": t * 1e-9, "com": [float(c) for c in s.com],
            "velocity": [float(c) for c in s.velocity],
            "speed": float(np.linalg.norm(s.velocity)),
            "force1": [float(c) for c in s.forces[1]], "force2": [float(c) for c in s.forces[2]],
            "strides": s.strides}, t)

    def _log(self, key: str, msg: object, ns: int) -> None:
        self.channels[key].log(msg, log_time=int(ns))
        self.logged[key] += 1
