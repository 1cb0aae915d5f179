"""A tiny stand-in for the twin: the episode succeeds after `steps_to_success` steps unless the
start pose's dx is negative (then it times out); each step can sleep (for kill tests)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np


class FakeEnv:
    def __init__(self, image_size: int = 8, steps_to_success: int = 6, max_steps: int = 12, step_sleep: float = 0.0):
        self.image_size = image_size
        self.steps_to_success = steps_to_success
        self.max_steps = max_steps
        self.step_sleep = step_sleep
        self.setup = "car_door"
        self.unwrapped = self
        self.resets: list[tuple] = []

    def _obs(self):
        img = np.full((self.image_size, self.image_size), self._t % 256, np.uint8)
        return {"image": img, "wrench": np.full(6, self._t, np.float32)}

    def _info(self, done: bool = False):
        success = done and self._pose[0] >= 0 and self._t >= self.steps_to_success
        return {
            "is_success": success,
            "failure": None if (success or not done) else "jammed",
            "time": self._t * 0.05,
            "steps": self._t,
            "privileged": {"relative_pose": np.asarray(self._pose) * (1 - self._t / self.max_steps)},
        }

    def reset(self, *, seed=None, options=None):
        self._pose = tuple(options["start_pose"])
        self.resets.append(self._pose)
        self._t = 0
        return self._obs(), self._info()

    def step(self, action):
        time.sleep(self.step_sleep)
        self._t += 1
        terminated = self._pose[0] >= 0 and self._t >= self.steps_to_success
        truncated = self._t >= self.max_steps and not terminated
        return self._obs(), 0.0, terminated, truncated, self._info(terminated or truncated)

    def close(self):
        pass


class ConstantController:
    """Pushes in; after `mark_after` steps of its `mark_episode`-th reset it touches `marker`."""

    def __init__(self, marker: Path | None = None, mark_episode: int = -1, mark_after: int = 3, counter: list | None = None):
        self.marker, self.mark_episode, self.mark_after = marker, mark_episode, mark_after
        self.counter = counter if counter is not None else [0]
        self._steps = 0

    def reset(self):
        self.counter[0] += 1
        self._steps = 0

    def select_action(self, obs, info):
        self._steps += 1
        if self.marker is not None and self.counter[0] - 1 == self.mark_episode and self._steps == self.mark_after:
            self.marker.touch()
        return np.array([0, 0, 0.5, 0, 0, 0], np.float32)
