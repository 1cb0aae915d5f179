"""The one run loop shared by the twin and real hardware.

``run_episode(robot, controller, start_pose)`` drives anything that satisfies the ``Robot``
protocol: ``sim.robot.SimRobot`` (the twin) and ``robot.ur.URRobot`` (a UR through ur_rtde).
``evaluate`` and ``connector-bc robot run`` both call it, so the loop that is tested in the twin
is the loop that runs on hardware.

One step of the loop: observe (the robot returned ``obs, info``) -> safety checks -> infer
(``controller.select_action``) -> clamp -> deadline check -> command (``robot.step(target)``).

Watchdog and safety limits (:class:`RunLoopConfig`; every check is off when its field is None):

| check | rule | stop reason |
|---|---|---|
| clamp | the target is clipped to ``±action_limit`` (normalised units) | - |
| invalid action | a NaN or infinite action | ``invalid_action`` |
| deadline | observe -> command took longer than ``deadline_s``: a **miss**. The late action is discarded and a **zero target wrench** is sent instead (in force mode: stay compliant, push nowhere; the arm yields to contact and comes to rest), never the previous target. ``max_consecutive_misses`` misses in a row stop the episode | ``deadline`` |
| sensor | a non-finite wrench reading (or peak force): always on, since ``NaN > limit`` is False and would disable every limit | ``invalid_sensor`` |
| damage | the measured force norm (or ``info["peak_force"]``, the robot's peak since the last step) exceeds ``force_limit``, or the torque norm ``torque_limit`` | ``damage_limit`` |
| workspace | ``info["tcp_pose"]`` = (x, y, z, yaw) relative to the socket leaves :class:`Workspace` | ``workspace`` |
| signals | SIGINT (Ctrl-C) or SIGTERM (with ``handle_signals``); a second signal raises ``KeyboardInterrupt`` at once | ``interrupted`` |
| exception | anything raised | re-raised |

Whatever ends the episode, ``robot.stop()`` runs in a ``finally``. A stop by the loop sets
``EpisodeResult.failure`` to the stop reason. The default config (``RunLoopConfig()``) is the
twin's: no wall-clock deadline (sim time is not wall time) and no extra limits (the env terminates
on its own force limit), so ``evaluate`` is unchanged. Hardware passes
``URConfig.loop_config()`` (docs/real_robot.md lists its defaults).

**The gate: who holds the puck** (HG-DAgger, ``connector-bc improve``). With a ``gate``, the
operator may take over at any step and hand back later. Every step the policy is asked first (so
its history stays current and a hand-back is bumpless), then ``gate.decide(obs, info, action)``
returns None (the policy's action goes) or the operator's action (it goes instead). Every
:class:`StepRecord` says who acted (``actor``: ``policy`` or ``operator``); the safety checks, the
clamp and the watchdog apply to whoever acts. ``EpisodeResult.operator_steps`` counts the
operator's steps and ``interventions`` lists each take-over (step, reason, hand-back step).
The twin's gate is the human-like demonstrator watching the policy, the UR's a SpaceMouse
(``improve/gate.py``).

``on_record(StepRecord)`` sees every step with the observation the action was chosen from, the
target actually sent, the latency and the misses: the run log (``robot/runlog.py``) and the
teleop recorder are built on it.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np


class Robot(Protocol):
    """Observe the wrench, the image and the time; apply a target wrench; reset; stop."""

    def reset(self, start_pose: np.ndarray | None) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Move to the start pose (tare the sensor) and return the first (obs, info)."""

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, Any], bool]:
        """Apply a normalised target wrench for one control period; return (obs, info, done)."""

    def stop(self) -> None:
        """Stop safely. Must be idempotent; the loop calls it in a ``finally``."""


