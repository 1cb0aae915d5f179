"""The one run loop shared by the twin and real hardware.

``run_episode(robot, controller, start_pose)`` drives anything that satisfies the ``Robot``
protocol: ``sim.robot.SimRobot`` (the twin) and ``robot.ur.URRobot`` (a UR through ur_rtde).
``evaluate`` and ``connector-bc robot run`` both call it, so the loop that is tested in the twin
is the loop that runs on hardware.
"""

from __future__ import annotations

from collections.abc import Callable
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


@dataclass
class EpisodeResult:
    start_pose: np.ndarray
    success: bool
    steps: int
    failure: str | None
    info: dict[str, Any] = field(default_factory=dict)


StepCallback = Callable[[int, dict[str, np.ndarray], np.ndarray, dict[str, Any]], None]


def run_episode(robot: Robot, controller: Controller, start_pose: np.ndarray | None,
                on_step: StepCallback | None = None, max_steps: int = 300) -> EpisodeResult:
    """Roll ``controller`` out on ``robot`` from ``start_pose`` until the robot reports done.

    ``on_step(t, obs, action, info)`` sees every step (videos, logs). ``robot.stop()`` always runs.
    """
    try:
        obs, info = robot.reset(start_pose)
        controller.reset()
        done = False
        steps = 0
        while not done and steps < max_steps:
            action = np.asarray(controller.select_action(obs, info), dtype=np.float32)
            obs, info, done = robot.step(action)
            steps += 1
            if on_step is not None:
                on_step(steps, obs, action, info)
        return EpisodeResult(
            start_pose=np.asarray(info.get("start_pose", start_pose)),
            success=bool(info.get("is_success", False)),
            steps=int(info.get("steps", steps)),
            failure=info.get("failure"),
            info=info,
        )
    finally:
        robot.stop()
