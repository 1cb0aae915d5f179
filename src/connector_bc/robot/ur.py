"""A UR (e-Series, paper: UR5e) in force mode through ur_rtde, behind ``rollout.Robot``.

Two loops:

- the **force-mode loop** (a background thread, ``URConfig.robot_hz`` = 500 Hz): every cycle
  ``initPeriod()`` -> ``forceMode(task_frame, selection_vector, wrench, type, limits)`` ->
  ``waitPeriod()``. It sends the newest target; a target older than ``target_timeout`` is **not**
  repeated: a zero wrench is sent instead (counted in ``info["stale_cycles"]``). It also watches the
  force at 500 Hz: above ``force_limit`` it latches a zero wrench for the rest of the episode and
  reports the peak (``info["peak_force"]``), which the run loop's damage check reads. If the thread
  fails it calls ``forceModeStop()`` itself and the next ``step`` re-raises its error.
- the **policy loop** (``rollout.run_episode``, 20 Hz): ``step(action)`` scales the normalised
  action by ``max_wrench``, clamps it to ``wrench_limit``, hands it to the force-mode loop, waits
  for the end of the control period and observes.

Observation: ``getActualTCPForce()`` is the wrench at the TCP in the **base** orientation; it is
rotated into the tool frame with the rotation vector of ``getActualTCPPose()``
(``frames.base_to_tool_wrench``). The sensor is tared (``zeroFtSensor()``) at the start of every
episode, after the payload is set. The image is the camera's newest frame (``camera.py``).

``info`` follows the twin's keys where they exist on hardware (``is_success``,
``insertion_depth``, ``steps``, ``time``, ``failure``, ``start_pose``, ``tcp_pose`` relative to the
socket's taught pose) plus ``peak_force``, ``observe_s`` (read time, counted in the loop's latency),
``stale_cycles``, ``dropped_frames``, ``frame_age``, ``target_wrench`` (N, N·m) and ``tilt``.
There is no ``privileged`` key on hardware. Success is read from the robot's own pose: the tip at
least ``success_depth`` below the mouth, inside the cavity. At ``max_steps`` the failure is
classified as in the twin (``missed`` / ``jammed`` / ``timeout``; contact = |F| > 1 N).

``stop()`` (idempotent, run by the loop's ``finally``): join the force-mode loop, then
``forceModeStop()`` and ``stopScript()``, the second in a ``finally`` of the first. The next
``reset()`` re-uploads the control script.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import numpy as np

from connector_bc.robot.config import URConfig
from connector_bc.robot.frames import (
    base_to_tool_wrench,
    relative_from_tcp_pose,
    tcp_pose_from_relative,
    tilt_from_tcp_pose,
)

CONTACT_FORCE = 1.0  # N: above this (tared) the plug counts as in contact, for the failure label


class RobotFault(RuntimeError):
    """The robot is in a protective or emergency stop, or the force-mode loop failed."""


class _ForceModeLoop(threading.Thread):
    def __init__(self, robot: URRobot, task_frame: list[float]) -> None:
        super().__init__(name="ur-force-mode", daemon=True)
        self.robot = robot
        self.start_frame = task_frame
        self.halt = threading.Event()
        self.error: BaseException | None = None
        self.cycles = 0
        self.stale_cycles = 0
        self.tripped = False

    def run(self) -> None:
        r, cfg = self.robot, self.robot.config
        ctrl, recv = r.control, r.receive
        selection, limits = list(cfg.selection_vector), cfg.limits
        zero = [0.0] * 6
        try:
            while not self.halt.is_set():
                t_cycle = ctrl.initPeriod()
                wrench, stamp = r._target()
                pose = recv.getActualTCPPose()
                force = float(np.linalg.norm(recv.getActualTCPForce()[:3]))  # norm: frame-free
                r._note_force(force)
                if not math.isfinite(force) or force > cfg.force_limit:  # NaN > limit is False
                    self.tripped = True
                if self.tripped or time.monotonic() - stamp > cfg.target_timeout:
                    self.stale_cycles += not self.tripped
                    wrench = zero
                frame = list(pose) if cfg.task_frame == "tcp" else self.start_frame
                ctrl.forceMode(frame, selection, wrench, cfg.force_mode_type, limits)
                self.cycles += 1
                ctrl.waitPeriod(t_cycle)
        except BaseException as exc:  # noqa: BLE001 - handed to the policy loop
            self.error = exc
            try:
                ctrl.forceModeStop()
            except Exception:  # noqa: BLE001 - the policy loop's stop() tries again
                pass


class URRobot:
    """``rollout.Robot`` on a UR. ``control``/``receive`` are ur_rtde's interfaces or fakes."""

    def __init__(self, config: URConfig, control: Any, receive: Any, *, spec: Any,
                 camera: Any | None = None, image_size: int = 224) -> None:
        self.config = config
        self.control = control
        self.receive = receive
        self.spec = spec
        self.camera = camera
        self.image_size = image_size
        self.success_depth = config.success_depth if config.success_depth is not None else spec.success_depth
        self._lock = threading.Lock()
        self._wrench = [0.0] * 6
        self._stamp = -math.inf
        self._peak = 0.0
        self._loop: _ForceModeLoop | None = None
        self._script_stopped = False
        self._steps = 0
        self._t0 = 0.0
        self._next_obs = 0.0
        self._start_pose = np.zeros(4)

    @classmethod
    def connect(cls, config: URConfig, *, spec: Any, camera: Any | None = None, image_size: int = 224) -> URRobot:
        """Open the real RTDE pair (the control script is uploaded by RTDEControlInterface)."""
        import rtde_control
        import rtde_receive

        control = rtde_control.RTDEControlInterface(config.robot_ip, config.robot_hz)
        try:
            receive = rtde_receive.RTDEReceiveInterface(config.robot_ip, config.robot_hz)
        except BaseException:
            control.stopScript()
            control.disconnect()
            raise
        return cls(config, control, receive, spec=spec, camera=camera, image_size=image_size)

    # -- shared with the force-mode loop ------------------------------------------------------
    def _target(self) -> tuple[list[float], float]:
        with self._lock:
            return self._wrench, self._stamp

    def _set_target(self, wrench: list[float]) -> None:
        with self._lock:
            self._wrench, self._stamp = wrench, time.monotonic()

    def _note_force(self, force: float) -> None:
        with self._lock:
            # max() drops a NaN that comes second: keep it, so the run loop sees a non-finite peak
            self._peak = force if not math.isfinite(force) else max(self._peak, force)

    def _take_peak(self) -> float:
        with self._lock:
            peak, self._peak = self._peak, 0.0
        return peak

    # -- Robot protocol -----------------------------------------------------------------------
    def reset(self, start_pose: np.ndarray | None) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        if start_pose is None:
            raise ValueError("URRobot.reset needs a start pose (dx, dy, dz, dyaw); the robot draws none itself")
        cfg, ctrl = self.config, self.control
        self._stop_loop()
        if self._script_stopped:
            ctrl.reuploadScript()
            self._script_stopped = False
        self._check_faults()
        if cfg.tcp_offset is not None:
            ctrl.setTcp(list(cfg.tcp_offset))
        ctrl.setPayload(cfg.payload_mass, list(cfg.payload_cog))
        ctrl.forceModeSetDamping(cfg.damping)  # before force mode is entered; stored by the script
        ctrl.forceModeSetGainScaling(cfg.gain_scaling)
        self._start_pose = np.asarray(start_pose, dtype=np.float64).reshape(4)
        dx, dy, dz, dyaw = self._start_pose
        rel = relative_from_tcp_pose(self.receive.getActualTCPPose(), cfg.socket_tcp_pose)
        if rel[2] < cfg.approach_height:  # retract straight out of (or up from) the socket first
            self._move([rel[0], rel[1], cfg.approach_height, rel[3]])
        self._move([dx, dy, max(dz, 0.0) + cfg.approach_height, dyaw])
        self._move([dx, dy, dz, dyaw])
        time.sleep(cfg.settle_time)
        ctrl.zeroFtSensor()
        self._steps = 0
        self._take_peak()
        self._set_target([0.0] * 6)
        self._loop = _ForceModeLoop(self, list(self.receive.getActualTCPPose()))
        self._loop.start()
        self._t0 = time.monotonic()
        self._next_obs = self._t0 + cfg.period
        obs, info = self._observe()
        return obs, info

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, Any], bool]:
        if self._loop is None:
            raise RobotFault("URRobot.step before reset (or after stop)")
        self._raise_loop_error()
        wrench = self.config.scale(action)
        self._set_target(wrench.tolist())
        now = time.monotonic()
        if now < self._next_obs:
            time.sleep(self._next_obs - now)
        self._next_obs = max(self._next_obs, now) + self.config.period
        self._steps += 1
        self._raise_loop_error()
        obs, info = self._observe()
        info["target_wrench"] = wrench
        done = info["is_success"] or info["failure"] is not None
        return obs, info, bool(done)

    def stop(self) -> None:
        """Join the force-mode loop, then forceModeStop() and stopScript(). Idempotent."""
        try:
            self._stop_loop()
        finally:
            if not self._script_stopped:
                self._script_stopped = True
                try:
                    self.control.forceModeStop()
                finally:
                    self.control.stopScript()

    def close(self) -> None:
        """stop(), then disconnect both interfaces and close the camera."""
        try:
            self.stop()
        finally:
            for closer in (self.control.disconnect, self.receive.disconnect,
                           *( [self.camera.close] if self.camera is not None else [])):
                try:
                    closer()
                except Exception:  # noqa: BLE001 - best effort on the way out
                    pass

    # -- internals ----------------------------------------------------------------------------
    def _move(self, relative: list[float]) -> None:
        pose = tcp_pose_from_relative(relative, self.config.socket_tcp_pose)
        ok = self.control.moveL(pose.tolist(), self.config.move_speed, self.config.move_acceleration, False)
        if ok is False:
            raise RobotFault(f"moveL to relative pose {np.round(relative, 4).tolist()} failed")

    def _stop_loop(self) -> None:
        loop, self._loop = self._loop, None
        if loop is not None:
            loop.halt.set()
            loop.join(timeout=1.0)
            if loop.is_alive():
                raise RobotFault("the force-mode loop did not stop within 1 s")

    def _raise_loop_error(self) -> None:
        if self._loop is not None and self._loop.error is not None:
            raise RobotFault(f"force-mode loop failed: {self._loop.error!r}") from self._loop.error
        if self._loop is not None and not self._loop.is_alive():
            raise RobotFault("force-mode loop ended unexpectedly")

    def _check_faults(self) -> None:
        if self.receive.isProtectiveStopped() or self.receive.isEmergencyStopped():
            raise RobotFault("the robot is in a protective or emergency stop; clear it at the pendant")

    def _observe(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        t_start = time.monotonic()
        self._check_faults()
        pose = self.receive.getActualTCPPose()
        wrench = base_to_tool_wrench(self.receive.getActualTCPForce(), pose).astype(np.float32)
        if self.camera is not None:
            image, stamp, _ = self.camera.latest()
            dropped, age = self.camera.dropped, t_start - stamp
        else:
            image, dropped, age = np.zeros((self.image_size, self.image_size), np.uint8), 0, 0.0
        rel = relative_from_tcp_pose(pose, self.config.socket_tcp_pose)
        tilt = tilt_from_tcp_pose(pose, self.config.socket_tcp_pose)
        cav_w, cav_h = self.spec.cavity
        inside = abs(rel[0]) < cav_w / 2 and abs(rel[1]) < cav_h / 2
        success = bool(inside and -rel[2] >= self.success_depth)
        failure = None
        if not success and tilt > self.config.max_tilt:
            failure = "workspace"
        elif not success and self._steps >= self.config.max_steps:
            ch = self.spec.socket.chamfer
            if abs(rel[0]) > cav_w / 2 + ch or abs(rel[1]) > cav_h / 2 + ch:
                failure = "missed"
            else:
                failure = "jammed" if float(np.linalg.norm(wrench[:3])) > CONTACT_FORCE else "timeout"
        loop = self._loop
        info: dict[str, Any] = {
            "is_success": success,
            "insertion_depth": float(max(0.0, -rel[2])),
            "steps": self._steps,
            "time": t_start - self._t0,
            "failure": failure,
            "start_pose": self._start_pose.copy(),
            "tcp_pose": rel,
            "tilt": tilt,
            "peak_force": self._take_peak(),
            "stale_cycles": loop.stale_cycles if loop is not None else 0,
            "force_cycles": loop.cycles if loop is not None else 0,
            "dropped_frames": dropped,
            "frame_age": age,
            "target_wrench": np.zeros(6),
            "observe_s": time.monotonic() - t_start,
        }
        return {"image": image, "wrench": wrench}, info
