"""The F/T reading the policy gets: the true contact wrench plus the sensor's errors.

Under ``ideal`` it is white noise of σ 0.2 N and 0.005 N·m (the twin's floor). Under the ``ft``
factor of a realism profile (``sim/realism.py``, which has the sources) it is what a UR5e's
built-in sensor gives after ``zeroFtSensor()``:

    reading = true + tare_error + drift_rate · t + hysteresis · peak + noise

- ``tare_error`` is drawn at reset (the tare is one noisy reading);
- ``drift_rate`` is drawn at reset, per axis (temperature drift: a slow ramp over an episode);
- ``peak`` is the signed largest true wrench of the episode so far, per axis: after a hard push
  the reading does not come back to zero;
- ``noise`` is white, per reading.
"""

from __future__ import annotations

import numpy as np

from connector_bc.sim.realism import FTFactor

IDEAL_FORCE_NOISE = 0.2  # N, the ideal twin's noise floor (well inside the datasheet's precision)
IDEAL_TORQUE_NOISE = 0.005  # N·m


class FTSensorModel:
    def __init__(self, factor: FTFactor, noise: bool = True):
        self.factor = factor
        self.noise = noise
        self._tracks_peak = factor.enabled and factor.hysteresis > 0  # decided once: track() runs at 500 Hz
        if factor.enabled:
            self._sigma = np.array([factor.noise_force] * 3 + [factor.noise_torque] * 3)
        else:
            self._sigma = np.array([IDEAL_FORCE_NOISE] * 3 + [IDEAL_TORQUE_NOISE] * 3)
        self._offset = np.zeros(6)
        self._drift = np.zeros(6)
        self._peak = [0.0] * 6

    def reset(self, rng: np.random.Generator, noise_rng: np.random.Generator) -> None:
        """``rng`` draws the episode's tare error and drift; ``noise_rng`` the per-reading noise."""
        self._rng = noise_rng
        self._peak = [0.0] * 6
        f = self.factor
        if f.enabled:
            self._offset = np.array([f.tare_force] * 3 + [f.tare_torque] * 3) * rng.standard_normal(6)
            self._drift = np.array([f.drift_force] * 3 + [f.drift_torque] * 3) * rng.standard_normal(6)
        else:
            self._offset = np.zeros(6)
            self._drift = np.zeros(6)

    def track(self, true_wrench: np.ndarray) -> None:
        """Feed every true 500 Hz sample, so a push between two readings still leaves its mark."""
        if self._tracks_peak:  # per element, on floats: this runs at 500 Hz (env._run_ticks)
            peak = self._peak
            for j, value in enumerate(true_wrench):
                if abs(value) > abs(peak[j]):
                    peak[j] = value

    def read(self, true_wrench: np.ndarray, t: float) -> np.ndarray:
        """The reading at time ``t`` (s since the tare)."""
        w = np.asarray(true_wrench, dtype=float)
        if self.factor.enabled:
            self.track(w)
            w = w + self._offset + self._drift * t + self.factor.hysteresis * np.array(self._peak)
        if self.noise:
            w = w + self._sigma * self._rng.standard_normal(6)
        return w


__all__ = ["FTSensorModel", "IDEAL_FORCE_NOISE", "IDEAL_TORQUE_NOISE"]
