"""Search patterns in the mouth plane (world frame, m), as waypoint arrays of shape (N, 2).

- ``raster_waypoints``: a boustrophedon (serpentine) grid of a set pitch over a rectangle. Every
  point of the rectangle lies within ``pitch / 2`` of a waypoint along each axis, so within
  ``pitch / sqrt(2)`` in the Euclidean sense.
- ``archimedean_spiral``: r = a + b·θ with b = pitch / 2π (one turn moves the path out by the
  pitch), sampled at equal arc length, so stepping one sample per control step is constant speed.
- ``yaw_schedule``: the angles about the insertion axis, nominal first, then alternating
  outwards, for the rotation stepping of both searches.
"""

from __future__ import annotations

import math

import numpy as np


def _axis_points(half_width: float, pitch: float) -> np.ndarray:
    """The fewest points with spacing <= pitch whose half-pitch cells cover [-half, half]."""
    n = max(1, math.ceil(2 * half_width / pitch - 1e-9))
    # n cells of width 2·half/n <= pitch, one point at each cell centre
    return (np.arange(n) + 0.5) * (2 * half_width / n) - half_width


def raster_waypoints(half_width_x: float, half_width_y: float, pitch: float,
                     centre: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """A serpentine raster over [cx ± half_width_x] × [cy ± half_width_y], rows along x.

    The spacing between neighbours is at most ``pitch`` (equal to it when the width is a multiple
    of the pitch). Returns (N, 2)."""
    if not pitch > 0:
        raise ValueError(f"raster_waypoints: pitch = {pitch}: must be > 0")
    if half_width_x < 0 or half_width_y < 0:
        raise ValueError(f"raster_waypoints: half widths ({half_width_x}, {half_width_y}) must be >= 0")
    xs, ys = _axis_points(half_width_x, pitch), _axis_points(half_width_y, pitch)
    rows = [np.stack([xs if i % 2 == 0 else xs[::-1], np.full_like(xs, y)], axis=1) for i, y in enumerate(ys)]
    return np.concatenate(rows) + np.asarray(centre, dtype=float)  # (N, 2)


def archimedean_spiral(pitch: float, r_max: float, spacing: float, r0: float = 0.0) -> np.ndarray:
    """Points along r = r0 + pitch/(2π)·θ, from θ = 0 until r > r_max, ``spacing`` m of arc apart.

    Returns (N, 2), starting at (r0, 0)."""
    if not pitch > 0 or not spacing > 0:
        raise ValueError(f"archimedean_spiral: pitch = {pitch}, spacing = {spacing}: both must be > 0")
    if r_max < r0:
        raise ValueError(f"archimedean_spiral: r_max = {r_max} < r0 = {r0}")
    b = pitch / (2 * math.pi)
    thetas = [0.0]
    theta = 0.0
    while r0 + b * theta <= r_max:
        r = r0 + b * theta
        # ds = sqrt(r² + b²) dθ, evaluated at the midpoint of the step
        r_mid = r + 0.5 * b * spacing / math.hypot(r, b)
        theta += spacing / math.hypot(r_mid, b)
        thetas.append(theta)
    t = np.asarray(thetas)
    r = r0 + b * t
    return np.stack([r * np.cos(t), r * np.sin(t)], axis=1)  # (N, 2)


def yaw_schedule(step: float, half_range: float) -> list[float]:
    """0, +step, -step, +2·step, ... up to ±half_range (rad). ``step`` <= 0 gives [0.0]."""
    if step <= 0 or half_range <= 0:
        return [0.0]
    angles = [0.0]
    k = 1
    while k * step <= half_range + 1e-12:
        angles += [k * step, -k * step]
        k += 1
    return angles
