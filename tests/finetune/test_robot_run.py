"""`robot run` loads a run's residual and runs BC + residual through the hardware loop (fake RTDE)."""

from __future__ import annotations

import json

from connector_bc.cli import main
from connector_bc import robot_commands as commands
from connector_bc.robot.fakes import FakeUR, fake_rtde_pair
from connector_bc.robot.ur import URRobot

ROBOT = ["--robot-ip", "192.0.2.1", "--socket-tcp-pose", "0.45", "-0.1", "0.2", "3.14159", "0", "0",
         "--payload-mass", "0.4", "--payload-cog", "0", "0", "0.05", "--settle-time", "0",
         "--deadline", "5", "--max-steps", "3", "--warmup-steps", "0", "--no-camera", "--trials", "1"]


def test_robot_run_uses_the_runs_residual_unless_told_not_to(tiny_run, tmp_path, monkeypatch, capsys):
    import shutil

    import torch

    from connector_bc.policy.residual import ResidualConfig, ResidualPolicy, bc_weights_sha256
    from connector_bc.policy.runtime import load_policy

    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    torch.manual_seed(0)
    config = ResidualConfig(feature_dim=load_policy(run).network.feature_dim, hidden=(8,))
    ResidualPolicy(config, meta={"base": {"weights_sha256": bc_weights_sha256(run)[1]}}).save(run / "residual")

    def connect(config, spec, camera, image_size):
        control, receive, _ = fake_rtde_pair(FakeUR(admittance=0.01))
        return URRobot(config, control, receive, spec=spec, camera=camera, image_size=image_size)

    monkeypatch.setattr(commands, "connect_robot", connect)
    for flags, residual in (([], str(run / "residual")), (["--residual", "none"], None)):
        out = tmp_path / f"out{len(flags)}"
        assert main(["robot", "run", "--policy", str(run), "--out", str(out), *ROBOT, *flags]) == 0, \
            capsys.readouterr().err
        assert json.loads((out / "result.json").read_text())["residual"] == residual
    assert main(["robot", "run", "--policy", str(run), "--out", str(tmp_path / "onnx"), "--runtime", "onnx",
                 *ROBOT]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "runs in torch only" in err, err
