"""A Cartesian force controller with the semantics of FZI's ``cartesian_force_controller``.

Per 500 Hz tick (paper eq. 1, ``u = C(ŵ - w_meas)`` in the paper's sign, FZI's in code):

1. error = target + measured. The sensor reads the *reaction* of the environment, so pushing with
   a target of +5 N along the tool z settles where the sensor reads -5 N (FZI's convention).
2. A per-axis P(D) law on the error, scaled by ``error_scale``: ``u = error_scale * (P e + D ė)``.
3. FZI's forward-dynamics solver turns ``u`` into motion: a virtual mass is accelerated,
   integrated with a fixed internal period of 0.02 s (FZI's ``internal_period``, independent of the
   real tick), and its velocity is damped by 10 % per tick. The commanded pose is sent to the
   wrist's position servos.

In free space the plug therefore moves at a speed proportional to the target force; in contact the
commanded pose advances until the measured force balances the target. The commanded pose is kept
within ``max_deviation`` of the measured pose: FZI re-syncs its simulated state to the measured
joint state, and without that an integrator blocked by a wall winds up.

Defaults are FZI's UR5e gains (error_scale 0.5, p 0.05 translational, 1.5 rotational, d 0). The
one rescaled quantity is the virtual mass: FZI's is the UR5e's link inertia seen through its
Jacobian, which a floating wrist does not have. It is set so that the free-space speed at the
maximum target (10 N, 1 N·m) is 20 mm/s and 20 °/s, a calm teleoperation speed.

The controller works on a generic 6-DoF pose (x, y, z, rx, ry, rz) in the world frame and does not
know how the wrist is driven; the env converts tool-frame wrenches to the world frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

INTERNAL_PERIOD = 0.02  # s, FZI's fixed integration step of its forward-dynamics model
VELOCITY_DAMPING = 0.9  # FZI keeps 90 % of the velocity each tick ("10 % global damping")


def _steady_gain(p: float, error_scale: float, inertia: float) -> float:
    """Displacement per tick per unit error in steady state: v = 9·a·dt, dx = v·dt."""
    return VELOCITY_DAMPING / (1 - VELOCITY_DAMPING) * error_scale * p / inertia * INTERNAL_PERIOD**2


@dataclass
class ForceControllerConfig:
    error_scale: float = 0.5
    p_translational: float = 0.05
    p_rotational: float = 1.5
    d_translational: float = 0.0
    d_rotational: float = 0.0
    tick: float = 0.002  # s, the robot's control period (500 Hz)
    max_force: float = 10.0  # N, the target force at action = 1 (documented action scale)
    max_torque: float = 1.0  # N·m
    free_speed_linear: float = 0.020  # m/s at max_force in free space
    free_speed_angular: float = 0.349  # rad/s (20 °/s) at max_torque
    max_deviation_linear: float = 0.003  # m, commanded pose kept this close to the measured one
    max_deviation_angular: float = 0.05  # rad
    virtual_mass: float = field(init=False)
    virtual_inertia: float = field(init=False)

    def __post_init__(self) -> None:
        for name in ("error_scale", "p_translational", "p_rotational", "tick", "max_force", "max_torque",
                     "free_speed_linear", "free_speed_angular", "max_deviation_linear", "max_deviation_angular"):
            if not getattr(self, name) > 0:
                raise ValueError(f"ForceControllerConfig.{name} = {getattr(self, name)}: must be > 0")
        # mass such that the steady free-space speed at max target equals free_speed_*
        self.virtual_mass = _steady_gain(self.p_translational, self.error_scale, 1.0) * self.max_force / (
            self.free_speed_linear * self.tick)
        self.virtual_inertia = _steady_gain(self.p_rotational, self.error_scale, 1.0) * self.max_torque / (
            self.free_speed_angular * self.tick)

    @property
    def max_wrench(self) -> np.ndarray:
        return np.array([self.max_force] * 3 + [self.max_torque] * 3)


class CartesianForceController:
    """One instance per episode; ``reset`` syncs it to the measured pose."""

    def __init__(self, config: ForceControllerConfig | None = None):
        self.config = config or ForceControllerConfig()
        c = self.config
        # The state is Python floats: env._run_ticks calls tick() 500 times a simulated second,
        # where NumPy's per-call overhead on 6-vectors was most of the cost.
        self._p = [v * c.error_scale for v in [c.p_translational] * 3 + [c.p_rotational] * 3]
        self._d = [v * c.error_scale for v in [c.d_translational] * 3 + [c.d_rotational] * 3]
        self._inv_inertia = [1.0 / v for v in [c.virtual_mass] * 3 + [c.virtual_inertia] * 3]
        self._max_dev = [c.max_deviation_linear] * 3 + [c.max_deviation_angular] * 3
        self._has_d = any(self._d)
        self.pose = [0.0] * 6
        self.velocity = [0.0] * 6
        self._last_error = [0.0] * 6

    def reset(self, measured_pose) -> None:
        self.pose = [float(v) for v in measured_pose]
        self.velocity = [0.0] * 6
        self._last_error = [0.0] * 6

    def tick(self, error_world, measured_pose) -> list[float]:
        """Advance one robot tick. ``error_world`` = target + measured wrench, world frame, at the
        compliance point (6 floats). Returns the commanded pose (x, y, z, rx, ry, rz)."""
        u = [p * e for p, e in zip(self._p, error_world)]
        if self._has_d:
            tick = self.config.tick
            u = [v + d * (e - last) / tick for v, d, e, last in zip(u, self._d, error_world, self._last_error)]
            self._last_error = list(error_world)
        dt = INTERNAL_PERIOD
        # FZI order: positions from the last velocities, then velocities from the accelerations;
        # anti-windup: stay within max_deviation of where the wrist really is
        pose = [x + v * dt for x, v in zip(self.pose, self.velocity)]
        self.velocity = [VELOCITY_DAMPING * (v + a * inv * dt) for v, a, inv in zip(self.velocity, u, self._inv_inertia)]
        self.pose = [_clip(x, q - dev, q + dev) for x, q, dev in zip(pose, measured_pose, self._max_dev)]
        return self.pose


def _clip(x: float, low: float, high: float) -> float:
    """``np.clip`` of one float: max with the low bound, then min with the high one."""
    if low > x:
        x = low
    return high if x > high else x
