"""Typed configs of the real-robot path: the UR (``URConfig``) and the camera (``CameraConfig``).

Units are SI (m, rad, kg, N, N·m, s). Poses are UR poses ``(x, y, z, rx, ry, rz)`` in the base
frame (rotation vector). docs/real_robot.md explains each setting and its default.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from connector_bc.rollout import RunLoopConfig, Workspace

Vec6 = tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class URConfig:
    """A UR in force mode through ur_rtde (paper §III-B: UR5e, built-in F/T sensor, 20 Hz)."""

    robot_ip: str
    """The controller's address (Remote Control mode must be on at the pendant)."""
    socket_tcp_pose: Vec6
    """The TCP pose (base frame, m and rotation vector) with the plug tip at the centre of the
    socket mouth and the plug aligned: relative pose zero. Teach it once (docs/real_robot.md)."""
    payload_mass: float
    """Gripper + plug (+ camera if on the wrist), kg. Wrong values bias the F/T reading."""
    payload_cog: tuple[float, float, float]
    """Centre of gravity of the payload from the tool flange, m."""
    tcp_offset: Vec6 | None = None
    """Flange -> plug tip (m, rotation vector); set with setTcp. None = keep the pendant's TCP."""

    control_hz: float = 20.0
    """Policy rate: one target per step; paper 20 Hz."""
    robot_hz: float = 500.0
    """Rate of the force-mode loop (initPeriod/waitPeriod); the e-Series runs at 500 Hz."""
    max_steps: int = 300
    """Steps before an episode is truncated (15 s), as in the twin."""
    max_wrench: Vec6 = (10.0, 10.0, 10.0, 1.0, 1.0, 1.0)
    """Scale of the normalised action, N and N·m, as in the twin (docs/ARCHITECTURE.md)."""
    wrench_limit: Vec6 = (10.0, 10.0, 10.0, 1.0, 1.0, 1.0)
    """Hard clamp of the commanded wrench, N and N·m, applied after scaling (<= max_wrench)."""
    selection_vector: tuple[int, int, int, int, int, int] = (1, 1, 1, 1, 1, 1)
    """1 = compliant (force-controlled) axis of the task frame, 0 = position-held."""
    task_frame: Literal["tcp", "start"] = "tcp"
    """``tcp``: the force frame is the current TCP pose every cycle (the tool frame the policy was
    trained in, turning with the plug); ``start``: the TCP pose at the start of the episode."""
    force_mode_type: int = 2
    """forceMode ``type``: 2 = the task frame is not transformed."""
    speed_limits: Vec6 = (0.05, 0.05, 0.05, 0.5, 0.5, 0.5)
    """Max TCP speed along/about compliant axes, m/s and rad/s."""
    deviation_limits: Vec6 = (0.005, 0.005, 0.005, 0.05, 0.05, 0.05)
    """Max deviation along/about non-compliant axes, m and rad."""
    damping: float = 0.025
    """forceModeSetDamping, [0, 1]. Set explicitly: ur_rtde's default is 0.005, the ROS driver's 0.025."""
    gain_scaling: float = 0.5
    """forceModeSetGainScaling, [0, 2]. Set explicitly: ur_rtde's default is 1.0, the ROS driver's 0.5."""

    force_limit: float = 50.0
    """Damage limit: stop when the measured force norm exceeds it, N (the twin's force limit)."""
    torque_limit: float = 5.0
    """Damage limit on the torque norm, N·m."""
    workspace_margin: float = 0.005
    """Stop when the TCP leaves the connector's tolerance region by more than this, m."""
    workspace_yaw_margin: float = math.radians(5.0)
    """... or its yaw range by more than this, rad."""
    max_tilt: float = math.radians(10.0)
    """Stop when the plug axis tilts from the socket axis by more than this, rad."""
    deadline: float = 0.05
    """Observe -> infer -> command budget, s (one 20 Hz period)."""
    max_misses: int = 3
    """Deadline misses in a row that stop the loop."""
    target_timeout: float = 0.1
    """The force-mode loop sends a zero wrench when no new target came within this, s."""
    success_depth: float | None = None
    """Insertion depth below the mouth that counts as inserted, m. None = 0.8 x the socket depth."""

    approach_height: float = 0.02
    """Reset: first move to this height above the start pose (and retract out of the socket this
    high above the mouth), m."""
    move_speed: float = 0.05
    """moveL speed for resets, m/s."""
    move_acceleration: float = 0.3
    """moveL acceleration for resets, m/s²."""
    settle_time: float = 0.5
    """Wait at the start pose before zeroFtSensor(), s."""

    def __post_init__(self) -> None:
        def fail(name: str, value: object, rule: str) -> None:
            raise ValueError(f"URConfig: {name} = {value!r}: {rule}")

        if len(self.socket_tcp_pose) != 6:
            fail("socket_tcp_pose", self.socket_tcp_pose, "needs 6 values (x, y, z, rx, ry, rz)")
        if self.tcp_offset is not None and len(self.tcp_offset) != 6:
            fail("tcp_offset", self.tcp_offset, "needs 6 values")
        if not 0 < self.payload_mass <= 5.0:  # UR5e payload 5 kg
            fail("payload_mass", self.payload_mass, "must be in (0, 5] kg")
        if len(self.payload_cog) != 3 or max(abs(v) for v in self.payload_cog) > 0.5:
            fail("payload_cog", self.payload_cog, "needs 3 values within 0.5 m of the flange")
        for name in ("max_wrench", "wrench_limit", "speed_limits", "deviation_limits", "selection_vector"):
            if len(getattr(self, name)) != 6:
                fail(name, getattr(self, name), "needs 6 values")
        if any(v not in (0, 1) for v in self.selection_vector):
            fail("selection_vector", self.selection_vector, "entries are 0 or 1")
        if any(w <= 0 for w in self.max_wrench) or any(w < 0 for w in self.wrench_limit):
            fail("max_wrench", self.max_wrench, "must be > 0 (and wrench_limit >= 0)")
        if any(s <= 0 for s in self.speed_limits) or any(d <= 0 for d in self.deviation_limits):
            fail("speed_limits", self.speed_limits, "speed and deviation limits must be > 0")
        if not 0 <= self.damping <= 1:
            fail("damping", self.damping, "must be in [0, 1]")
        if not 0 <= self.gain_scaling <= 2:
            fail("gain_scaling", self.gain_scaling, "must be in [0, 2] (> 1 can be unstable)")
        if self.force_mode_type not in (1, 2, 3):
            fail("force_mode_type", self.force_mode_type, "must be 1, 2 or 3")
        if not 0 < self.control_hz < self.robot_hz:
            fail("control_hz", self.control_hz, f"must be in (0, robot_hz = {self.robot_hz})")
        for name in ("deadline", "target_timeout", "force_limit", "torque_limit", "move_speed",
                     "move_acceleration", "max_tilt"):
            if not getattr(self, name) > 0:
                fail(name, getattr(self, name), "must be > 0")
        if self.move_speed > 0.25:
            fail("move_speed", self.move_speed, "resets move at <= 0.25 m/s")
        if self.max_misses < 1 or self.max_steps < 1:
            fail("max_misses", (self.max_misses, self.max_steps), "max_misses and max_steps must be >= 1")

    @property
    def period(self) -> float:
        return 1.0 / self.control_hz

    @property
    def limits(self) -> list[float]:
        """forceMode ``limits``: a speed limit on compliant axes, a deviation limit on the others."""
        return [s if sel else d for s, d, sel in zip(self.speed_limits, self.deviation_limits,
                                                      self.selection_vector, strict=True)]

    def scale(self, action: np.ndarray) -> np.ndarray:
        """Normalised action -> wrench (N, N·m), clamped to ``wrench_limit``. A non-finite action is
        an error, never mapped to a number: the run loop stops it first (``invalid_action``)."""
        wrench = np.asarray(action, dtype=np.float64).reshape(6) * np.asarray(self.max_wrench)
        if not np.all(np.isfinite(wrench)):
            raise ValueError(f"URConfig.scale: non-finite action {np.asarray(action).tolist()}")
        limit = np.asarray(self.wrench_limit)
        return np.clip(wrench, -limit, limit)

    def loop_config(self, spec: object | None = None) -> RunLoopConfig:
        """The run loop's watchdog and limits; with a connector spec, the workspace box too."""
        workspace = (Workspace.from_spec(spec, self.workspace_margin, self.workspace_yaw_margin)
                     if spec is not None else None)
        return RunLoopConfig(deadline_s=self.deadline, max_consecutive_misses=self.max_misses,
                             force_limit=self.force_limit, torque_limit=self.torque_limit,
                             workspace=workspace, handle_signals=True)