class Controller(Protocol):
    def reset(self) -> None: ...

    def select_action(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray: ...


class Gate(Protocol):
    """Decides every step whether the operator overrides the policy (module docstring)."""

    events: list[dict[str, Any]]
    """One entry per take-over this episode: ``{"step", "reason", "handback"}`` (handback None
    while the operator still drives or when it drove to the end)."""

    def reset(self) -> None:
        """A new episode: the policy holds the puck."""

    def decide(self, obs: dict[str, np.ndarray], info: dict[str, Any], action: np.ndarray) -> np.ndarray | None:
        """None: the policy's ``action`` goes; else the operator's action (6,)."""


ACTORS = ("operator", "policy")
"""Who chose a step's action (``StepRecord.actor``; data/schema.py stores the index)."""

STOP_REASONS = ("deadline", "damage_limit", "workspace", "interrupted", "invalid_action", "invalid_sensor")


@dataclass(frozen=True)
class Workspace:
    """A box for the TCP, ``(x, y, z, yaw)`` relative to the socket's nominal pose (m, rad).

    Read from ``info["tcp_pose"]`` (the twin and the UR both report it in that frame).
    """

    low: tuple[float, float, float, float]
    high: tuple[float, float, float, float]

    def __post_init__(self) -> None:
        if len(self.low) != 4 or len(self.high) != 4:
            raise ValueError("Workspace: low and high need 4 entries (x, y, z, yaw)")
        if any(lo > hi for lo, hi in zip(self.low, self.high, strict=True)):
            raise ValueError(f"Workspace: low {self.low} must be <= high {self.high}")

    @classmethod
    def from_spec(cls, spec: Any, margin: float = 0.005, yaw_margin: float = math.radians(5.0)) -> Workspace:
        """The connector's tolerance region grown by ``margin`` (m) and ``yaw_margin`` (rad); in z
        from the full insertion depth below the mouth to the highest start height above it."""
        tol = spec.tolerance
        half = tol.lateral_range / 2 + margin
        yaw = tol.yaw_range / 2 + yaw_margin
        top = tol.axial_min + tol.axial_range + margin
        bottom = -(spec.socket.depth + margin)
        return cls(low=(-half, -half, bottom, -yaw), high=(half, half, top, yaw))

    def violation(self, tcp_pose: Sequence[float]) -> str | None:
        """None inside; else which coordinate is out and by how much."""
        pose = np.asarray(tcp_pose, dtype=np.float64).reshape(-1)[:4]
        for name, value, lo, hi, unit, scale in zip(
            ("x", "y", "z", "yaw"), pose, self.low, self.high, ("mm", "mm", "mm", "deg"),
            (1e3, 1e3, 1e3, math.degrees(1.0)), strict=True,
        ):
            if not lo <= value <= hi:
                return f"tcp {name} = {value * scale:.1f} {unit} outside [{lo * scale:.1f}, {hi * scale:.1f}]"
        return None


@dataclass(frozen=True)
class RunLoopConfig:
    """The watchdog and safety limits of :func:`run_episode`. ``RunLoopConfig()`` is the twin's."""

    deadline_s: float | None = None
    """Observe -> command budget, s (hardware: 0.05 = one 20 Hz period). None = no watchdog."""
    max_consecutive_misses: int = 3
    """Deadline misses in a row that stop the episode."""
    action_limit: float | tuple[float, ...] = 1.0
    """The target is clipped to ±this, normalised units (scalar or one per axis)."""
    force_limit: float | None = None
    """Damage limit on the measured force norm, N."""
    torque_limit: float | None = None
    """Damage limit on the measured torque norm, N·m."""
    workspace: Workspace | None = None
    handle_signals: bool = False
    """Turn SIGINT/SIGTERM into a clean stop (main thread only). Hardware: True."""

    def __post_init__(self) -> None:
        if self.deadline_s is not None and not self.deadline_s > 0:
            raise ValueError(f"RunLoopConfig: deadline_s = {self.deadline_s}: must be > 0 or None")
        if self.max_consecutive_misses < 1:
            raise ValueError(f"RunLoopConfig: max_consecutive_misses = {self.max_consecutive_misses}: must be >= 1")
        limit = np.broadcast_to(np.asarray(self.action_limit, dtype=np.float64), (6,))
        if not np.all((limit > 0) & (limit <= 1)):
            raise ValueError(f"RunLoopConfig: action_limit = {self.action_limit}: must be in (0, 1]")
        for name in ("force_limit", "torque_limit"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise ValueError(f"RunLoopConfig: {name} = {value}: must be > 0 or None")

    @property
    def action_limits(self) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.action_limit, dtype=np.float32), (6,)).copy()


