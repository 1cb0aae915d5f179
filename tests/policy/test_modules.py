"""Registries, configs and shapes of the vision backbones, sensor backbones and action heads."""

from __future__ import annotations

import dataclasses

import pytest
import torch
from torchvision.models import get_model

from connector_bc.policy.heads import ACTION_HEADS, HeadConfig, build_action_head
from connector_bc.policy.model import PolicyNetwork
from connector_bc.policy.presets import get_preset
from connector_bc.policy.sensor import SENSOR_BACKBONES, SensorConfig, build_sensor_backbone
from connector_bc.policy.vision import (
    READOUTS,
    PretrainedWeightsNotFoundError,
    SpatialSoftmax,
    VisionConfig,
    adapt_stem,
    build_vision_backbone,
    cached_weights_path,
    resolve_weights,
)


@pytest.mark.parametrize(
    ("make", "known"),
    [
        (lambda: VisionConfig("resnet9"), "regnet_x_3_2gf"),
        (lambda: SensorConfig("gru"), "rocket"),
        (lambda: HeadConfig("mlp"), "transformer_full"),
        (lambda: VisionConfig(readout="max"), "spatial_softmax"),
        (lambda: get_preset("gpu"), "paper"),
    ],
)
def test_unknown_names_list_the_known_ones(make, known):
    with pytest.raises(ValueError, match=known):
        make()


def test_config_validation():
    with pytest.raises(ValueError, match="history"):
        get_preset("tiny", history=0)
    with pytest.raises(ValueError, match="pretrained"):
        VisionConfig("small_cnn", pretrained="DEFAULT")
    with pytest.raises(ValueError, match="divisible"):
        HeadConfig(encoder_width=130)
    with pytest.raises(ValueError, match="divisible by 32"):
        build_vision_backbone(VisionConfig("vit_b_32"), 2, 100)


@pytest.mark.parametrize("sensor", list(SENSOR_BACKBONES))
@pytest.mark.parametrize("history", [1, 4])
def test_sensor_shapes(sensor, history):
    net = build_sensor_backbone(SensorConfig(sensor), history)
    assert net(torch.randn(3, history, 6)).shape == (3, net.out_features)


@pytest.mark.parametrize("head", list(ACTION_HEADS))
def test_head_shapes_and_gradients(head):
    net = build_action_head(HeadConfig(head), in_features=20, horizon=4)
    x = torch.randn(3, 20, requires_grad=True)
    out = net(x)
    assert out.shape == (3, 4, 6)
    out.sum().backward()
    assert x.grad is not None and x.grad.abs().sum() > 0


@pytest.mark.parametrize("readout", READOUTS)
def test_small_cnn_readouts(readout):
    vis = build_vision_backbone(VisionConfig("small_cnn", channels=(8, 16), readout=readout), 3, 32)
    out = vis(torch.randn(2, 3, 32, 32))
    assert out.shape == (2, vis.out_features)
    assert vis.out_features == {"spatial_softmax": 32, "flatten": 16 * 8 * 8, "gap": 16}[readout]


def test_small_cnn_strides_keep_a_finer_map():
    vis = build_vision_backbone(VisionConfig("small_cnn", channels=(8, 16), strides=(2, 1), readout="flatten"), 3, 32)
    assert vis(torch.randn(2, 3, 32, 32)).shape == (2, 16 * 16 * 16)  # 32 -> 16 -> 16, not 8
    assert VisionConfig("small_cnn", channels=(8, 16)).strides is None  # every conv stride 2, as before
    for bad in ((2,), (2, 3)):
        with pytest.raises(ValueError, match="strides must give 1 or 2 for each of the 2 convs"):
            VisionConfig("small_cnn", channels=(8, 16), strides=bad)


def test_spatial_softmax_finds_a_hot_pixel():
    ss = SpatialSoftmax(5, 5)
    feat = torch.zeros(1, 1, 5, 5)
    feat[0, 0, 4, 0] = 100.0  # bottom-left: x = -1, y = +1
    torch.testing.assert_close(ss(feat), torch.tensor([[-1.0, 1.0]]), atol=1e-4, rtol=0)


@pytest.mark.parametrize("name", ["resnet18", "r3d_18"])
def test_torchvision_backbone_forward(name):
    vis = build_vision_backbone(VisionConfig(name), 4, 32)
    out = vis(torch.randn(2, 4, 32, 32))
    assert out.shape == (2, 512)
    stem = vis.net.get_submodule("stem.0" if name == "r3d_18" else "conv1")
    assert stem.in_channels == (1 if name == "r3d_18" else 4)


def test_stem_initialised_from_rgb_mean():
    model = get_model("resnet18")
    rgb = model.conv1.weight.detach().clone()  # (64, 3, 7, 7): stands in for pretrained filters
    new = adapt_stem(model, "conv1", 5, from_rgb_mean=True)
    assert model.conv1 is new and new.weight.shape == (64, 5, 7, 7)
    for c in range(5):
        torch.testing.assert_close(new.weight[:, c], rgb.mean(dim=1))
    fresh = adapt_stem(get_model("resnet18"), "conv1", 5, from_rgb_mean=False)
    assert not torch.allclose(fresh.weight[:, 0], fresh.weight[:, 1])


