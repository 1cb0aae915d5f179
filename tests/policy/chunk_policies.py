"""A fake policy whose chunks are known, for the execution-mode tests (policy/execution.py)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


class ChunkPolicy:
    """Counts its observations; plan() number p (1, 2, ...) returns ``chunk(p)`` (horizon, 6)."""

    def __init__(self, horizon: int, chunk: Callable[[int], np.ndarray]) -> None:
        class config:  # noqa: N801 - mimics PolicyConfig's attribute
            pass

        config.horizon = horizon
        self.config = config
        self._chunk = chunk
        self.observed = self.plans = 0

    def reset(self) -> None:
        self.observed = self.plans = 0

    def observe(self, obs, info=None) -> None:
        self.observed += 1

    def plan(self) -> np.ndarray:
        self.plans += 1
        return self._chunk(self.plans)

    def select_action(self, obs, info=None) -> np.ndarray:  # the paper's receding horizon
        self.observe(obs)
        return self.plan()[0]