@dataclass
class StepRecord:
    """One step as the loop saw it (what the run log stores)."""

    step: int
    """0-based index of the step."""
    obs: dict[str, np.ndarray]
    """The observation the action was chosen from."""
    info: dict[str, Any]
    """The info that came with ``obs``."""
    action: np.ndarray
    """(6,) float32, what the controller returned."""
    target: np.ndarray
    """(6,) float32, what was sent: the clamped action, or zeros on a deadline miss."""
    latency_s: float
    """Observe -> command, s (wall clock), including the robot's own ``info["observe_s"]``."""
    missed: bool
    consecutive_misses: int
    misses: int
    actor: str = "policy"
    """Who chose ``action``: ``policy``, or ``operator`` when a gate had taken over."""


@dataclass
class EpisodeResult:
    start_pose: np.ndarray
    success: bool
    steps: int
    failure: str | None
    info: dict[str, Any] = field(default_factory=dict)
    stop_reason: str | None = None
    """Set when the loop itself stopped the episode (one of ``STOP_REASONS``)."""
    stop_detail: str | None = None
    """A sentence for the operator, e.g. "|F| = 63.2 N > 50 N"."""
    misses: int = 0
    max_latency_s: float = 0.0
    operator_steps: int = 0
    """Steps the operator drove (a gate's take-overs); 0 without a gate."""
    interventions: list[dict[str, Any]] = field(default_factory=list)
    """The gate's take-overs: ``{"step", "reason", "handback"}`` each."""


StepCallback = Callable[[int, dict[str, np.ndarray], np.ndarray, dict[str, Any]], None]
RecordCallback = Callable[[StepRecord], None]


@contextmanager
def _signal_guard(enabled: bool) -> Iterator[Callable[[], str | None]]:
    """While active, SIGINT/SIGTERM set a flag (the loop stops at its next check); a second signal
    raises KeyboardInterrupt. Yields a function returning the first signal's name, or None."""
    caught: list[str] = []
    if not enabled or threading.current_thread() is not threading.main_thread():
        yield lambda: None
        return

    def handler(signum: int, frame: Any) -> None:
        if caught:
            raise KeyboardInterrupt(f"second signal ({signal.Signals(signum).name})")
        caught.append(signal.Signals(signum).name)

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield lambda: caught[0] if caught else None
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def _safety_stop(config: RunLoopConfig, obs: dict[str, np.ndarray], info: dict[str, Any]) -> tuple[str, str] | None:
    wrench = np.asarray(obs["wrench"], dtype=np.float64)
    peak = float(info.get("peak_force", 0.0))
    if not (np.all(np.isfinite(wrench)) and math.isfinite(peak)):
        # checked first and always: every comparison with NaN is False, so no limit below could fire
        return "invalid_sensor", f"non-finite wrench reading {wrench.tolist()} (peak force {peak})"
    if config.force_limit is not None:
        force = max(float(np.linalg.norm(wrench[:3])), peak)
        if force > config.force_limit:
            return "damage_limit", f"|F| = {force:.1f} N > {config.force_limit:g} N"
    if config.torque_limit is not None:
        torque = float(np.linalg.norm(wrench[3:]))
        if torque > config.torque_limit:
            return "damage_limit", f"|T| = {torque:.2f} N·m > {config.torque_limit:g} N·m"
    if config.workspace is not None:
        if "tcp_pose" not in info:
            raise KeyError("RunLoopConfig.workspace is set but the robot reports no info['tcp_pose']")
        detail = config.workspace.violation(info["tcp_pose"])
        if detail is not None:
            return "workspace", detail
    return None


