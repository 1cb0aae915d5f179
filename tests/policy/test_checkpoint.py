"""Checkpoints: save -> load round trip, and refusal of corrupted or mismatched ones."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest
import torch

from connector_bc.policy.checkpoint import CheckpointError, resolve_checkpoint
from connector_bc.policy.heads import ACTION_HEADS, HeadConfig
from connector_bc.policy.presets import get_preset
from connector_bc.policy.runtime import BCPolicy, NormStats, load_policy
from connector_bc.policy.sensor import SENSOR_BACKBONES, SensorConfig

STATS = NormStats(wrench_mean=(0.1, 0, -2, 0, 0, 1e-4), wrench_std=(1, 1, 3, 1e-3, 2e-3, 1e-3), image_mean=90.5, image_std=40.25)


def _rollout(policy: BCPolicy, steps: int = 4) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    policy.reset()
    out = []
    for _ in range(steps):
        obs = {"image": rng.integers(0, 256, (32, 32), dtype=np.uint8), "wrench": rng.normal(size=6).astype(np.float32) * 1e-3}
        out.append(policy.select_action(obs))
    return out


def _saved(tmp_path, **overrides) -> tuple[BCPolicy, object]:
    torch.manual_seed(0)
    policy = BCPolicy(get_preset("tiny", **overrides), STATS)
    return policy, policy.save(tmp_path / "ckpt")


def test_checkpoint_from_before_strides_loads(tmp_path):
    policy, path = _saved(tmp_path)
    doc_path = path / "config.json"
    doc = json.loads(doc_path.read_text())
    del doc["config"]["vision"]["strides"]  # written before VisionConfig.strides existed
    doc_path.write_text(json.dumps(doc))
    loaded = BCPolicy.load(path)
    assert loaded.config.vision.strides is None and loaded.config == policy.config


@pytest.mark.parametrize(
    ("sensor", "head"),
    [(s, "feedforward") for s in SENSOR_BACKBONES] + [("feedforward", h) for h in ACTION_HEADS if h != "feedforward"],
)
def test_round_trip_gives_identical_actions(tmp_path, sensor, head, monkeypatch):
    policy, path = _saved(tmp_path, sensor=SensorConfig(sensor, rocket_seed=7), head=HeadConfig(head))
    expected = _rollout(policy)
    monkeypatch.setattr(torch, "load", lambda *a, **k: pytest.fail("torch.load used"))
    monkeypatch.setattr(pickle, "loads", lambda *a, **k: pytest.fail("unpickling used"))
    loaded = BCPolicy.load(path)
    assert loaded.config == policy.config and loaded.stats == STATS
    for a, b in zip(expected, _rollout(loaded)):
        assert np.array_equal(a, b)


def test_rocket_buffers_live_in_the_checkpoint(tmp_path):
    from safetensors.torch import load_file

    policy, path = _saved(tmp_path, sensor=SensorConfig("rocket", rocket_seed=7))
    tensors = load_file(str(path / "model.safetensors"))
    assert torch.equal(tensors["sensor.transform.weights"], policy.network.sensor.transform.weights)
    assert {"sensor.transform.dilations", "sensor.transform.paddings", "sensor.transform.biases"} <= set(tensors)
    doc = json.loads((path / "config.json").read_text())
    assert doc["format_version"] == 1 and doc["normalization"]["image_std"] == 40.25


def test_corrupted_weights_are_refused(tmp_path):
    _, path = _saved(tmp_path)
    weights = path / "model.safetensors"
    data = bytearray(weights.read_bytes())
    data[-10] ^= 0xFF  # a flipped byte inside a tensor
    weights.write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match="corrupted"):
        BCPolicy.load(path)


def test_truncated_weights_are_refused_even_with_matching_hash(tmp_path):
    _, path = _saved(tmp_path)
    weights = path / "model.safetensors"
    weights.write_bytes(weights.read_bytes()[:100])
    doc = json.loads((path / "config.json").read_text())
    import hashlib

    doc["weights_sha256"] = hashlib.sha256(weights.read_bytes()).hexdigest()
    (path / "config.json").write_text(json.dumps(doc))
    with pytest.raises(CheckpointError, match="corrupted or not a safetensors file"):
        BCPolicy.load(path)


def test_corrupted_config_is_refused(tmp_path):
    _, path = _saved(tmp_path)
    (path / "config.json").write_text('{"format_version": 1, "config": {')
    with pytest.raises(CheckpointError, match="not valid JSON"):
        BCPolicy.load(path)


def _edit_config(path, edit) -> None:
    doc = json.loads((path / "config.json").read_text())
    edit(doc)
    (path / "config.json").write_text(json.dumps(doc))


def test_shape_mismatch_names_the_tensor_and_shapes(tmp_path):
    _, path = _saved(tmp_path)
    _edit_config(path, lambda d: d["config"].update(horizon=3))  # head output 12 -> 18
    with pytest.raises(CheckpointError, match=r"'head\.net\.4\.weight': expected shape \(18, 128\), found \(12, 128\)"):
        BCPolicy.load(path)


def test_missing_tensor_is_named(tmp_path):
    _, path = _saved(tmp_path)
    _edit_config(path, lambda d: d["config"]["sensor"].update(name="lstm"))
    with pytest.raises(CheckpointError, match=r"tensor 'sensor\.lstm\.weight_ih_l0'.* missing"):
        BCPolicy.load(path)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d["config"]["head"].update(width=3), r"'head\.width' is unknown"),
        (lambda d: d["config"]["vision"].pop("readout"), r"'vision\.readout' is missing"),
        (lambda d: d["config"]["vision"].update(name="alexnet"), "unknown vision backbone 'alexnet'"),
        (lambda d: d.update(format_version=99), "format_version 99"),
        (lambda d: d["normalization"].update(image_std=0), "normalization statistics are invalid"),
    ],
)
def test_mismatched_config_is_refused(tmp_path, edit, message):
    _, path = _saved(tmp_path)
    _edit_config(path, edit)
    with pytest.raises(CheckpointError, match=message):
        BCPolicy.load(path)


def test_missing_files_and_run_directories(tmp_path):
    with pytest.raises(CheckpointError, match="not found"):
        BCPolicy.load(tmp_path)
    _, path = _saved(tmp_path)
    assert resolve_checkpoint(tmp_path) == path  # the only checkpoint under a run directory
    assert resolve_checkpoint(path) == path
    policy = BCPolicy(get_preset("tiny"), STATS)
    policy.save(tmp_path / "run" / "best")
    BCPolicy(get_preset("tiny", horizon=3), STATS).save(tmp_path / "run" / "last")
    assert resolve_checkpoint(tmp_path / "run") == tmp_path / "run" / "best"
    assert np.array_equal(_rollout(load_policy(tmp_path / "run"))[-1], _rollout(policy)[-1])


@pytest.mark.parametrize("backbone", ["mnasnet0_5", "squeezenet1_1"])
def test_torchvision_backbones_load_from_safetensors(tmp_path, backbone):
    """MNASNet checks its module version on load, which a safetensors file does not carry (this
    failed the first mnasnet0_5 cell of the Table I subset after its training)."""
    from connector_bc.policy.vision import VisionConfig

    policy, path = _saved(tmp_path, vision=VisionConfig(backbone))
    loaded = BCPolicy.load(path)
    for a, b in zip(_rollout(policy), _rollout(loaded)):
        assert np.array_equal(a, b)
