"""``human-like-1-dart`` (DART): the env executes the demonstrator's action plus slow noise, and the
store keeps the demonstrator's own action as the label."""

from __future__ import annotations

import numpy as np
import pytest

from connector_bc.demos.demonstrators import make_demonstrator
from connector_bc.demos.perturbed import NoiseConfig, NoiseInjected
from connector_bc.demos.recorder import record_episode
from connector_bc.sim.env import ConnectorInsertionEnv


class _Constant:
    def reset(self) -> None: ...

    def select_action(self, obs, info):
        return np.array([0.1, 0.0, 0.3, 0.0, 0.0, 0.0])


def test_the_label_is_the_clean_action_and_the_noise_drifts_only_fx_fy_tz():
    controller = NoiseInjected(_Constant(), NoiseConfig(), seed=3)
    controller.reset()
    executed = np.stack([controller.select_action({}, {}) for _ in range(400)])
    assert np.array_equal(controller.recorded_action, np.array([0.1, 0.0, 0.3, 0.0, 0.0, 0.0], np.float32))
    noise = executed - [0.1, 0.0, 0.3, 0.0, 0.0, 0.0]
    assert np.all(noise[:, 2:5] == 0)  # no noise on the push or the tilt torques
    assert 0.05 < noise[:, 5].std() < 0.3 and 0.03 < noise[:, 0].std() < 0.2
    lag1 = np.corrcoef(noise[:-1, 5], noise[1:, 5])[0, 1]
    assert lag1 > 0.8  # a slow drift (10-step correlation), not white jitter
    again = NoiseInjected(_Constant(), NoiseConfig(), seed=3)
    again.reset()
    assert np.array_equal(executed, np.stack([again.select_action({}, {}) for _ in range(400)]))
    with pytest.raises(ValueError, match="NoiseConfig"):
        NoiseConfig(yaw_sigma=-1.0)


def test_the_recorder_stores_the_label_and_the_env_executes_the_noisy_action():
    # seeded: the F/T noise of `ideal` is drawn per reset, and about 1 noise draw in 30 (seed 7 of
    # 0-29) leaves this demo short of the depth, which made an unseeded run fail now and then in CI
    env = ConnectorInsertionEnv("D", "positioning", image_size=16, realism="ideal", seed=0)
    try:
        controller = make_demonstrator("human-like-1-dart", env, seed=0)
        executed: list[np.ndarray] = []
        labels: list[np.ndarray] = []
        inner = controller.select_action

        def spy(obs, info):
            executed.append(inner(obs, info))
            labels.append(controller.recorded_action.copy())
            return executed[-1]

        controller.select_action = spy
        episode = record_episode(env, controller, (1.0e-3, -0.5e-3, 3.0e-3, 0.03))
        assert np.array_equal(episode.data["action"], np.stack(labels))
        assert not np.allclose(np.stack(executed), np.stack(labels), atol=1e-3)
        assert episode.success  # human-like-1 still inserts through the noise
    finally:
        env.close()
