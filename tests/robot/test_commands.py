"""`connector-bc robot run | record` end to end on the fake RTDE pair (no robot, no network)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from connector_bc.cli import main
from connector_bc.data.store import DemoStore
from connector_bc.data.validate import validate_store
from connector_bc import robot_commands as commands
from connector_bc.robot.fakes import FakeUR, fake_rtde_pair
from connector_bc.robot.ur import URRobot

ROBOT_FLAGS = ["--robot-ip", "192.0.2.1", "--socket-tcp-pose", "0.45", "-0.1", "0.2", "3.14159", "0", "0",
               "--payload-mass", "0.4", "--payload-cog", "0", "0", "0.05", "--settle-time", "0"]


@pytest.fixture
def fake_ur(monkeypatch):
    ur = FakeUR(admittance=0.01)  # a push along tool z inserts
    made = []

    def connect(config, spec, camera, image_size):
        control, receive, _ = fake_rtde_pair(ur)
        made.append(URRobot(config, control, receive, spec=spec, camera=camera, image_size=image_size))
        return made[-1]

    monkeypatch.setattr(commands, "connect_robot", connect)
    return ur, made


def test_robot_run_logs_every_step(tmp_path, fake_ur):
    ur, made = fake_ur
    out = tmp_path / "run"
    code = main(["robot", "run", "--policy", "blind", "--trials", "2", "--seed", "2", "--no-camera", "--out", str(out),
                 *ROBOT_FLAGS])
    assert code == 0
    result = json.loads((out / "result.json").read_text())
    assert result["trials"] == 2 and result["successes"] == 2 and result["device"] == "ur"
    store = DemoStore.open(out / "runlog.zarr")
    assert store.n_episodes == 2 and store.attrs["kind"] == "run_log"
    assert store.n_steps == sum(e["steps"] for e in result["episodes"])
    ep = store.episode(0)
    np.testing.assert_allclose(ep["action"][:, 2], 0.6)  # the target sent
    assert ep["image"].shape[1:] == (224, 224)
    import zarr

    root = zarr.open_group(out / "runlog.zarr", mode="r")
    n = store.n_steps
    assert root["log/latency"].shape == (n,) and root["log/missed"].shape == (n,)
    np.testing.assert_allclose(root["log/target_wrench"][:3, 2], 6.0)  # N
    assert list(root["meta/runs/policy"][:]) == ["blind", "blind"]
    assert made[0]._script_stopped and ur.names()[-3:] == ["stopScript", "disconnect", "receive.disconnect"]


def test_robot_run_ends_on_a_safety_stop(tmp_path, fake_ur):
    ur, _ = fake_ur
    ur.force = [0.0, 0.0, 80.0, 0.0, 0.0, 0.0]
    out = tmp_path / "run"
    code = main(["robot", "run", "--policy", "blind", "--trials", "3", "--no-camera", "--out", str(out), *ROBOT_FLAGS])
    assert code == 3
    result = json.loads((out / "result.json").read_text())
    assert result["trials"] == 1 and result["stops"] == {"damage_limit": 1}
    assert ur.names().count("stopScript") == 1


def test_robot_group_usage(capsys):
    assert main(["robot"]) == 0 and "run" in capsys.readouterr().out
    assert main(["robot", "fly"]) == 2


@pytest.mark.parametrize("command", ["run", "record", "improve", "check"])
def test_every_robot_command_prints_its_help(command, capsys):
    """record's own --max-steps once clashed with the arm's, and its --help crashed in tyro."""
    with pytest.raises(SystemExit) as done:
        main(["robot", command, "--help"])
    assert done.value.code == 0 and "--robot-ip" in capsys.readouterr().out


class Operator:
    def __init__(self, answers):
        self.answers = list(answers)
        self.prompts = []

    def __call__(self, prompt):
        self.prompts.append(prompt)
        return self.answers.pop(0)


def test_record_session_writes_demos_in_the_twin_format(tmp_path, spec, make_config):
    from connector_bc.demos.planner import PlannerConfig
    from connector_bc.robot.record import make_store, record_session
    from connector_bc.sim.scripted import BlindController

    control, receive, ur = fake_rtde_pair(FakeUR(admittance=0.01))
    config = make_config()
    robot = URRobot(config, control, receive, spec=spec, image_size=32)
    store = make_store(tmp_path / "demos.zarr", spec, "car_door", 32, PlannerConfig(grid=(1, 1, 1), n_val=1, n_test=0),
                       {"teleop": "spacemouse"})
    operator = Operator(["n", "y", "d", "y"])
    result = record_session(store, robot, BlindController(), connector=spec.name, setup="car_door",
                            source="spacemouse", loop=config.loop_config(spec), max_steps=40, ask=operator,
                            on_message=lambda m: None)
    assert (result.recorded, result.failed, result.discarded) == (2, 1, 1)
    assert store.n_episodes == 2 and len(store.failed_table()["attempt"]) == 1
    assert list(store.episodes_table()["split"]) == ["train", "val"]
    report = validate_store(tmp_path / "demos.zarr")
    assert report.ok, report.problems
    ep = store.episode(0)
    assert np.all(ep["action"][:, 2] == np.float32(0.6)) and np.isfinite(ep["privileged_pose"]).all()
    assert "looks inserted" in operator.prompts[0]


def test_robot_check_prints_the_tool_frame_wrench(monkeypatch, capsys):
    import rtde_receive  # pinned: must import
    ur = FakeUR(tcp_pose=[0.45, -0.1, 0.205, 3.14159265, 0, 0], force=[0, 0, 4.0, 0, 0, 0])
    from connector_bc.robot.fakes import FakeRTDEReceive

    monkeypatch.setattr(rtde_receive, "RTDEReceiveInterface", lambda ip: FakeRTDEReceive(ip, ur=ur))
    code = main(["robot", "check", "--robot-ip", "192.0.2.1", "--seconds", "0.1",
                 "--socket-tcp-pose", "0.45", "-0.1", "0.2", "3.14159265", "0", "0"])
    out = capsys.readouterr().out
    assert code == 0 and "-4.0" in out and "+5.0 mm" in out  # tool pointing down: base +z reads Fz < 0


def test_robot_run_with_the_onnx_runtime_and_a_warm_up_warning(tmp_path, fake_ur, capsys, monkeypatch):
    """Issue 19 #10: `robot run --runtime onnx` runs the exported network through the same loop, and
    a slow warm-up (p99 above half the deadline) warns before the robot moves."""
    import torch

    from connector_bc.policy.presets import get_preset
    from connector_bc.policy.runtime import BCPolicy
    from connector_bc.training.trainer import DATASET_FILE

    run = tmp_path / "policy"
    torch.manual_seed(0)
    BCPolicy(get_preset("tiny")).save(run / "best")
    (run / DATASET_FILE).write_text("{}")  # marks a run folder for --policy
    monkeypatch.setattr(commands, "warn_if_slow", _slow_warning(commands.warn_if_slow))
    out = tmp_path / "out"
    code = main(["robot", "run", "--policy", str(run), "--runtime", "onnx", "--trials", "1", "--no-camera",
                 "--out", str(out), "--max-steps", "3", *ROBOT_FLAGS])
    assert code == 0, capsys.readouterr().err
    assert (run / "best" / "model.onnx").is_file()
    assert json.loads((out / "result.json").read_text())["trials"] == 1
    assert "warning: policy inference p99" in capsys.readouterr().err


def _slow_warning(real):
    """The real check with a 0.01 ms deadline, so any real inference is 'slow'."""
    return lambda controller, image_size, deadline, steps: real(controller, image_size, 1e-5, steps)
