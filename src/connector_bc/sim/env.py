"""The Gymnasium env of the twin: one connector insertion from a start pose in the tolerance region.

## Action space
``Box(-1, 1, (6,), float32)``: the normalised target wrench in the tool frame (z = insertion
direction, origin at the plug tip), scaled per axis by ``max_wrench`` = (10, 10, 10 N, 1, 1, 1 N·m).

| index | meaning | unit at ±1 |
|---|---|---|
| 0, 1 | lateral target force Fx, Fy | ±10 N |
| 2 | target force along the insertion axis, +1 pushes in | ±10 N |
| 3, 4 | target torques about x, y (pitch/roll) | ±1 N·m |
| 5 | target torque about the insertion axis (yaw) | ±1 N·m |

Out-of-range actions are clipped to [-1, 1]. A NaN or infinite action raises ``ValueError``.
Each action is held for one 50 ms step (20 Hz); underneath, a Cartesian force controller with FZI's
semantics runs at 500 Hz (``force_controller.py``).

## Observation space
``Dict(image=Box(0, 255, (H, W), uint8), wrench=Box(-1000, 1000, (6,), float32))``

| key | meaning |
|---|---|
| image | the fixed grayscale camera, H = W = ``image_size`` |
| wrench | measured external wrench on the plug (Fx, Fy, Fz N; Tx, Ty, Tz N·m), tool frame, at the tip, tared at reset, with sensor noise. It is the reaction: pushing in with +5 N reads Fz ≈ -5 N |

## Episode end
- terminated on success: the tip is at least d̃ = 0.8·d below the mouth, inside the cavity;
- terminated on ``force_limit``: the contact force exceeded ``force_limit`` (50 N), where a real
  housing or its latch would be damaged;
- truncated after ``max_steps`` = 300 steps (15 s).

``info["failure"]`` is set at the end of an unsuccessful episode:

| failure | rule |
|---|---|
| force_limit | the contact force exceeded the limit |
| missed | the tip ended laterally outside the mouth (cavity plus chamfer): beside the socket or never over it |
| jammed | the tip ended over the mouth and in contact, short of d̃ |
| timeout | the tip ended over the mouth without contact (hovering) |

``info`` also carries ``is_success``, ``insertion_depth`` (m), ``steps``, ``time`` (s),
``start_pose`` (dx, dy, dz, dyaw), ``tcp_pose`` (the robot's own x, y, z, yaw of the tip in the
world frame, whose origin is the socket's nominal pose: proprioception, as a UR reports it, for
rule-based baselines) and ``privileged`` (never for a learned policy):
``relative_pose`` of the tip in the socket frame (m, rad), ``in_contact``, ``penetration`` (m,
deepest this step) and ``max_penetration`` (m, this episode).

## Setups
The default is the paper's: ``car_door`` for the car-door connector, ``positioning`` for A–D.

- ``car_door``: the socket is fixed; the plug starts at the start pose (x, y, z and yaw vary).
- ``positioning``: the plug starts at a fixed pose above the nominal socket and the socket's stage
  moves by the start pose in x, y and yaw. The start height is fixed at the middle of the axial
  range, so a start pose's dz is ignored.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from connector_bc.connectors import ConnectorSpec, default_setup, load_connector
from connector_bc.sim.force_controller import CartesianForceController, ForceControllerConfig
from connector_bc.sim.ft_sensor import IDEAL_FORCE_NOISE, IDEAL_TORQUE_NOISE, FTSensorModel
from connector_bc.sim.realism import RealismProfile, resolve_realism
from connector_bc.sim.scene import SETUPS, TIMESTEP, build_scene
from connector_bc.sim.webcam import WebcamModel, area_downsample, ideal_render_side, to_gray

CONTROL_HZ = 20
MAX_STEPS = 300
FORCE_LIMIT = 50.0  # N: above this, a real housing or its latch would be damaged
# Sensor noise per 500 Hz sample, white, in the controller's loop (and in the observation under
# `ideal`). The UR5e datasheet gives force precision 3.5 N and torque precision 0.2 N·m; those bound
# the error, they are not a noise sigma. We take a noise floor well inside those bounds; the
# `hardware` profile's observation uses the datasheet's (sim/ft_sensor.py).
FORCE_NOISE_STD = IDEAL_FORCE_NOISE  # N
TORQUE_NOISE_STD = IDEAL_TORQUE_NOISE  # N·m
SETTLE_TICKS = 20  # ticks to let the servos settle before the sensor is tared
WRENCH_BOUND = 1000.0  # N or N·m: far beyond the force limit; the servos cannot produce more


def _yaw_matrix(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _stiction(error: float, deadband: float) -> float:
    """``sign(e) * max(|e| - deadband, 0)``, the controller factor's stiction, as NumPy computes it."""
    excess = max(abs(error) - deadband, 0.0)
    return excess if error > 0.0 else (-excess if error < 0.0 else 0.0)


class ConnectorInsertionEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_HZ}

    def __init__(
        self,
        connector: str | ConnectorSpec = "car_door",
        setup: str | None = None,
        image_size: int = 224,
        seed: int | None = None,
        render_mode: str | None = None,
        render_size: int = 480,
        max_steps: int = MAX_STEPS,
        controller: ForceControllerConfig | None = None,
        sensor_noise: bool = True,
        realism: str | RealismProfile | None = None,
    ):
        self.spec_connector = connector if isinstance(connector, ConnectorSpec) else load_connector(connector)
        setup = setup or default_setup(self.spec_connector.name)
        if setup not in SETUPS:
            raise ValueError(f"ConnectorInsertionEnv: setup = {setup!r}; known: {', '.join(SETUPS)}")
        if not 16 <= int(image_size) <= 1024:
            raise ValueError(f"ConnectorInsertionEnv: image_size = {image_size}: must be in [16, 1024]")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"ConnectorInsertionEnv: render_mode = {render_mode!r}; known: rgb_array")
        self.setup = setup
        self.image_size = int(image_size)
        self.render_mode = render_mode
        self.render_size = render_size
        self.max_steps = max_steps
        self.sensor_noise = sensor_noise
        self._init_seed = seed

        self.realism = resolve_realism(realism)
        scene = build_scene(self.spec_connector, setup, webcam=self.realism.camera, image_size=self.image_size,
                            offscreen=self._largest_render())
        self.model = mujoco.MjModel.from_xml_string(scene.xml)
        self.data = mujoco.MjData(self.model)
        self.controller = CartesianForceController(controller)
        self.max_wrench = self.controller.config.max_wrench.astype(np.float32)
        self.ticks_per_step = round(1.0 / CONTROL_HZ / TIMESTEP)

        m = self.model
        self._ft_force = m.sensor("ft_force").adr[0]
        self._ft_torque = m.sensor("ft_torque").adr[0]
        self._ft_adjacent = self._ft_torque == self._ft_force + 3
        self._site_ft = m.site("ft").id
        self._site_tcp = m.site("tcp").id
        self._mocap = m.body("socket").mocapid[0]
        self._plug_length = self.spec_connector.plug.length

        self.action_space = spaces.Box(-1.0, 1.0, (6,), np.float32)
        self.observation_space = spaces.Dict(
            image=spaces.Box(0, 255, (self.image_size, self.image_size), np.uint8),
            wrench=spaces.Box(-WRENCH_BOUND, WRENCH_BOUND, (6,), np.float32),
        )
        self._renderer: mujoco.Renderer | None = None
        self._video_renderer: mujoco.Renderer | None = None
        self._noise_std = np.array([FORCE_NOISE_STD] * 3 + [TORQUE_NOISE_STD] * 3)
        self._deadband: np.ndarray | None = None
        self._tare = np.zeros(6)
        self._steps = 0
        self._max_pen = 0.0
        self._start_pose = np.zeros(4)
        self._socket_yaw = 0.0
        self.ft_sensor = FTSensorModel(self.realism.ft, noise=sensor_noise)
        self.webcam = WebcamModel(self.realism.camera, self.image_size) if self.realism.camera.enabled else None
        self._tracking = np.ones(6)
        self._socket_geoms = np.flatnonzero(m.geom_bodyid == m.body("socket").id)
        # per socket geom, which way it moves when the cavity widens (parts factor): the ±x walls
        # along x, the ±y walls, the key slot's back with +y; the floor stays
        self._widen_direction = np.zeros((m.ngeom, 3))
        for g in self._socket_geoms:
            name = m.geom(g).name
            if name.startswith("wall_x"):
                self._widen_direction[g, 0] = 1.0 if name.startswith("wall_xp") else -1.0
            elif name.startswith("wall_yn"):
                self._widen_direction[g, 1] = -1.0
            elif name.startswith(("wall_yp", "slot_back")):
                self._widen_direction[g, 1] = 1.0
        self._geom_pos0 = m.geom_pos.copy()
        self._geom_friction0 = m.geom_friction.copy()

    def _largest_render(self) -> int:
        """The side of the offscreen buffer this env needs: its camera's render, and the video
        frame when ``render_mode`` asks for one (a smaller buffer renders the same pixels faster)."""
        camera = self.realism.camera
        shape = camera.render_shape(self.image_size) if camera.enabled else (ideal_render_side(self.image_size),) * 2
        return max(*shape, self.render_size if self.render_mode == "rgb_array" else 0)

    # ------------------------------------------------------------------ geometry helpers
    def sample_start_pose(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """A uniform random start pose (dx, dy, dz, dyaw) in the tolerance region."""
        return self.spec_connector.tolerance.sample(rng if rng is not None else self.np_random)

    def relative_pose(self) -> np.ndarray:
        """(dx, dy, dz, dyaw) of the plug tip in the socket frame: the privileged state."""
        d = self.data
        rot_s = _yaw_matrix(self._socket_yaw)
        rel = rot_s.T @ (d.site_xpos[self._site_tcp] - d.mocap_pos[self._mocap])
        # the tcp site is rotated 180° about x: its x axis is the plug's x axis
        x_axis = rot_s.T @ d.site_xmat[self._site_tcp].reshape(3, 3)[:, 0]
        return np.array([rel[0], rel[1], rel[2], math.atan2(x_axis[1], x_axis[0])])

    def _contact_wrench_tool(self) -> np.ndarray:
        """External wrench on the plug, tool frame, about the tip; tared, without noise."""
        w = self._tare - self._raw_sensor()  # the sensor reads the flange's pull on the plug: flip to the reaction
        length = self._plug_length
        # shift the torque from the sensor site to the tip, L further along the tool z
        w[3] += length * w[1]
        w[4] -= length * w[0]
        return w

    def _raw_sensor(self) -> np.ndarray:
        sd = self.data.sensordata
        return np.concatenate([sd[self._ft_force:self._ft_force + 3], sd[self._ft_torque:self._ft_torque + 3]])

    def _render_gray(self) -> np.ndarray:
        if self._renderer is None:
            if self.webcam is not None:
                height, width = self.realism.camera.render_shape(self.image_size)
                self._renderer = mujoco.Renderer(self.model, height, width)
            else:
                side = ideal_render_side(self.image_size)
                self._renderer = mujoco.Renderer(self.model, side, side)
        self._renderer.update_scene(self.data, camera="cam")
        rgb = self._renderer.render()
        if self.webcam is not None:
            return self.webcam.frame(rgb)
        return area_downsample(to_gray(rgb), self.image_size)  # rendered at ideal_render_side

    def _observe(self) -> dict[str, np.ndarray]:
        wrench = self.ft_sensor.read(self._contact_wrench_tool(), self._steps / CONTROL_HZ)
        return {"image": self._render_gray(), "wrench": wrench.astype(np.float32)}

    def _apply_parts(self, rng: np.random.Generator) -> tuple[np.ndarray, float]:
        """Draw this episode's part: friction and clearance (the cavity's walls move, the plug
        stays), and for the car door the panel's placement error (socket xy offset, yaw)."""
        m, f = self.model, self.realism.parts
        m.geom_pos[:] = self._geom_pos0
        m.geom_friction[:] = self._geom_friction0
        if not f.enabled:
            return np.zeros(3), 0.0
        m.geom_friction[:, 0] = self._geom_friction0[:, 0] * (1 + rng.uniform(-f.friction_spread, f.friction_spread))
        widen = self.spec_connector.socket.clearance * rng.uniform(-f.clearance_spread, f.clearance_spread) / 2
        m.geom_pos[:] += widen * self._widen_direction
        if self.setup != "car_door":
            return np.zeros(3), 0.0  # the positioning stage is measured: its pose is known
        offset = np.array([*rng.normal(0, f.placement_lateral, 2), 0.0])
        return offset, float(rng.normal(0, f.placement_yaw))

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is None and self._init_seed is not None:
            seed, self._init_seed = self._init_seed, None
        super().reset(seed=seed)
        noise_seed = int(self.np_random.integers(2**63))
        self._noise_rng = np.random.default_rng(noise_seed)
        # the realism factors draw from their own stream, so that under `ideal` nothing changes
        realism_rng = np.random.default_rng([noise_seed, 1])
        options = options or {}
        if options.get("start_pose") is not None:
            pose = np.asarray(options["start_pose"], dtype=float)
            if pose.shape != (4,) or not np.all(np.isfinite(pose)):
                raise ValueError(f"reset: options['start_pose'] = {options['start_pose']!r}: "
                                 "expected 4 finite numbers (dx, dy, dz m, dyaw rad)")
        else:
            pose = self.sample_start_pose()
        t = self.spec_connector.tolerance
        d, m = self.data, self.model
        mujoco.mj_resetData(m, d)
        placement, placement_yaw = self._apply_parts(realism_rng)
        if self.setup == "car_door":
            socket_pos, self._socket_yaw = placement, placement_yaw
            tip_pos, tip_yaw = pose[:3].copy(), pose[3]
        else:
            # the robot starts at a fixed pose; the stage moves so that the relative pose is `pose`
            pose = pose.copy()
            pose[2] = t.axial_min + t.axial_range / 2
            self._socket_yaw = -pose[3]
            tip_pos, tip_yaw = np.array([0.0, 0.0, pose[2]]), 0.0
            socket_pos = tip_pos - _yaw_matrix(self._socket_yaw) @ pose[:3]
            socket_pos[2] = 0.0
        d.mocap_pos[self._mocap] = socket_pos
        d.mocap_quat[self._mocap] = [math.cos(self._socket_yaw / 2), 0.0, 0.0, math.sin(self._socket_yaw / 2)]
        q = np.array([*tip_pos, 0.0, 0.0, tip_yaw])
        d.qpos[:6] = q
        d.ctrl[:6] = q
        mujoco.mj_forward(m, d)
        for _ in range(SETTLE_TICKS):
            mujoco.mj_step(m, d)
        self._tare = self._raw_sensor()  # zeroFtSensor(): gravity and the static load are taken out
        self.controller.reset(d.qpos[:6])
        c = self.realism.controller
        self._tracking = realism_rng.uniform(c.tracking_low, c.tracking_high, 6) if c.enabled else np.ones(6)
        self._deadband = np.array([c.stiction_force] * 3 + [c.stiction_torque] * 3) if c.enabled else None
        self.ft_sensor.reset(realism_rng, self._noise_rng)
        if self.webcam is not None:
            self.webcam.reset(realism_rng)
        self._steps = 0
        self._max_pen = 0.0
        self._start_pose = pose
        obs = self._observe()
        return obs, self._info(penetration=0.0, failure=None, success=False)

    def step(self, action):
        action = np.asarray(action, dtype=np.float32).reshape(-1)
        if action.shape != (6,) or not np.all(np.isfinite(action)):
            raise ValueError(f"step: action = {action!r}: expected 6 finite numbers in [-1, 1]")
        # force mode tracks the target only to within a per-episode gain (controller factor)
        target_tool = np.clip(action, -1.0, 1.0).astype(float) * self.max_wrench * self._tracking
        noise = self._noise_std * self._noise_rng.standard_normal((self.ticks_per_step, 6)) if self.sensor_noise \
            else np.zeros((self.ticks_per_step, 6))
        peak_force = self._run_ticks(target_tool.tolist(), noise.tolist())
        d = self.data
        self._steps += 1
        penetration = max(0.0, -float(d.contact.dist.min())) if d.ncon else 0.0
        self._max_pen = max(self._max_pen, penetration)
        rel = self.relative_pose()
        success = self._is_inserted(rel)
        over_limit = peak_force > FORCE_LIMIT
        terminated = success or over_limit
        truncated = not terminated and self._steps >= self.max_steps
        failure = None
        if over_limit and not success:
            failure = "force_limit"
        elif truncated:
            failure = self._classify_failure(rel)
        obs = self._observe()
        info = self._info(penetration=penetration, failure=failure, success=success, rel=rel)
        info["peak_force"] = peak_force
        return obs, 0.0 if not success else 1.0, terminated, truncated, info

    def _run_ticks(self, target: list[float], noise: list[list[float]]) -> float:
        """One control step's 500 Hz ticks: read the F/T, form the force error in the world frame,
        advance the controller, step the physics. Returns the peak contact force (N).

        This loop is most of a step's time outside the render, and NumPy's per-call overhead on
        6-vectors dominated it, so it works on Python floats. Every element-wise operation is the
        same IEEE operation in the same order as the array form it replaced; the two 3 x 3
        rotations stay NumPy matmuls, whose rounding (BLAS) a scalar sum would not reproduce. A
        seed therefore gives the same trajectory bit for bit (tests/sim/test_sim_speed_equivalence.py)."""
        d, m = self.data, self.model
        sd, a = d.sensordata, self._ft_force
        adjacent, tare, length = self._ft_adjacent, self._tare.tolist(), self._plug_length
        deadband = None if self._deadband is None else self._deadband.tolist()
        rot = d.site_xmat[self._site_ft].reshape(3, 3)  # tool -> world, a view: updated by every mj_step
        qpos, ctrl, step, matmul = d.qpos, d.ctrl, mujoco.mj_step, np.matmul
        track, tick = self.ft_sensor.track, self.controller.tick
        error_world = np.empty(6)
        error_force, error_torque = error_world[:3], error_world[3:]
        peak_force = 0.0
        for noise_tick in noise:
            reading = (sd[a:a + 6] if adjacent else self._raw_sensor()).tolist()
            # the contact wrench, tool frame, about the tip: as in _contact_wrench_tool
            meas = [t - r for t, r in zip(tare, reading)]
            meas[3] += length * meas[1]
            meas[4] -= length * meas[0]
            f0, f1, f2 = meas[0], meas[1], meas[2]
            fnorm = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
            if fnorm > peak_force:
                peak_force = fnorm
            err = [t + w + n for t, w, n in zip(target, meas, noise_tick)]
            if deadband is not None:  # stiction: a small force error does not move the arm
                err = [_stiction(e, b) for e, b in zip(err, deadband)]
            track(meas)
            err_array = np.array(err)
            matmul(rot, err_array[:3], out=error_force)
            matmul(rot, err_array[3:], out=error_torque)
            ctrl[:6] = tick(error_world.tolist(), qpos[:6].tolist())
            step(m, d)
        return peak_force

    def _is_inserted(self, rel: np.ndarray) -> bool:
        cav_w, cav_h = self.spec_connector.cavity
        inside = abs(rel[0]) < cav_w / 2 and abs(rel[1]) < cav_h / 2
        return bool(inside and -rel[2] >= self.spec_connector.success_depth)

    def _classify_failure(self, rel: np.ndarray) -> str:
        cav_w, cav_h = self.spec_connector.cavity
        ch = self.spec_connector.socket.chamfer
        if abs(rel[0]) > cav_w / 2 + ch or abs(rel[1]) > cav_h / 2 + ch:
            return "missed"
        return "jammed" if self.data.ncon > 0 else "timeout"

    def _info(self, *, penetration: float, failure: str | None, success: bool,
              rel: np.ndarray | None = None) -> dict[str, Any]:
        rel = self.relative_pose() if rel is None else rel
        return {
            "is_success": bool(success),
            "insertion_depth": float(max(0.0, -rel[2])),
            "steps": self._steps,
            "time": self._steps / CONTROL_HZ,
            "failure": failure,
            "start_pose": self._start_pose.copy(),
            # the robot's own forward kinematics (not privileged): tip x, y, z and yaw in the world
            # frame, whose origin is the socket's nominal pose
            "tcp_pose": np.array([*self.data.qpos[:3], self.data.qpos[5]]),
            "privileged": {
                "relative_pose": rel,
                "in_contact": bool(self.data.ncon > 0),
                "penetration": penetration,
                "max_penetration": self._max_pen,
            },
        }

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._video_renderer is None:
            self._video_renderer = mujoco.Renderer(self.model, self.render_size, self.render_size)
        self._video_renderer.update_scene(self.data, camera="cam")
        return self._video_renderer.render()

    def close(self):
        for r in (self._renderer, self._video_renderer):
            if r is not None:
                r.close()
        self._renderer = self._video_renderer = None
