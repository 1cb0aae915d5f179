"""Search patterns: raster spacing and coverage, spiral pitch and constant speed, yaw schedule."""

from __future__ import annotations

import math

import numpy as np
import pytest

from connector_bc.baselines.patterns import archimedean_spiral, raster_waypoints, yaw_schedule


def _nearest(points: np.ndarray, waypoints: np.ndarray) -> np.ndarray:
    return np.min(np.linalg.norm(points[:, None, :] - waypoints[None, :, :], axis=2), axis=1)


@pytest.mark.parametrize("half, pitch", [(5e-3, 1e-3), (5e-3, 1.3e-3), (10e-3, 2.65e-3), (2e-3, 0.9e-3)])
def test_raster_spacing_is_at_most_the_pitch_and_equal_when_it_divides(half, pitch):
    wp = raster_waypoints(half, half, pitch)
    steps = np.linalg.norm(np.diff(wp, axis=0), axis=1)
    xs, ys = np.unique(wp[:, 0]), np.unique(wp[:, 1])
    assert np.all(np.diff(xs) <= pitch + 1e-12) and np.all(np.diff(ys) <= pitch + 1e-12)
    # serpentine: neighbours in a row are one spacing apart; a row change is one spacing in y
    assert np.allclose(steps, np.diff(xs)[0])
    if math.isclose((2 * half / pitch) % 1, 0, abs_tol=1e-9):
        assert np.allclose(np.diff(xs), pitch)


@pytest.mark.parametrize("half, pitch", [(5e-3, 1.3e-3), (10e-3, 2.65e-3), (4e-3, 1.1e-3)])
def test_raster_covers_the_region_within_pitch_over_sqrt2(half, pitch):
    wp = raster_waypoints(half, half, pitch)
    g = np.linspace(-half, half, 81)
    grid = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    assert _nearest(grid, wp).max() <= pitch / math.sqrt(2) + 1e-12
    # and, per axis, within half a pitch (the capture zone is a square)
    cheb = np.min(np.max(np.abs(grid[:, None, :] - wp[None, :, :]), axis=2), axis=1)
    assert cheb.max() <= pitch / 2 + 1e-12


def test_raster_rejects_bad_pitch():
    with pytest.raises(ValueError, match="pitch"):
        raster_waypoints(1e-3, 1e-3, 0.0)


@pytest.mark.parametrize("pitch", [1.3e-3, 1.9e-3])
def test_spiral_pitch_and_constant_speed(pitch):
    spacing = 0.5e-3
    path = archimedean_spiral(pitch, 7e-3, spacing)
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert np.allclose(steps[5:], spacing, rtol=0.02)  # constant speed once off the centre
    r = np.linalg.norm(path, axis=1)
    theta = np.unwrap(np.arctan2(path[:, 1], path[:, 0]))
    # r = b·θ with one turn = one pitch
    assert np.allclose(r[5:] / theta[5:], pitch / (2 * math.pi), rtol=1e-3)
    # successive turns along a ray are one pitch apart
    turns = [np.interp(2 * math.pi * k, theta, r) for k in (1, 2)]
    assert turns[1] - turns[0] == pytest.approx(pitch, rel=1e-3)
    assert r.max() >= 7e-3 and r[:-1].max() <= 7e-3 + 1e-12


def test_spiral_covers_the_disc_within_half_a_pitch():
    pitch = 1.3e-3
    path = archimedean_spiral(pitch, 7e-3, 0.2e-3)
    g = np.linspace(-4.5e-3, 4.5e-3, 41)
    grid = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    assert _nearest(grid, path).max() <= pitch / 2 + 0.2e-3


def test_yaw_schedule_starts_nominal_and_alternates():
    s = math.radians(2.5)
    assert yaw_schedule(s, math.radians(5)) == pytest.approx([0, s, -s, 2 * s, -2 * s])
    assert yaw_schedule(0.0, math.radians(5)) == [0.0]
