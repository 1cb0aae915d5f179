"""Realism values outside their valid range are refused in one line that names the field, the value
and the range (issue 39); the frozen profiles stay valid and keep their values."""

from __future__ import annotations

import subprocess
import sys

import pytest

from connector_bc.sim.realism import (
    PROFILES,
    CameraFactor,
    ControllerFactor,
    FTFactor,
    OperatorFactor,
    PartsFactor,
    resolve_realism,
)


def test_the_frozen_profiles_and_every_default_are_in_range():
    for factor in (FTFactor, CameraFactor, ControllerFactor, PartsFactor, OperatorFactor):
        factor()
        factor(enabled=True)
    assert PROFILES["hardware"].values_id == "hardware@eb918148b757"  # a results key: unchanged
    assert resolve_realism("hardware:camera.distance=0.6,parts.friction_spread=0,ft.noise_force=1.75").camera.distance == 0.6


@pytest.mark.parametrize(("item", "message"), [
    ("ft.noise_force=-1", "realism ft.noise_force = -1: must be >= 0 N"),
    ("ft.hysteresis=1.5", "realism ft.hysteresis = 1.5: must be in [0, 1]"),
    ("ft.drift_force=nan", "realism ft.drift_force = nan: must be >= 0 N/s"),
    ("camera.distance=-5", "realism camera.distance = -5: must be > 0 m"),
    ("camera.distance=0", "realism camera.distance = 0: must be > 0 m"),
    ("camera.fovy=180", "realism camera.fovy = 180: must be in (0, 180)"),
    ("camera.elevation=90", "realism camera.elevation = 90: must be in (0, 90)"),
    ("camera.exposure_spread=2", "realism camera.exposure_spread = 2: must be in [0, 1]"),
    ("camera.latency_steps=-1", "realism camera.latency_steps = -1: must be >= 0 steps"),
    ("camera.read_noise=-0.5", "realism camera.read_noise = -0.5: must be >= 0 DN"),
    ("controller.tracking_low=0", "realism controller.tracking_low = 0: must be > 0"),
    ("controller.tracking_high=0.5", "realism controller.tracking_high = 0.5: must be >= controller.tracking_low"),
    ("controller.stiction_force=-1", "realism controller.stiction_force = -1: must be >= 0 N"),
    ("parts.friction_spread=7", "realism parts.friction_spread = 7: must be in [0, 1]"),
    ("parts.placement_yaw=-0.1", "realism parts.placement_yaw = -0.1: must be >= 0 rad"),
    ("operator.lag_steps=-2", "realism operator.lag_steps = -2: must be >= 0 steps"),
    ("operator.tremor=1.1", "realism operator.tremor = 1.1: must be in [0, 1]"),
    ("operator.bias_lateral=inf", "realism operator.bias_lateral = inf: must be >= 0 m"),
])
def test_a_value_out_of_range_is_refused_naming_the_field_value_and_range(item, message):
    spec = f"hardware:{item}"
    with pytest.raises(ValueError) as caught:
        resolve_realism(spec)
    text = str(caught.value)
    assert text.startswith(f"--realism {spec!r}: {message}"), text
    assert "\n" not in text


def test_the_cli_refuses_a_bad_value_with_one_line_and_exit_code_2(tmp_path):
    spec = "hardware:ft.noise_force=-1,camera.distance=-5,parts.friction_spread=7"
    done = subprocess.run([sys.executable, "-m", "connector_bc.cli", "collect", "--connector", "D", "--grid", "1,1,1",
                           "--realism", spec, "--out", "never.zarr"], capture_output=True, text=True, timeout=120,
                          cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert lines == [f"connector-bc: error: --realism {spec!r}: realism ft.noise_force = -1: must be >= 0 N"], done.stderr
    assert not (tmp_path / "never.zarr").exists()
