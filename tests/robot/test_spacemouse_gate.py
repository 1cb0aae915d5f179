"""The SpaceMouse gate on the UR: a fake pyspacemouse device and the fake RTDE pair."""

from __future__ import annotations

import json

import numpy as np

from connector_bc.cli import main
from connector_bc.data.store import DemoStore
from connector_bc.data.validate import validate_store
from connector_bc.demos.teleop import SpaceMouseConfig, SpaceMouseController
from connector_bc.improve.gate import SpaceMouseGate, SpaceMouseGateConfig
from connector_bc import robot_commands as commands
from connector_bc.robot.fakes import FakeSpaceMouse, FakeSpaceMouseState, FakeUR, fake_rtde_pair
from connector_bc.robot.runlog import EpisodeBuffer
from connector_bc.robot.ur import URRobot
from connector_bc.rollout import run_episode
from connector_bc.sim.scripted import BlindController

ROBOT_FLAGS = ["--robot-ip", "192.0.2.1", "--socket-tcp-pose", "0.45", "-0.1", "0.2", "3.14159", "0", "0",
               "--payload-mass", "0.4", "--payload-cog", "0", "0", "0.05", "--settle-time", "0"]
REST, PUSH = FakeSpaceMouseState(), FakeSpaceMouseState(x=0.5, z=-0.02)  # x past the 0.1 dead zone


def script():
    """5 reads at rest (the policy drives), 4 deflected (take-over at once), then rest: the 10th
    rest read (0.5 s at 20 Hz) hands back."""
    return FakeSpaceMouse([REST] * 5 + [PUSH] * 4 + [REST])


def test_a_deflection_takes_over_at_once_and_rest_hands_back(spec, make_config):
    control, receive, ur = fake_rtde_pair(FakeUR(admittance=0.0))  # no motion: the episode runs to max_steps
    config = make_config(max_steps=25)
    robot = URRobot(config, control, receive, spec=spec, image_size=32)
    device = script()
    gate = SpaceMouseGate(SpaceMouseController(SpaceMouseConfig(), module=device),
                          SpaceMouseGateConfig(control_hz=config.control_hz))
    buffer = EpisodeBuffer()
    result = run_episode(robot, BlindController(), np.zeros(4), on_step=buffer.after_step, max_steps=25,
                         config=config.loop_config(spec), on_record=buffer.add, gate=gate)
    actors = [r.actor for r in buffer.records]
    assert actors == ["policy"] * 5 + ["operator"] * (4 + 9) + ["policy"] * 7
    assert result.interventions == [{"step": 5, "reason": "spacemouse", "handback": 18}]
    assert result.operator_steps == 13 and result.stop_reason is None
    sent = np.stack([r.target for r in buffer.records])
    np.testing.assert_allclose(sent[5:9, 0], (0.5 - 0.05) / 0.95, rtol=1e-6)  # the puck's x, teleop mapping
    np.testing.assert_allclose(sent[9:18], 0.0)  # at rest: the operator holds still
    np.testing.assert_allclose(sent[:5, 2], 0.6)  # the policy (blind push) before and after
    np.testing.assert_allclose(sent[18:, 2], 0.6)
    assert ur.names().count("stopScript") == 1  # stopped as always


def test_the_same_safety_limits_hold_while_the_operator_drives(spec, make_config):
    control, receive, ur = fake_rtde_pair(FakeUR(force=lambda u: [0, 0, 80.0 if len(u.of("forceMode")) > 5 else 0,
                                                                   0, 0, 0]))
    config = make_config(max_steps=40)
    robot = URRobot(config, control, receive, spec=spec, image_size=32)
    gate = SpaceMouseGate(SpaceMouseController(module=FakeSpaceMouse([PUSH])))
    result = run_episode(robot, BlindController(), np.zeros(4), max_steps=40, config=config.loop_config(spec),
                         gate=gate)
    assert result.stop_reason == "damage_limit" and result.operator_steps >= 1


def test_robot_improve_stores_confirmed_corrections(tmp_path, spec, monkeypatch):
    from connector_bc.demos.planner import PlannerConfig
    from connector_bc.robot.record import make_store

    ur = FakeUR(admittance=0.0)
    monkeypatch.setattr(commands, "connect_robot", lambda config, spec, camera, image_size: URRobot(
        config, *fake_rtde_pair(ur)[:2], spec=spec, camera=camera, image_size=image_size))
    device = FakeSpaceMouse([REST] * 3 + [PUSH] * 3 + [REST])
    monkeypatch.setattr(commands, "make_teleop", lambda: SpaceMouseController(module=device))
    answers = iter(["y"])  # asked only after a rollout with a take-over
    monkeypatch.setattr(commands, "ask_operator", lambda prompt: next(answers))
    data = tmp_path / "demos.zarr"
    make_store(data, spec, "car_door", 224, PlannerConfig(grid=(1, 1, 1), n_val=1, n_test=1), {"teleop": "spacemouse"})
    out = tmp_path / "out"
    code = main(["robot", "improve", "--policy", "blind", "--data", str(data), "--episodes", "2", "--no-camera",
                 "--out", str(out), "--max-steps", "20", *ROBOT_FLAGS])
    assert code == 0
    result = json.loads((out / "result.json").read_text())
    # the second rollout: the puck stays at rest, the policy drives alone, nothing is stored
    assert [e["stored"] for e in result["episodes"]] == ["episode", None]
    assert [e["operator_steps"] for e in result["episodes"]] == [3 + 9, 0]
    store = DemoStore.open(data)
    table = store.episodes_table()
    assert list(table["source"]) == ["intervention"] and list(table["pose_index"]) == [-1]
    assert store.episode_actors(0).tolist() == ["policy"] * 3 + ["operator"] * 12 + ["policy"] * 5
    assert validate_store(data, deep=True).ok
