"""Frames of the walker envs: a plain-NumPy rasterizer (no plotting library, ~1 ms a frame).

:func:`render_frame` returns an RGB image of shape ``(FRAME_HEIGHT, FRAME_WIDTH, 3)`` =
(360, 720, 3), dtype uint8, two square panels side by side:

- left, **top view** (world x right, world y up, equal scale fitted to the walk so far): the
  CoM path (dark blue), the footholds of leg 1 (right leg, red) and leg 2 (left leg, green),
  the current CoM (black disc);
- right, **side view of the legs at the current step**, in the heading frame (forward to
  the right, up; fixed scale: 1.3 rest lengths high): the ground (grey), the CoM (black
  disc), the stance leg to its foot and the swing leg along its last placement direction
  with its rest length (leg colours as on the left).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

FRAME_HEIGHT = 360
FRAME_WIDTH = 720
PANEL = FRAME_HEIGHT
MARGIN = 16

BACKGROUND = (255, 255, 255)
PATH = (30, 60, 150)
GROUND = (150, 150, 150)
COM = (0, 0, 0)
LEG_COLOURS = {1: (200, 40, 40), 2: (30, 150, 60)}


def _line(img: np.ndarray, p0: Sequence[float], p1: Sequence[float], colour, width: int = 1,
          x0: int = 0) -> None:
    """Draw a segment between pixel points (column, row) into ``img`` from column ``x0``."""
    (c0, r0), (c1, r1) = p0, p1
    n = int(max(abs(c1 - c0), abs(r1 - r0))) + 2
    if not (math.isfinite(n) and n < 100_000):
        return
    cols = np.rint(np.linspace(c0, c1, n)).astype(int) + x0
    rows = np.rint(np.linspace(r0, r1, n)).astype(int)
    half = width // 2
    for dc in range(-half, width - half):
        for dr in range(-half, width - half):
            c, r = cols + dc, rows + dr
            ok = (c >= x0) & (c < x0 + PANEL) & (r >= 0) & (r < img.shape[0])
            img[r[ok], c[ok]] = colour


def _disc(img: np.ndarray, centre: Sequence[float], radius: float, colour, x0: int = 0) -> None:
    c, r = centre
    if not (math.isfinite(c) and math.isfinite(r)):
        return
    lo_r, hi_r = max(int(r - radius), 0), min(int(r + radius) + 1, img.shape[0])
    lo_c, hi_c = max(int(c - radius), 0), min(int(c + radius) + 1, PANEL)
    if lo_r >= hi_r or lo_c >= hi_c:
        return
    rr, cc = np.mgrid[lo_r:hi_r, lo_c:hi_c]
    mask = (rr - r) ** 2 + (cc - c) ** 2 <= radius * radius
    img[rr[mask], cc[mask] + x0] = colour


def render_frame(path: np.ndarray, footholds: Sequence[tuple[int, np.ndarray]],
                 y: np.ndarray, stance: int, stance_foot: np.ndarray | None,
                 swing_direction: np.ndarray | None, l0: Sequence[float]) -> np.ndarray:
    """The frame (module docstring). ``path`` (n, 2) CoM positions (m, world), ``footholds``
    (leg, point (3,)) pairs, ``y`` (6,) the current CoM state, ``stance`` the stance leg and
    its foot ``stance_foot`` (3,) (None: none in contact), ``swing_direction`` (3,) the swing
    leg's last placement direction in the heading frame (None: not placed yet), ``l0`` the
    rest lengths (m)."""
    img = np.empty((FRAME_HEIGHT, FRAME_WIDTH, 3), dtype=np.uint8)
    img[:] = BACKGROUND
    img[:, PANEL - 1] = GROUND
    # --- top view -----------------------------------------------------------------------
    points = [np.asarray(path, dtype=float).reshape(-1, 2), np.asarray(y[:2]).reshape(1, 2)]
    points += [np.asarray(p[:2], dtype=float).reshape(1, 2) for _, p in footholds]
    xy = np.vstack(points)
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    span = max(float(np.max(hi - lo)), 2.0 * max(l0))
    centre = 0.5 * (lo + hi)
    scale = (PANEL - 2 * MARGIN) / span

    def top(p: Sequence[float]) -> tuple[float, float]:
        return (PANEL / 2 + (p[0] - centre[0]) * scale, PANEL / 2 - (p[1] - centre[1]) * scale)

    track = np.asarray(path, dtype=float).reshape(-1, 2)
    for a, b in zip(track[:-1], track[1:], strict=True):
        _line(img, top(a), top(b), PATH, 2)
    for leg, p in footholds:
        _disc(img, top(p), 3.0, LEG_COLOURS.get(leg, COM))
    _disc(img, top(y), 5.0, COM)
    # --- side view, heading frame -------------------------------------------------------
    lmax = max(l0)
    side_scale = (PANEL - 2 * MARGIN) / (1.3 * lmax)
    ground_row = PANEL - MARGIN
    psi = math.atan2(float(y[4]), float(y[3]))
    c, s = math.cos(psi), math.sin(psi)

    def side(forward: float, height: float) -> tuple[float, float]:
        return (PANEL / 2 + forward * side_scale, ground_row - height * side_scale)

    _line(img, (0, ground_row), (PANEL - 1, ground_row), GROUND, 2, PANEL)
    hip = side(0.0, float(y[2]))
    if stance_foot is not None:
        d = np.asarray(stance_foot, dtype=float)[:2] - np.asarray(y[:2], dtype=float)
        _line(img, hip, side(c * d[0] + s * d[1], float(stance_foot[2])),
              LEG_COLOURS.get(stance, COM), 3, PANEL)
    if swing_direction is not None:
        swing = 3 - stance
        u = np.asarray(swing_direction, dtype=float) * l0[swing - 1]
        _line(img, hip, side(float(u[0]), float(y[2] + u[2])), LEG_COLOURS.get(swing, COM), 3,
              PANEL)
    _disc(img, hip, 7.0, COM, PANEL)
    return img