def run_episode(robot: Robot, controller: Controller, start_pose: np.ndarray | None,
                on_step: StepCallback | None = None, max_steps: int = 300, *,
                config: RunLoopConfig | None = None, on_record: RecordCallback | None = None,
                gate: Gate | None = None) -> EpisodeResult:
    """Roll ``controller`` out on ``robot`` from ``start_pose`` until the robot reports done, the
    step limit, or a stop of the watchdog and safety limits of ``config`` (module docstring).
    ``gate``: the operator may take over (module docstring, "The gate").

    ``on_step(t, obs, target, info)`` sees every step after it ran (videos); ``on_record`` sees
    the :class:`StepRecord` before it is sent (logs). ``robot.stop()`` always runs.
    """
    config = config or RunLoopConfig()
    limits = config.action_limits
    clock = time.perf_counter
    steps = misses = consecutive = operator_steps = 0
    max_latency = 0.0
    stop: tuple[str, str] | None = None
    info: dict[str, Any] = {}
    with _signal_guard(config.handle_signals) as interrupted:
        try:
            obs, info = robot.reset(start_pose)
            t_obs = clock()
            controller.reset()
            if gate is not None:
                gate.reset()
            done = False
            while not done and steps < max_steps:
                caught = interrupted()
                stop = ("interrupted", caught) if caught else _safety_stop(config, obs, info)
                if stop is not None:
                    break
                action = np.asarray(controller.select_action(obs, info), dtype=np.float32).reshape(6)
                actor = "policy"
                if gate is not None:
                    override = gate.decide(obs, info, action)
                    if override is not None:
                        actor, action = "operator", np.asarray(override, dtype=np.float32).reshape(6)
                        operator_steps += 1
                if not np.all(np.isfinite(action)):
                    stop = ("invalid_action", f"action {action.tolist()}")
                    break
                target = np.clip(action, -limits, limits).astype(np.float32)
                latency = clock() - t_obs + float(info.get("observe_s", 0.0))
                max_latency = max(max_latency, latency)
                missed = config.deadline_s is not None and latency > config.deadline_s
                if missed:
                    misses, consecutive = misses + 1, consecutive + 1
                    target = np.zeros(6, dtype=np.float32)  # never the late action, never the last target
                else:
                    consecutive = 0
                if on_record is not None:
                    on_record(StepRecord(steps, obs, info, action, target, latency, missed, consecutive, misses,
                                         actor=actor))
                if missed and consecutive >= config.max_consecutive_misses:
                    stop = ("deadline", f"{consecutive} deadline misses in a row (last {latency * 1e3:.0f} ms > "
                                        f"{config.deadline_s * 1e3:.0f} ms)")
                    break
                obs, info, done = robot.step(target)
                t_obs = clock()
                steps += 1
                if on_step is not None:
                    on_step(steps, obs, target, info)
            if stop is None and (caught := interrupted()):
                stop = ("interrupted", caught)
        finally:
            robot.stop()
    reason, detail = stop if stop is not None else (None, None)
    return EpisodeResult(
        start_pose=np.asarray(info.get("start_pose", start_pose)),
        success=bool(info.get("is_success", False)) and reason is None,
        steps=int(info.get("steps", steps)),
        failure=reason or info.get("failure"),
        info=info,
        stop_reason=reason,
        stop_detail=detail,
        misses=misses,
        max_latency_s=max_latency,
        operator_steps=operator_steps,
        interventions=[dict(e) for e in gate.events] if gate is not None else [],
    )
