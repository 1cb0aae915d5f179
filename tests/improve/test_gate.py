"""The gates of the run loop: the twin operator's take-over rule and hand-back, and the labels."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from connector_bc.connectors import load_connector
from connector_bc.improve.gate import TwinGateConfig, TwinOperatorGate
from connector_bc.rollout import run_episode

MM = 1e-3


class Operator:
    """A demonstrator double: perfect eyes, no lag, a constant push."""

    def __init__(self):
        self.config = SimpleNamespace(lag_steps=0, bias_lateral=0.0, jitter_lateral=0.0, yaw_from_corners=False,
                                      bias_yaw=0.0, jitter_yaw=0.0)
        self.resets = 0

    def reset(self):
        self.resets += 1

    def select_action(self, obs, info):
        return np.array([0, 0, 0.5, 0, 0, 0], np.float32)


class ScriptedRobot:
    """A Robot whose plug pose is a function of the step: ``pose(t) -> (x, y, z, yaw)``."""

    def __init__(self, pose, force=lambda t: 0.0, steps=80):
        self.pose, self.force, self.steps, self.t = pose, force, steps, 0

    def _observe(self):
        info = {"privileged": {"relative_pose": np.asarray(self.pose(self.t), float)}, "steps": self.t,
                "is_success": False, "failure": None}
        return {"wrench": np.array([0, 0, -self.force(self.t), 0, 0, 0], np.float32),
                "image": np.zeros((8, 8), np.uint8)}, info

    def reset(self, start_pose):
        self.t = 0
        return self._observe()

    def step(self, action):
        self.t += 1
        obs, info = self._observe()
        return obs, info, self.t >= self.steps

    def stop(self):
        pass


class Policy:
    def reset(self):
        pass

    def select_action(self, obs, info):
        return np.zeros(6, np.float32)


def gated(robot, config=None):
    gate = TwinOperatorGate(Operator(), load_connector("car_door"), config or TwinGateConfig())
    records = []
    result = run_episode(robot, Policy(), None, on_record=records.append, gate=gate, max_steps=robot.steps)
    return result, [r.actor for r in records], gate


@pytest.mark.parametrize("name, pose, force, step", [
    ("no_progress", lambda t: (3 * MM, 0, 5 * MM, 0), lambda t: 0.0, 40),  # hovering high, never closer
    ("stopped_at_mouth", lambda t: (3 * MM, 0, 1 * MM, 0), lambda t: 0.0, 19),  # still, 1 mm above the mouth
    ("tilted_at_mouth", lambda t: (0, 0, 1.9 * MM - 0.1 * MM * t, math.radians(5)), lambda t: 0.0, 9),
    # 2 mm farther from the mouth centre: hypot(x, 6 mm) from 6.32 to 8.32 mm, x = 5.76 mm at t = 19
    ("drifting", lambda t: (2 * MM + 0.2 * MM * t, 0, 6 * MM, 0), lambda t: 0.0, 19),
    ("force", lambda t: (0, 0, 0, 0), lambda t: 45.0 if t >= 5 else 0.0, 5),  # 45 N > 0.8 x 50 N
])
def test_the_operator_takes_over_by_each_rule(name, pose, force, step):
    result, actors, gate = gated(ScriptedRobot(pose, force))
    assert result.interventions[0]["reason"] == name
    assert result.interventions[0]["step"] == step
    assert actors[:step] == ["policy"] * step and actors[step] == "operator"
    assert result.operator_steps == actors.count("operator") == len(actors) - step  # drives to the end
    assert result.interventions[0]["handback"] is None and gate.operator.resets == 1


def test_a_policy_that_progresses_is_left_alone():
    result, actors, _ = gated(ScriptedRobot(lambda t: (3 * MM * (1 - t / 80), 0, 10 * MM - 0.2 * MM * t, 0)))
    assert result.operator_steps == 0 and set(actors) == {"policy"} and result.interventions == []


def test_it_hands_back_once_aligned_and_entering_and_watches_afresh():
    def pose(t):  # stands at the mouth until the operator has it; from step 30 it enters
        if t < 30:
            return (0.2 * MM, 0, 1 * MM, 0)
        return (0, 0, -0.1 * MM * (t - 30), 0)

    result, actors, _ = gated(ScriptedRobot(pose, steps=120))
    first = result.interventions[0]
    assert first["reason"] == "stopped_at_mouth" and first["step"] == 19
    # hand-back: >= 10 steps held, >= 0.75 mm (half the chamfer) and 0.5 mm deeper than at the take-over
    assert first["handback"] == 38
    assert actors[19:38] == ["operator"] * 19 and actors[38] == "policy"
    # afterwards the plug keeps going in: no second take-over
    assert len(result.interventions) == 1 and result.operator_steps == 19


def test_config_rejects_bad_values():
    with pytest.raises(ValueError, match="force_fraction"):
        TwinGateConfig(force_fraction=1.5)
    with pytest.raises(ValueError, match="stall_steps"):
        TwinGateConfig(stall_steps=0)


def test_the_gate_on_the_twin_with_the_human_like_operator(tmp_path):
    """A policy that never moves: the human-like demonstrator takes over and inserts; the labels
    reach the store (source intervention, data/actor) and survive a deep validation."""
    from connector_bc.data.store import DemoStore, EpisodeMeta
    from connector_bc.data.validate import validate_store
    from connector_bc.demos.demonstrators import make_demonstrator
    from connector_bc.robot.runlog import EpisodeBuffer
    from connector_bc.sim.env import ConnectorInsertionEnv
    from connector_bc.sim.robot import SimRobot

    spec = load_connector("car_door")
    env = ConnectorInsertionEnv(spec, image_size=32)
    gate = TwinOperatorGate(make_demonstrator("human-like-2", env, seed=0), spec, TwinGateConfig(stall_steps=20))
    buffer = EpisodeBuffer()
    pose = np.array([2 * MM, -1 * MM, 5 * MM, math.radians(2)])
    result = run_episode(SimRobot(env, seed=0), Policy(), pose, on_record=buffer.add, gate=gate,
                         max_steps=env.max_steps)
    env.close()
    assert result.success, result.failure
    assert result.interventions[0]["reason"] == "no_progress" and result.operator_steps > 0
    data = buffer.data()
    assert data["actor"][0] == 1 and data["actor"][-1] == 0  # policy first, the operator at the end
    store = DemoStore.create(tmp_path / "s.zarr", image_size=(32, 32))
    store.add_episode(data, EpisodeMeta(connector="car_door", setup="car_door", source="intervention", split="train",
                                        pose_index=-1, start_pose=tuple(pose), success=True))
    again = DemoStore.open(tmp_path / "s.zarr")
    names = again.episode_actors(0)
    assert names[0] == "policy" and (names == "operator").sum() == result.operator_steps
    report = validate_store(tmp_path / "s.zarr", deep=True)
    assert report.ok, report.problems
