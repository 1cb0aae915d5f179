"""The twin behind the ``Robot`` protocol of ``connector_bc.rollout``."""

from __future__ import annotations

from typing import Any

import numpy as np

from connector_bc.sim.env import ConnectorInsertionEnv


class SimRobot:
    def __init__(self, env: ConnectorInsertionEnv, seed: int | None = None):
        self.env = env
        self._seed = seed

    def reset(self, start_pose: np.ndarray | None) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        options = {"start_pose": start_pose} if start_pose is not None else None
        seed, self._seed = self._seed, None  # seed only the first episode, like gymnasium
        return self.env.reset(seed=seed, options=options)

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, Any], bool]:
        obs, _, terminated, truncated, info = self.env.step(action)
        return obs, info, terminated or truncated

    def stop(self) -> None:
        """Nothing to stop in the twin; the env stays open for the next episode."""
