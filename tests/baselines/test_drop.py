"""Drop detection on synthetic position and force traces."""

from __future__ import annotations

import numpy as np
import pytest

from connector_bc.baselines.drop import DropConfig, DropDetector

PUSH = 5.0  # N
CHAMFER = 1.0e-3


def _detect(z_trace, fz_trace, push=PUSH) -> list[bool]:
    det = DropDetector(DropConfig(depth_threshold=CHAMFER + 0.5e-3))
    return [det.update(z, fz, push) for z, fz in zip(z_trace, fz_trace, strict=True)]


def test_detects_a_drop_into_the_cavity():
    # resting on the face, then falling freely (reaction released), then on the way to depth
    z = [0.0] * 5 + [-0.5e-3, -1.2e-3, -1.8e-3, -2.4e-3, -3.0e-3]
    fz = [-5.0] * 5 + [-1.0, -0.5, -0.8, -1.0, -1.2]
    out = _detect(z, fz)
    assert any(out)
    assert out.index(True) == 8  # confirmed on the second sample below 1.5 mm


def test_ignores_a_force_spike_without_a_drop():
    z = [0.0] * 12
    fz = [-5.0] * 4 + [-25.0, -0.2, -12.0] + [-5.0] * 5
    assert not any(_detect(z, fz))


def test_ignores_lift_off_and_the_chamfer():
    # contact lost (reaction 0) while the plug lifts, then it sits on the chamfer at 0.9 mm
    z = [0.0, 0.2e-3, 0.4e-3, 0.2e-3, -0.5e-3, -0.9e-3, -0.9e-3, -0.9e-3]
    fz = [-5.0, -0.1, 0.0, -0.2, -3.0, -5.0, -5.0, -5.0]
    assert not any(_detect(z, fz))


def test_ignores_a_single_sample_glitch_in_position():
    z = [0.0] * 4 + [-3e-3] + [0.0] * 4
    fz = [-5.0] * 4 + [-0.5] + [-5.0] * 4
    assert not any(_detect(z, fz))


def test_ignores_a_deep_but_loaded_and_motionless_plug():
    # a plug that is (say) tilted on an edge below the threshold, pressed at the full push, still
    z = [-1.7e-3] * 10
    fz = [-5.0] * 10
    assert not any(_detect(z, fz))


def test_detects_a_slow_slide_in_at_full_load():
    # sliding down the walls with friction: the reaction never releases but the depth grows
    z = list(np.linspace(0.0, -3e-3, 16))
    fz = [-5.0] * 16
    assert any(_detect(z, fz))


def test_config_is_validated():
    with pytest.raises(ValueError, match="depth_threshold"):
        DropConfig(depth_threshold=0.0)
    with pytest.raises(ValueError, match="release_fraction"):
        DropConfig(depth_threshold=1e-3, release_fraction=1.5)