@dataclass(frozen=True)
class CameraConfig:
    """The fixed webcam (paper: a Logitech VGA webcam, reduced to 224 x 224 grayscale)."""

    device: int | str = 0
    """A V4L2 index (0 = /dev/video0) or a path/URL OpenCV can open."""
    width: int = 640
    height: int = 480
    fps: float = 30.0
    image_size: int = 224
    """Side of the square grayscale image the policy sees (the model's input size)."""
    crop: str = "none"
    """``none``: squeeze the whole 4:3 frame to a square (paper); ``center``: crop the centre square
    of the frame's height first; ``center:N``: crop the centre N x N native px first, a region of
    interest around a socket the camera is aimed at (the twin's ``camera.crop``, sim/realism.py)."""
    max_age: float = 0.05
    """A frame older than this (one control period, s) counts as dropped; the last frame is reused."""
    open_timeout: float = 5.0
    """Seconds to wait for the first frame before giving up."""
    extra: dict[str, float] = field(default_factory=dict)
    """Further cv2.CAP_PROP_* settings by name, e.g. {"AUTO_EXPOSURE": 1, "EXPOSURE": 100}."""

    def __post_init__(self) -> None:
        if not 16 <= self.image_size <= 1024:
            raise ValueError(f"CameraConfig: image_size = {self.image_size}: must be in [16, 1024]")
        if not self.max_age > 0 or not self.open_timeout > 0:
            raise ValueError("CameraConfig: max_age and open_timeout must be > 0")
        crop_side(self.crop, self.height, self.width)  # refuses a bad spelling or a crop beyond the frame


def crop_side(crop: str, height: int, width: int) -> int | None:
    """The side of the centre square ``crop`` cuts from a height x width frame (None: no crop)."""
    if crop == "none":
        return None
    if crop == "center":
        return min(height, width)
    name, _, side = crop.partition(":")
    if name != "center" or not side.isdigit() or not 16 <= int(side) <= min(height, width):
        raise ValueError(f"CameraConfig.crop = {crop!r}: expected none, center or center:N with N in "
                         f"[16, {min(height, width)}] px")
    return int(side)
