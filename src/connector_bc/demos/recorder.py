"""Record one env episode driven by a controller, at the env's 20 Hz control rate.

Alignment (what index t means): step t of an episode stores the observation the controller saw
(``wrench[t]``, ``image[t]``, ``time[t]``, ``privileged_pose[t]``, ``tcp_pose[t]``) and the action it chose from it
(``action[t]``). So ``action[t]`` is the paper's target wrench ŵ_{t+1} for the history ending at
t (eq. 2). The observation after the last action is not stored (no action belongs to it); an
episode of T steps therefore has T observations and T actions.

A controller may execute one action and label the step with another: when it has a
``recorded_action`` after ``select_action`` (DART, ``demos/perturbed.py``), that is what the store
keeps, and the env steps with the action it returned.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np


class Controller(Protocol):
    """docs/ARCHITECTURE.md: anything that produces actions."""

    def reset(self) -> None: ...

    def select_action(self, obs: dict, info: dict) -> np.ndarray: ...


class EpisodeAborted(Exception):
    """Raised by a controller (e.g. a teleop "discard" key) to drop the episode in progress."""


@dataclass
class Episode:
    """One recorded episode: per-step arrays (STEP_KEYS of the store) and its outcome."""

    data: dict[str, np.ndarray]
    success: bool
    failure: str | None
    start_pose: tuple[float, float, float, float]
    steps: int
    info: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class RecorderConfig:
    realtime: bool = False
    """Pace steps to wall-clock ``control_hz`` (needed for a human operator; off for the expert)."""
    control_hz: float = 20.0
    max_steps: int = 10_000
    """A safety stop in case the env never truncates (the registered env truncates at 300)."""

    def __post_init__(self) -> None:
        if self.control_hz <= 0:
            raise ValueError(f"control_hz must be > 0, got {self.control_hz}")
        if self.max_steps < 1:
            raise ValueError(f"max_steps must be >= 1, got {self.max_steps}")


def _relative_pose(info: dict) -> np.ndarray:
    pose = (info.get("privileged") or {}).get("relative_pose")
    return np.full(4, np.nan, np.float32) if pose is None else np.asarray(pose, np.float32).reshape(4)


def _tcp_pose(info: dict) -> np.ndarray:
    pose = info.get("tcp_pose")
    return np.full(4, np.nan, np.float32) if pose is None else np.asarray(pose, np.float32).reshape(4)


def record_episode(
    env: Any,
    controller: Controller,
    start_pose: tuple[float, float, float, float] | np.ndarray,
    *,
    config: RecorderConfig = RecorderConfig(),
    should_stop: Callable[[], bool] = lambda: False,
    on_step: Callable[[dict, dict], None] | None = None,
) -> Episode | None:
    """Run one episode from ``start_pose``; returns None when ``should_stop()`` turned true mid-way
    (or the controller raised :class:`EpisodeAborted`): the partial episode is discarded.

    ``on_step(obs, info)`` runs after every env step (the teleop viewer syncs there).
    """
    start_pose = tuple(float(v) for v in np.asarray(start_pose).reshape(4))
    obs, info = env.reset(options={"start_pose": start_pose})
    controller.reset()
    dt = 1.0 / config.control_hz
    wrench, image, action, times, pose, tcp = [], [], [], [], [], []
    next_tick = time.perf_counter()
    terminated = truncated = False
    while not (terminated or truncated) and len(action) < config.max_steps:
        if should_stop():
            return None
        try:
            act = np.asarray(controller.select_action(obs, info), dtype=np.float32).reshape(6)
        except EpisodeAborted:
            return None
        act = np.clip(act, -1.0, 1.0)
        label = getattr(controller, "recorded_action", None)
        wrench.append(np.asarray(obs["wrench"], np.float32))
        image.append(np.asarray(obs["image"], np.uint8))
        action.append(act if label is None else np.clip(np.asarray(label, np.float32).reshape(6), -1.0, 1.0))
        times.append(float(info.get("time", len(times) * dt)))
        pose.append(_relative_pose(info))
        tcp.append(_tcp_pose(info))
        obs, _, terminated, truncated, info = env.step(act)
        if on_step is not None:
            on_step(obs, info)
        if config.realtime:
            next_tick += dt
            time.sleep(max(0.0, next_tick - time.perf_counter()))
    success = bool(info.get("is_success", False))
    failure = None if success else (info.get("failure") or ("timeout" if truncated else "unknown"))
    data = {
        "wrench": np.stack(wrench),
        "image": np.stack(image),
        "action": np.stack(action),
        "time": np.asarray(times, np.float64),
        "privileged_pose": np.stack(pose),
        "tcp_pose": np.stack(tcp),
    }
    return Episode(data, success, failure, start_pose, len(action), {k: v for k, v in info.items() if k != "privileged"})
