"""Parameter counts reproduce the paper's Tables I-III, through `connector-bc model-info --json`."""

from __future__ import annotations

import json

import pytest

from connector_bc.policy.commands import model_info
from connector_bc.policy.heads import ACTION_HEADS
from connector_bc.policy.model import PolicyNetwork, build_meta_network, count_parameters
from connector_bc.policy.presets import get_preset
from connector_bc.policy.sensor import SENSOR_BACKBONES, SensorConfig
from connector_bc.policy.vision import TORCHVISION_BACKBONES

# Table I: k = 5, h = 1, 224 px, FF sensor + FF head; n_theta in millions as printed.
TABLE_I = {
    "regnet_x_3_2gf": "14.6", "densenet201": "18.7", "densenet121": "7.3", "efficientnet_v2_s": "20.6",
    "regnet_y_8gf": "38.0", "r3d_18": "33.4", "densenet169": "13.0", "efficientnet_v2_m": "53.3",
    "mc3_18": "11.7", "regnet_x_1_6gf": "8.6", "resnet50": "24.1", "r2plus1d_18": "31.5",
    "regnet_x_8gf": "38.2", "regnet_x_16gf": "52.8", "regnet_y_3_2gf": "18.4", "resnet34": "21.5",
    "resnet18": "11.4", "regnet_y_1_6gf": "10.6", "regnet_y_32gf": "142", "regnet_x_32gf": "106",
    "regnet_y_16gf": "81.4", "vit_b_32": "89.3", "swin_t": "27.8", "convnext_tiny": "28.1", "swin3d_t": "28.1",
}  # fmt: skip
# Table II: k = h = 10, regnet_x_3_2gf, FF head; exact.
TABLE_II = {"feedforward": 14_637_468, "lstm": 14_955_100, "cnn1d": 14_672_604, "rocket": 14_752_476}
# Table III: k = h = 10, regnet_x_3_2gf, FF sensor; (paper value, relative tolerance).
TABLE_III = {
    "feedforward": (14_637_468, 0.0),
    "transformer_encoder": (14_830_950, 0.02),
    "transformer_full": (14_748_966, 0.02),
}


def _model_info_json(capsys, *argv: str) -> dict:
    assert model_info([*argv, "--json", "--no-flops"], prog="model-info") == 0
    return json.loads(capsys.readouterr().out)


def test_tables_cover_the_registries():
    assert set(TABLE_I) == set(TORCHVISION_BACKBONES)
    assert set(TABLE_II) == set(SENSOR_BACKBONES)
    assert set(TABLE_III) == set(ACTION_HEADS)


@pytest.mark.parametrize("name", sorted(TABLE_I))
def test_table_i_vision_backbones(name, capsys):
    info = _model_info_json(capsys, "--preset", "paper", "--vision", name, "--history", "5", "--horizon", "1", "--image-size", "224")
    printed = TABLE_I[name]
    decimals = len(printed.partition(".")[2])
    assert round(info["parameters"] / 1e6, decimals) == float(printed), info["parameters"]
    assert info["features"]["sensor"] == 64 and info["features"]["action"] == 6


@pytest.mark.parametrize("sensor", sorted(TABLE_II))
def test_table_ii_sensor_backbones_exact(sensor, capsys):
    info = _model_info_json(capsys, "--preset", "paper", "--sensor", sensor)
    assert info["parameters"] == TABLE_II[sensor]
    assert info["features"]["vision"] == 1008


@pytest.mark.parametrize("head", sorted(TABLE_III))
def test_table_iii_action_heads(head, capsys):
    expected, rel = TABLE_III[head]
    info = _model_info_json(capsys, "--preset", "paper", "--head", head)
    assert abs(info["parameters"] - expected) <= rel * expected, (info["parameters"], expected)


def test_meta_count_equals_real_count():
    cfg = get_preset("paper", history=3, horizon=2, image_size=64)
    assert count_parameters(build_meta_network(cfg)) == count_parameters(PolicyNetwork(cfg))


def test_rocket_kernels_are_buffers_not_parameters():
    net = build_meta_network(get_preset("tiny", sensor=SensorConfig("rocket")))
    names = {n for n, _ in net.sensor.named_parameters()}
    assert names == {"proj.weight", "proj.bias"}
    assert "transform.weights" in dict(net.sensor.named_buffers())
