"""How a predicted chunk becomes one action per 20 Hz step.

The paper re-plans every step and executes only the first action of each h-step chunk
(``receding``). ACT (Zhao et al. 2023) averages the actions that earlier chunks predicted for the
current step (``ensemble``, temporal ensembling), and Diffusion Policy executes several steps of
a chunk open-loop (``chunk``). Every mode observes every step, so the k-step history stays the
one the network was trained on.

| ``--execute`` | old spelling | mode | per step | parameter |
|---|---|---|---|---|
| ``first`` | ``receding`` | ``receding`` | plan, execute chunk[0] (the paper) | - |
| ``n:N`` | ``chunk:N`` | ``chunk`` | plan every N steps, execute the chunk's next action in between | ``steps`` = N (1..h) |
| ``ensemble[:m]`` | same | ``ensemble`` | plan, execute the weighted mean of every chunk's prediction for this step | ``decay`` = m: weight exp(-m * i), i = 0 for the oldest prediction (ACT's m = 0.01, the default) |

The issue's spellings (``first``, ``n:N``, ``ensemble:m``) are the canonical ones: :meth:`ExecutionConfig.label`
writes them into result JSON; the old ones (``receding``, ``chunk:N``) are parsed as aliases.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from connector_bc.policy.runtime import clip_finite

EXECUTION_MODES = ("receding", "chunk", "ensemble")
SPELLINGS = {"first": "receding", "receding": "receding", "n": "chunk", "chunk": "chunk", "ensemble": "ensemble"}
"""What ``--execute`` accepts before the colon -> the mode."""


@dataclass(frozen=True)
class ExecutionConfig:
    mode: str = "receding"
    steps: int = 1
    """``chunk``: actions executed per plan (1 = receding)."""
    decay: float = 0.01
    """``ensemble``: exponential weight per step of age; 0 = a plain mean."""

    def __post_init__(self) -> None:
        if self.mode not in EXECUTION_MODES:
            raise ValueError(f"ExecutionConfig.mode = {self.mode!r}: known: {', '.join(EXECUTION_MODES)}")
        if self.steps < 1:
            raise ValueError(f"ExecutionConfig.steps = {self.steps}: must be >= 1")
        if not math.isfinite(self.decay) or self.decay < 0:
            raise ValueError(f"ExecutionConfig.decay = {self.decay}: must be a finite number >= 0")

    @classmethod
    def parse(cls, text: str) -> ExecutionConfig:
        """``first``, ``n:N`` or ``ensemble[:m]`` (the ``--execute`` flag); ``receding`` and
        ``chunk:N`` are aliases of the first two."""
        spelled, _, arg = text.strip().partition(":")
        if spelled not in SPELLINGS:
            raise ValueError(f"--execute {text!r}: unknown execution mode {spelled!r}; known: first, n:N, ensemble[:m] "
                             "(aliases receding, chunk:N)")
        mode = SPELLINGS[spelled]
        if spelled == "n" and not arg:
            raise ValueError(f"--execute {text!r}: n needs the number of steps, e.g. n:8")
        try:
            if mode == "chunk":
                return cls(mode, steps=int(arg or 1))
            if mode == "ensemble":
                return cls(mode, decay=float(arg) if arg else cls.decay)
        except ValueError as err:
            raise ValueError(f"--execute {text!r}: bad execution mode argument: {err}") from None
        if arg:
            raise ValueError(f"--execute {text!r}: execution mode {spelled} takes no argument")
        return cls(mode)

    def label(self) -> str:
        """The canonical ``--execute`` spelling: first | n:N | ensemble:m (parse(label()) == self)."""
        return {"receding": "first", "chunk": f"n:{self.steps}", "ensemble": f"ensemble:{self.decay:g}"}[self.mode]


class ChunkExecutor:
    """A Controller around a policy with ``reset()``, ``observe(obs)`` and ``plan() -> (h, 6)``."""

    def __init__(self, policy, config: ExecutionConfig) -> None:
        horizon = policy.config.horizon
        if config.mode == "chunk" and config.steps > horizon:
            raise ValueError(f"--execute n:{config.steps}: more steps than the policy's horizon h = {horizon}")
        self.policy = policy
        self.config = config
        self._queue: deque[np.ndarray] = deque()
        self._chunks: deque[np.ndarray] = deque(maxlen=horizon)  # newest last; chunk j planned j steps ago

    def reset(self) -> None:
        self.policy.reset()
        self._queue.clear()
        self._chunks.clear()

    def select_action(self, obs: dict, info: dict | None = None) -> np.ndarray:
        self.policy.observe(obs, info)
        c = self.config
        if c.mode == "receding":
            action = self.policy.plan()[0]
        elif c.mode == "chunk":
            if not self._queue:
                self._queue.extend(self.policy.plan()[: c.steps])
            action = self._queue.popleft()
        else:
            self._chunks.append(self.policy.plan())
            n = len(self._chunks)
            # the chunk planned `age` steps ago predicted this step at index `age`
            preds = np.stack([chunk[n - 1 - i] for i, chunk in enumerate(self._chunks)])  # oldest first
            weights = np.exp(-c.decay * np.arange(n))
            action = (weights[:, None] * preds).sum(0) / weights.sum()
        return clip_finite(action)


def with_execution(policy, config: ExecutionConfig | None):
    """The policy itself for the paper's receding horizon, else a :class:`ChunkExecutor`."""
    if config is None or config.mode == "receding":
        return policy
    return ChunkExecutor(policy, config)


__all__ = ["SPELLINGS", "EXECUTION_MODES", "ChunkExecutor", "ExecutionConfig", "with_execution"]
