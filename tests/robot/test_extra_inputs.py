"""Issue 36: the policy inputs beside the paper's wrench and image on the robot path.

- ``motion`` (the TCP's displacement since the episode's first step) must be one quantity in the
  twin and on the UR, or a policy trained in the twin reads something else on the robot;
- ``oracle`` (the true plug pose in the socket frame) exists only in the twin: ``robot run``
  refuses a policy that reads it, before it connects."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from connector_bc.cli import main
from connector_bc.data.inputs import from_info, motion_channels
from connector_bc import robot_commands as commands
from connector_bc.robot.fakes import FakeUR, fake_rtde_pair
from connector_bc.robot.ur import URRobot
from connector_bc.sim.env import ConnectorInsertionEnv
from connector_bc.sim.robot import SimRobot

ROBOT_FLAGS = ["--robot-ip", "192.0.2.1", "--socket-tcp-pose", "0.45", "-0.1", "0.2", "3.14159", "0", "0",
               "--payload-mass", "0.4", "--payload-cog", "0", "0", "0.05", "--settle-time", "0"]

# two start poses (dx, dy, dz, dyaw) relative to the socket: m, m, m, rad
FIRST = np.array([0.0010, -0.0015, 0.004, 0.02])
SECOND = np.array([-0.0020, 0.0005, 0.006, -0.03])


def _motion_between_resets(robot) -> np.ndarray:
    """The motion channels a policy would read at the second reset, taking the first as origin."""
    _, first = robot.reset(FIRST)
    _, second = robot.reset(SECOND)
    origin = from_info(("wrench", "image", "motion"), first, "first")["tcp_pose"]
    now = from_info(("wrench", "image", "motion"), second, "second")["tcp_pose"]
    return motion_channels(now, origin)


def test_own_motion_is_the_same_quantity_in_the_twin_and_on_the_ur(spec, make_config):
    expected = motion_channels(SECOND, FIRST)  # mm and deg: 3 mm, -2 mm, +2 mm, -2.9°
    env = ConnectorInsertionEnv(spec, "car_door", image_size=16)  # ideal: the socket sits at its nominal pose
    try:
        twin = _motion_between_resets(SimRobot(env, seed=0))
    finally:
        env.close()
    control, receive, _ = fake_rtde_pair(FakeUR())
    ur = URRobot(make_config(), control, receive, spec=spec, camera=None, image_size=16)
    try:
        robot = _motion_between_resets(ur)
    finally:
        ur.stop()
    # the twin's reset settles the plug under gravity and contact-free dynamics: 0.1 mm / 0.1°
    np.testing.assert_allclose(twin, expected, atol=0.1)
    np.testing.assert_allclose(robot, expected, atol=1e-6)
    np.testing.assert_allclose(twin, robot, atol=0.1)


@pytest.fixture
def tiny_run(tmp_path):
    """A saved tiny BCPolicy that reads the given inputs, in a run folder ``--policy`` accepts."""
    import torch

    from connector_bc.policy.presets import get_preset
    from connector_bc.policy.runtime import BCPolicy
    from connector_bc.training.trainer import DATASET_FILE

    def make(inputs: tuple[str, ...]):
        run = tmp_path / "-".join(inputs)
        torch.manual_seed(0)
        BCPolicy(dataclasses.replace(get_preset("tiny"), inputs=inputs)).save(run / "best")
        (run / DATASET_FILE).write_text("{}")
        return run

    return make


def test_robot_run_refuses_an_oracle_policy_before_it_connects(tmp_path, tiny_run, capsys, monkeypatch):
    connected = []
    monkeypatch.setattr(commands, "connect_robot", lambda *a, **k: connected.append(a))
    run = tiny_run(("wrench", "image", "oracle"))
    code = main(["robot", "run", "--policy", str(run), "--trials", "1", "--no-camera", "--out",
                 str(tmp_path / "out"), *ROBOT_FLAGS])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and not connected
    assert len(err) == 1 and "oracle input" in err[0] and str(run) in err[0]


def test_robot_run_refuses_the_onnx_runtime_for_extra_inputs(tmp_path, tiny_run, capsys, monkeypatch):
    connected = []
    monkeypatch.setattr(commands, "connect_robot", lambda *a, **k: connected.append(a))
    run = tiny_run(("wrench", "image", "motion"))
    code = main(["robot", "run", "--policy", str(run), "--runtime", "onnx", "--trials", "1", "--no-camera",
                 "--out", str(tmp_path / "out"), *ROBOT_FLAGS])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and not connected
    assert len(err) == 1 and "--runtime torch" in err[0]


def test_robot_run_drives_a_motion_policy_through_the_ur(tmp_path, tiny_run, capsys, monkeypatch):
    """The motion policy runs on the UR (fake RTDE): the loop feeds it info['tcp_pose']."""
    made = []

    def connect(config, spec, camera, image_size):
        control, receive, _ = fake_rtde_pair(FakeUR(admittance=0.01))
        made.append(URRobot(config, control, receive, spec=spec, camera=camera, image_size=image_size))
        return made[-1]

    monkeypatch.setattr(commands, "connect_robot", connect)
    run = tiny_run(("wrench", "image", "motion"))
    code = main(["robot", "run", "--policy", str(run), "--trials", "1", "--no-camera", "--out",
                 str(tmp_path / "out"), "--max-steps", "3", *ROBOT_FLAGS])
    assert code == 0, capsys.readouterr().err
