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
