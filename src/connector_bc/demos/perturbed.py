"""Demonstrator ``human-like-1-dart``: human-like-1 whose executed action is perturbed, while the
recorded label stays its own (DART, Laskey et al. 2017, "Noise Injection for Robust Imitation
Learning").

Why: issue 13's `failures` traces show BC on D turning the plug to 3–14° of yaw (median about 6°),
from starts inside ±5°, and then stalling. The demos never leave ±5° and never show how to come
back, so once the policy drifts it is out of their distribution (compounding error). DART puts the
demonstrator in the states the policy will drift into and records what it does there: the env
executes ``label + noise``, the store keeps ``label`` (:attr:`NoiseInjected.recorded_action`, read by
``demos/recorder.py``).

| noise | parameter | default |
|---|---|---|
| an Ornstein–Uhlenbeck process per axis: a slow drift, as a policy's error is, not white jitter | ``correlation_steps`` | 10 steps (0.5 s) |
| on the lateral forces fx, fy (normalised action units; 1 = full deflection) | ``lateral_sigma`` | 0.10 (stationary σ) |
| on the yaw torque tz | ``yaw_sigma`` | 0.15 (stationary σ): the plug wanders a few degrees, as BC's did |
| none on the push fz, tx, ty | | |

The noise comes from its own seeded generator, so a demo stays reproducible from (start pose, env
seed, expert seed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from connector_bc.demos.expert_v1 import make_expert


@dataclass(frozen=True)
class NoiseConfig:
    lateral_sigma: float = 0.10
    yaw_sigma: float = 0.15
    correlation_steps: float = 10.0

    def __post_init__(self) -> None:
        if min(self.lateral_sigma, self.yaw_sigma) < 0 or self.correlation_steps <= 0:
            raise ValueError(f"NoiseConfig: sigmas must be >= 0 and correlation_steps > 0, got {self}")


class NoiseInjected:
    """A controller that executes ``inner``'s action plus OU noise and records ``inner``'s action."""

    def __init__(self, inner, config: NoiseConfig = NoiseConfig(), seed: int = 0) -> None:
        self.inner, self.config = inner, config
        self.rng = np.random.default_rng(np.random.SeedSequence([seed, 0xDA27]))
        decay = math.exp(-1.0 / config.correlation_steps)
        self._decay = decay
        sigma = np.array([config.lateral_sigma, config.lateral_sigma, 0.0, 0.0, 0.0, config.yaw_sigma])
        self._drive = sigma * math.sqrt(1.0 - decay**2)  # keeps the stationary σ at ``sigma``
        self._noise = np.zeros(6)
        self.recorded_action: np.ndarray | None = None
        """The label of the last step: the demonstrator's own action, without the noise."""

    def reset(self) -> None:
        self.inner.reset()
        self._noise = np.zeros(6)
        self.recorded_action = None

    def select_action(self, obs: dict, info: dict) -> np.ndarray:
        label = np.clip(np.asarray(self.inner.select_action(obs, info), dtype=np.float64).reshape(6), -1.0, 1.0)
        self._noise = self._decay * self._noise + self._drive * self.rng.standard_normal(6)
        self.recorded_action = label.astype(np.float32)
        return np.clip(label + self._noise, -1.0, 1.0)


def make_dart_expert(env, seed: int = 0) -> NoiseInjected:
    """``human-like-1-dart``: human-like-1 with DART noise on what it executes (module docstring)."""
    return NoiseInjected(make_expert(env, seed=seed), seed=seed)


__all__ = ["NoiseConfig", "NoiseInjected", "make_dart_expert"]
