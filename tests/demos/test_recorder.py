import numpy as np

from connector_bc.demos.recorder import EpisodeAborted, record_episode
from fake_env import ConstantController, FakeEnv


def test_records_aligned_steps():
    env = FakeEnv(image_size=8, steps_to_success=5)
    ep = record_episode(env, ConstantController(), (0.001, 0.0, 0.002, 0.1))
    assert ep.success and ep.failure is None and ep.steps == 5
    assert env.resets == [(0.001, 0.0, 0.002, 0.1)]
    assert ep.data["image"].shape == (5, 8, 8) and ep.data["image"].dtype == np.uint8
    # step t holds the observation the action was chosen from: the first is the reset observation
    np.testing.assert_array_equal(ep.data["wrench"][:, 0], np.arange(5))
    np.testing.assert_allclose(ep.data["time"], np.arange(5) * 0.05)
    np.testing.assert_allclose(ep.data["privileged_pose"][0], [0.001, 0, 0.002, 0.1], rtol=1e-6)
    assert ep.data["action"].shape == (5, 6) and ep.data["action"].dtype == np.float32


def test_failure_mode_and_stop():
    env = FakeEnv(max_steps=7)
    ep = record_episode(env, ConstantController(), (-0.001, 0, 0, 0))
    assert not ep.success and ep.failure == "jammed" and ep.steps == 7
    calls = iter([False, False, True])
    assert record_episode(env, ConstantController(), (0, 0, 0, 0), should_stop=lambda: next(calls)) is None


def test_controller_can_discard_and_actions_are_clipped():
    class Wild(ConstantController):
        def select_action(self, obs, info):
            if info["steps"] == 3:
                raise EpisodeAborted
            return np.full(6, 5.0)

    assert record_episode(FakeEnv(), Wild(), (0, 0, 0, 0)) is None

    class Loud(ConstantController):
        def select_action(self, obs, info):
            return np.full(6, -3.0)

    ep = record_episode(FakeEnv(), Loud(), (0, 0, 0, 0))
    assert ep.data["action"].min() == -1.0
