"""ONNX export agrees with torch; the CLI commands."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from connector_bc.policy.commands import export_onnx as export_onnx_command
from connector_bc.policy.commands import model_info
from connector_bc.policy.export import INPUT_NAMES, export_onnx, onnx_session
from connector_bc.policy.heads import HeadConfig
from connector_bc.policy.presets import get_preset
from connector_bc.policy.runtime import BCPolicy
from connector_bc.policy.sensor import SensorConfig


@pytest.mark.parametrize(("sensor", "head"), [("feedforward", "feedforward"), ("rocket", "transformer_full")])
def test_onnx_matches_torch(tmp_path, sensor, head):
    torch.manual_seed(0)
    net = BCPolicy(get_preset("tiny", sensor=SensorConfig(sensor), head=HeadConfig(head))).network.eval()
    path = export_onnx(net, tmp_path / "policy.onnx")
    session = onnx_session(path, threads=1)
    assert [i.name for i in session.get_inputs()] == list(INPUT_NAMES)
    assert session.get_inputs()[0].shape == [1, 2, 32, 32] and session.get_outputs()[0].shape == [1, 2, 6]
    g = torch.Generator().manual_seed(1)
    images, wrench = torch.randn(1, 2, 32, 32, generator=g), torch.randn(1, 2, 6, generator=g)
    with torch.no_grad():
        ref = net(images, wrench).numpy()
    out = session.run(None, {"images": images.numpy(), "wrench": wrench.numpy()})[0]
    np.testing.assert_allclose(out, ref, atol=1e-4, rtol=0)
    assert net.training is False and np.abs(ref).max() > 0


def test_export_onnx_command_on_a_run_directory(tmp_path, capsys):
    BCPolicy(get_preset("tiny")).save(tmp_path / "run" / "best")
    out = tmp_path / "exported.onnx"
    assert export_onnx_command([str(tmp_path / "run"), "--out", str(out)], prog="export-onnx") == 0
    assert out.is_file() and "max abs difference" in capsys.readouterr().out
    assert export_onnx_command([str(tmp_path / "nothing")], prog="export-onnx") == 2


def test_model_info_text_and_json(capsys):
    assert model_info(["--preset", "tiny"], prog="model-info") == 0
    text = capsys.readouterr().out
    assert "parameters:" in text and "FLOPs per step" in text
    assert model_info(["--preset", "tiny", "--json"], prog="model-info") == 0
    info = json.loads(capsys.readouterr().out)
    net = BCPolicy(get_preset("tiny")).network
    assert info["parameters"] == sum(p.numel() for p in net.parameters())
    assert info["features"] == net.feature_sizes() and info["flops_per_step"] > 0
    assert model_info(["--sensor", "gru"], prog="model-info") == 2
    assert "known: feedforward, lstm, cnn1d, rocket" in capsys.readouterr().err
