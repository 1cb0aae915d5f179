"""The fast 500 Hz loop of ``ConnectorInsertionEnv.step`` and the in-place force controller give,
bit for bit, what the plain form gives: the stored datasets and study cells stay reproducible.
The plain form is kept here as the reference, as it was before the loop was sped up."""

import math
import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from connector_bc.sim.env import ConnectorInsertionEnv
from connector_bc.sim.force_controller import INTERNAL_PERIOD, VELOCITY_DAMPING, ForceControllerConfig
from connector_bc.sim.ft_sensor import FTSensorModel
from connector_bc.sim.scripted import BlindController


class PlainController:
    """The force controller as first written, on NumPy arrays."""

    def __init__(self, config: ForceControllerConfig):
        c = self.config = config
        self._p = np.array([c.p_translational] * 3 + [c.p_rotational] * 3) * c.error_scale
        self._d = np.array([c.d_translational] * 3 + [c.d_rotational] * 3) * c.error_scale
        self._inv_inertia = 1.0 / np.array([c.virtual_mass] * 3 + [c.virtual_inertia] * 3)
        self._max_dev = np.array([c.max_deviation_linear] * 3 + [c.max_deviation_angular] * 3)

    def reset(self, measured_pose):
        self.pose, self.velocity, self._last_error = np.array(measured_pose, dtype=float), np.zeros(6), np.zeros(6)

    def tick(self, error_world, measured_pose):
        u = self._p * error_world
        if self._d.any():
            u = u + self._d * (error_world - self._last_error) / self.config.tick
            self._last_error = error_world
        self.pose = self.pose + self.velocity * INTERNAL_PERIOD
        self.velocity = VELOCITY_DAMPING * (self.velocity + u * self._inv_inertia * INTERNAL_PERIOD)
        np.clip(self.pose, measured_pose - self._max_dev, measured_pose + self._max_dev, out=self.pose)
        return self.pose


class PlainFTSensor(FTSensorModel):
    """The hysteresis peak as first tracked, with np.where."""

    def track(self, true_wrench):
        if self.factor.enabled and self.factor.hysteresis > 0:
            peak = np.asarray(self._peak, dtype=float)
            self._peak = list(np.where(np.abs(true_wrench) > np.abs(peak), true_wrench, peak))


def plain_ticks(env, target_tool, noise):
    """The loop as first written: a fresh array per operation, the wrench read by concatenation."""
    d, m = env.data, env.model
    rot = d.site_xmat[env._site_ft].reshape(3, 3)
    error_world, peak_force = np.empty(6), 0.0
    for i in range(env.ticks_per_step):
        sd = d.sensordata
        reading = np.concatenate([sd[env._ft_force:env._ft_force + 3], sd[env._ft_torque:env._ft_torque + 3]])
        meas = env._tare - reading
        meas[3] += env._plug_length * meas[1]
        meas[4] -= env._plug_length * meas[0]
        peak_force = max(peak_force, math.sqrt(meas[0] ** 2 + meas[1] ** 2 + meas[2] ** 2))
        err = target_tool + meas + noise[i]
        if env._deadband is not None:
            err = np.sign(err) * np.maximum(np.abs(err) - env._deadband, 0.0)
        env.ft_sensor.track(meas)
        error_world[:3] = rot @ err[:3]
        error_world[3:] = rot @ err[3:]
        d.ctrl[:6] = env.controller.tick(error_world, d.qpos[:6])
        mujoco.mj_step(m, d)
    return peak_force


@pytest.mark.parametrize("connector,setup,realism", [("car_door", "car_door", "hardware"), ("D", "positioning", "ideal")])
def test_fast_step_matches_the_plain_loop(connector, setup, realism):
    fast = ConnectorInsertionEnv(connector, setup, image_size=32, realism=realism)
    plain = ConnectorInsertionEnv(connector, setup, image_size=32, realism=realism)
    plain.controller = PlainController(plain.controller.config)
    plain.ft_sensor = PlainFTSensor(plain.realism.ft, noise=plain.sensor_noise)
    expert = BlindController(fast.spec_connector)  # it pushes into the socket: contact, where rounding shows first
    obs, info = fast.reset(seed=4)
    plain.reset(seed=4)
    expert.reset()
    touched = False
    for _ in range(40):
        action = expert.select_action(obs, info)
        # the plain env draws the same per-tick noise from the same generator the fast step uses
        target = np.clip(np.asarray(action, np.float32), -1.0, 1.0).astype(float) * plain.max_wrench * plain._tracking
        noise = plain._noise_std * plain._noise_rng.standard_normal((plain.ticks_per_step, 6))
        plain_peak = plain_ticks(plain, target, noise)
        plain._steps += 1
        plain_obs = plain._observe()  # draws the reading's noise from the same stream, as step does
        obs, _, terminated, truncated, info = fast.step(action)
        assert np.array_equal(fast.data.qpos, plain.data.qpos)
        assert np.array_equal(fast.data.qvel, plain.data.qvel)
        assert info["peak_force"] == plain_peak
        assert np.array_equal(obs["wrench"], plain_obs["wrench"]) and np.array_equal(obs["image"], plain_obs["image"])
        touched |= info["privileged"]["in_contact"]
        if terminated or truncated:
            break
    assert touched  # the comparison went through contact, where rounding would show first


def _image_digest(lp_threads: str) -> str:
    code = ("from connector_bc.sim.env import ConnectorInsertionEnv; import hashlib;"
            "env = ConnectorInsertionEnv('car_door', 'car_door', image_size=96, realism='hardware');"
            "obs, _ = env.reset(seed=2); print(hashlib.sha256(obs['image'].tobytes()).hexdigest())")
    env = {**os.environ, "LP_NUM_THREADS": lp_threads, "MUJOCO_GL": "egl"}
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          check=True).stdout.strip()


def test_pixels_do_not_depend_on_the_rasterizer_threads():
    """sim/__init__ runs Mesa's llvmpipe on one thread for speed; the frames must not change."""
    assert _image_digest("1") == _image_digest("4")