def test_pretrained_stem_path_uses_rgb_mean(monkeypatch, tmp_path):
    """The pretrained path end to end, with torchvision's loader replaced by a fake state dict."""
    import torchvision.models

    fake = get_model("resnet18")
    monkeypatch.setenv("TORCH_HOME", str(tmp_path))
    weights = resolve_weights("resnet18", "DEFAULT")
    path = cached_weights_path(weights)
    path.parent.mkdir(parents=True)
    path.write_bytes(b"stand-in")  # only its presence is checked before torchvision loads it
    real_get_model = torchvision.models.get_model

    def get_model_with_fake_weights(name, weights=None, **kwargs):
        model = real_get_model(name, **kwargs)
        if weights is not None:
            model.load_state_dict(fake.state_dict())
        return model

    monkeypatch.setattr(torchvision.models, "get_model", get_model_with_fake_weights)
    vis = build_vision_backbone(VisionConfig("resnet18", pretrained="DEFAULT"), 10, 32)
    expected = fake.conv1.weight.mean(dim=1)
    torch.testing.assert_close(vis.net.conv1.weight[:, 9], expected)
    torch.testing.assert_close(vis.net.layer1[0].conv1.weight, fake.layer1[0].conv1.weight)


def test_missing_pretrained_weights_explain_torch_home(monkeypatch, tmp_path):
    monkeypatch.setenv("TORCH_HOME", str(tmp_path))
    with pytest.raises(PretrainedWeightsNotFoundError, match="TORCH_HOME") as err:
        build_vision_backbone(VisionConfig("resnet18", pretrained="IMAGENET1K_V1"), 5, 64)
    assert str(tmp_path / "hub" / "checkpoints") in str(err.value)
    with pytest.raises(ValueError, match="IMAGENET1K_V1"):
        resolve_weights("resnet18", "IMAGENET9K")


@pytest.mark.parametrize("sensor", list(SENSOR_BACKBONES))
@pytest.mark.parametrize("head", list(ACTION_HEADS))
def test_policy_network_shapes(sensor, head):
    cfg = get_preset("tiny", sensor=SensorConfig(sensor), head=HeadConfig(head))
    net = PolicyNetwork(cfg)
    images, wrench = torch.randn(2, 2, 32, 32), torch.randn(2, 2, 6)
    assert net(images, wrench).shape == (2, cfg.horizon, 6)
    assert net.feature_sizes()["feature"] == net.vision.out_features + net.sensor.out_features


def test_presets():
    cpu, paper, tiny = get_preset("cpu"), get_preset("paper"), get_preset("tiny")
    assert get_preset() == cpu == dataclasses.replace(cpu)
    assert (cpu.vision.name, cpu.vision.readout, cpu.image_size, cpu.history, cpu.horizon) == ("small_cnn", "spatial_softmax", 96, 10, 10)
    assert (paper.vision.name, paper.image_size, paper.history, paper.horizon) == ("regnet_x_3_2gf", 224, 10, 10)
    assert (paper.lr, paper.batch_size, paper.epochs) == (1e-3, 8, 10)
    assert (paper.sensor.name, paper.head.name) == ("feedforward", "feedforward")
    assert (tiny.image_size, tiny.history, tiny.horizon) == (32, 2, 2)
    changed = get_preset("paper", horizon=1)
    assert changed.horizon == 1 and get_preset("paper").horizon == 10  # presets are not mutated


def test_every_preset_field_is_overridable_from_the_cli():
    import tyro

    cfg = tyro.cli(
        type(get_preset("paper")),
        default=get_preset("paper"),
        args=["--vision.name", "small_cnn", "--vision.channels", "16", "16", "--vision.readout", "flatten",
              "--head.name", "transformer_full", "--sensor.rocket-seed", "3", "--history", "4", "--lr", "3e-4"],
    )  # fmt: skip
    assert cfg.vision.channels == (16, 16) and cfg.vision.readout == "flatten"
    assert (cfg.head.name, cfg.sensor.rocket_seed, cfg.history, cfg.lr) == ("transformer_full", 3, 4, 3e-4)
    assert cfg.image_size == 224  # untouched fields keep the preset's value
    assert PolicyNetwork(dataclasses.replace(cfg, image_size=32)).vision.out_features == 16 * 8 * 8


@pytest.mark.parametrize("name, features", [("mobilenet_v3_small", 1024), ("shufflenet_v2_x0_5", 1024),
                                            ("squeezenet1_1", 512), ("mnasnet0_5", 1280), ("regnet_x_400mf", 400)])
def test_table1_subset_backbones_take_k_frames_at_64_px(name, features):
    from connector_bc.policy.vision import TORCHVISION_BACKBONES, vision_spec

    vis = build_vision_backbone(VisionConfig(name), 5, 64)
    assert vis(torch.randn(2, 5, 64, 64)).shape == (2, features) and vis.out_features == features
    assert vis.net.get_submodule(vision_spec(name).stem).in_channels == 5
    assert name not in TORCHVISION_BACKBONES  # the paper's 25 stay the paper's
