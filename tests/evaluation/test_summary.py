"""evaluate's summary: every trial falls in exactly one column (issue 19 #4)."""

from __future__ import annotations

from connector_bc.evaluation.runner import FAILURE_MODES, summarise
from connector_bc.rollout import STOP_REASONS


def test_every_trial_is_counted_once_including_loop_stops():
    failures = ["jammed", "invalid_action", "invalid_sensor", "deadline", None, "something_new"]
    episodes = [{"success": True, "steps": 10, "failure": None}] + [
        {"success": False, "steps": 300, "failure": f} for f in failures]
    summary = summarise(episodes)
    assert set(STOP_REASONS) <= set(FAILURE_MODES)
    assert summary["successes"] + sum(summary["failures"].values()) == len(episodes)
    assert summary["failures"]["invalid_action"] == 1 and summary["failures"]["invalid_sensor"] == 1
    assert summary["failures"]["other"] == 2  # None and an unknown name are not lost


def test_a_non_finite_wrench_stops_a_twin_episode_at_once():
    """Issue 19 #2 in the twin's loop: the default RunLoopConfig has no force limit, yet a NaN
    reading must stop the episode (its own reason) before anything is commanded."""
    import numpy as np

    from connector_bc.rollout import run_episode

    class NaNRobot:
        sent: list = []

        def reset(self, start_pose):
            return {"image": np.zeros((8, 8), np.uint8), "wrench": np.array([0, 0, np.nan, 0, 0, 0], np.float32)}, {}

        def step(self, action):
            self.sent.append(action)
            return self.reset(None)[0], {}, False

        def stop(self):
            pass

    class Push:
        def reset(self):
            pass

        def select_action(self, obs, info):
            return np.array([0, 0, 0.6, 0, 0, 0], np.float32)

    robot = NaNRobot()
    result = run_episode(robot, Push(), None, max_steps=10)
    assert result.stop_reason == "invalid_sensor" and robot.sent == [] and not result.success
