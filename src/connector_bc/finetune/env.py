"""The residual env: the twin with the frozen BC policy inside (ResiP-style, issue 17).

A Gymnasium wrapper over :class:`~connector_bc.sim.env.ConnectorInsertionEnv`. Each step it adds
the agent's bounded correction to the BC action of the last observation, applies the run loop's
clamp to the sum, steps the twin, and steps the BC policy on the new observation.

## Observation space
``Box(-inf, inf, (F + 12,), float32)``, built by :class:`~connector_bc.policy.residual.ResidualInputs`
from the env's observation (image, measured wrench) alone:

| slice | key | meaning |
|---|---|---|
| ``[0, F)`` | features | the BC network's feature vector x of this step |
| ``[F, F + 6)`` | bc_action | the BC action a_bc (first action of the chunk, in [-1, 1]) |
| ``[F + 6, F + 12)`` | wrench | the measured (noisy) wrench, z-normalised with the BC run's statistics |

No privileged state: ``info["privileged"]`` (the true relative pose, contact, penetration) and the
episode's hidden realism draws (part placement, tracking gains) never enter it. PPO's critic sees
the same vector (no asymmetric critic).

## Action space
``Box(-1, 1, (6,), float32)``: u, the correction before its scale. The twin receives
``clip(a_bc + scale * clip(u, -1, 1), -limit, limit)``, with ``limit`` the run loop's
``RunLoopConfig().action_limit`` (the twin's: 1), the clamp ``evaluate`` applies to BC + residual.

## Reward
``r = r_success + r_progress``, both in ``info`` (``reward_success``, ``reward_progress``):

| term | value | why |
|---|---|---|
| r_success | 1 on the step the twin reports success (its own reward), else 0 | the objective: the success rate the paper reports |
| r_progress | ``w * (gamma * phi(s') - phi(s))``, ``phi = min(depth / success_depth, 1)``, ``phi(s') = 0`` when the episode terminates | success alone is sparse: where BC jams, every episode returns 0 however close it came. Progress in depth gives PPO a gradient toward the cavity |

r_progress is potential-based shaping (Ng, Harada and Russell 1999, with the terminal potential 0):
its discounted sum over an episode is ``-w * phi(s_0)``, a constant of the start pose, so it
changes no policy's ranking, only how fast PPO finds the better ones; it costs ``w * (1 - gamma) * phi``
per step of waiting at depth. ``w`` = ``progress_weight`` (0.1): well below one success.
``depth`` is the twin's true insertion depth (``info["insertion_depth"]``): a reward is a
training signal of the simulator, never an input of the residual, and the robot needs none.

## Episode end
As the twin's: terminated on success or at the force limit, truncated after ``max_steps`` (300;
``finetune-rl --max-steps``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from connector_bc.policy.residual import ResidualConfig, ResidualInputs


class ResidualEnv(gym.Wrapper):
    """The twin + frozen BC policy; the agent's action is the residual correction (module docstring)."""

    def __init__(self, env: gym.Env, bc, config: ResidualConfig, progress_weight: float = 0.1,
                 gamma: float = 0.99) -> None:
        from connector_bc.rollout import RunLoopConfig

        super().__init__(env)
        self.inputs = ResidualInputs(bc)
        if config.feature_dim != self.inputs.feature_dim:
            raise ValueError(f"ResidualConfig.feature_dim = {config.feature_dim}: the BC network's is "
                             f"{self.inputs.feature_dim}")
        if progress_weight < 0:
            raise ValueError(f"progress_weight = {progress_weight}: must be >= 0")
        self.config = config
        self.progress_weight = float(progress_weight)
        self.gamma = float(gamma)
        self.observation_space, self.action_space = config.spaces()
        self.limits = RunLoopConfig().action_limits  # (6,): the run loop's clamp, as in evaluate
        self._bc_action = np.zeros(6, np.float32)
        self._potential = 0.0

    def _phi(self, info: dict[str, Any]) -> float:
        depth = float(info["insertion_depth"])
        return min(depth / self.env.unwrapped.spec_connector.success_depth, 1.0)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.inputs.reset()
        observation, self._bc_action = self.inputs(obs)
        self._potential = self._phi(info)
        return observation, info

    def step(self, action):
        correction = self.config.correction(np.asarray(action, np.float32).reshape(6))
        target = np.clip(self._bc_action + correction, -self.limits, self.limits).astype(np.float32)
        obs, reward, terminated, truncated, info = self.env.step(target)
        potential = 0.0 if terminated else self._phi(info)
        progress = self.progress_weight * (self.gamma * potential - self._potential)
        self._potential = potential
        info = {**info, "reward_success": float(reward), "reward_progress": float(progress),
                "bc_action": self._bc_action, "correction": correction, "target": target}
        observation, self._bc_action = self.inputs(obs)
        return observation, float(reward) + progress, terminated, truncated, info


def make_residual_env(run: str | Path, config: ResidualConfig | None = None, *, scale: float = 0.1,
                      progress_weight: float = 0.1, gamma: float = 0.99, max_steps: int | None = None,
                      bc=None) -> ResidualEnv:
    """The residual env of a trained BC run: the run's connector, setup and realism profile (its
    dataset's, sim/realism.py), its camera size, and its frozen BC policy (``bc``: loaded from
    ``run`` unless given). ``config``: default a :class:`ResidualConfig` of ``scale`` for the run's
    feature size. ``max_steps``: the twin's episode length (default its 300)."""
    from connector_bc.evaluation.runs import run_twin
    from connector_bc.policy.runtime import load_policy
    from connector_bc.sim.env import MAX_STEPS, ConnectorInsertionEnv

    bc = load_policy(run) if bc is None else bc
    bc.eval()
    spec, setup, realism = run_twin(Path(run))
    config = config or ResidualConfig(feature_dim=int(bc.network.feature_dim), scale=scale)
    env = ConnectorInsertionEnv(spec, setup, image_size=bc.config.image_size, realism=realism,
                                max_steps=max_steps or MAX_STEPS)
    return ResidualEnv(env, bc, config, progress_weight=progress_weight, gamma=gamma)


__all__ = ["ResidualEnv", "make_residual_env"]
