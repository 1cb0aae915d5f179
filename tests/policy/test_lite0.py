"""EfficientNet-Lite0 with the ImageNet weights of its PyPI package (policy/lite0.py, issue 38)."""

from __future__ import annotations

import pytest
import torch

from connector_bc.policy.lite0 import (LITE0_VALUES, CheckpointMismatchError, adapt_lite0_stem, checkpoint_path,
                                       load_checkpoint, pretrained_lite0, timm_state_dict)
from connector_bc.policy.vision import VisionConfig, build_vision_backbone

torch.set_num_threads(1)


def test_the_package_checkpoint_loads_strictly_into_timms_lite0():
    import timm

    state = load_checkpoint()
    assert sum(v.numel() for v in state.values()) == LITE0_VALUES and len(state) == 296
    model = timm.create_model("efficientnet_lite0", pretrained=False)
    mapped = timm_state_dict(state, model)
    assert set(mapped) == set(model.state_dict())  # every tensor named, none left over
    loaded = pretrained_lite0()
    assert torch.equal(loaded.conv_stem.weight, state["_conv_stem.weight"])
    assert torch.equal(loaded.blocks[6][0].conv_pwl.weight, state["_blocks.15._project_conv.weight"])
    assert torch.equal(loaded.classifier.weight, state["_fc.weight"])


def test_a_truncated_or_foreign_checkpoint_is_one_line(tmp_path):
    truncated = tmp_path / "truncated.pth"
    truncated.write_bytes(checkpoint_path().read_bytes()[:100_000])
    with pytest.raises(CheckpointMismatchError, match=r"truncated\.pth: not a readable checkpoint") as err:
        load_checkpoint(truncated)
    assert "\n" not in str(err.value)
    foreign = tmp_path / "foreign.pth"
    torch.save({"w": torch.zeros(3)}, foreign)
    with pytest.raises(CheckpointMismatchError, match="3 values, expected the Lite0 checkpoint's 4,694,073"):
        load_checkpoint(foreign)
    state = load_checkpoint()
    state["_blocks.3._squeeze.weight"] = torch.zeros(1)  # an SE tensor Lite0 does not have
    import timm

    with pytest.raises(CheckpointMismatchError, match="unexpected module '_squeeze' in block 3"):
        timm_state_dict(state, timm.create_model("efficientnet_lite0", pretrained=False))


@pytest.mark.parametrize("frames", [1, 10])
def test_the_first_layer_takes_k_frames_reinitialised_or_from_the_rgb_mean(frames):
    rgb = pretrained_lite0().conv_stem.weight.detach()
    for stem_init in ("reinit", "rgb_mean"):
        model = pretrained_lite0()
        adapt_lite0_stem(model, frames, stem_init)
        weight = model.conv_stem.weight
        assert weight.shape == (32, frames, 3, 3)
        if stem_init == "rgb_mean":  # k equal frames see what the RGB stem saw of a grey image
            torch.testing.assert_close(weight.sum(dim=1), rgb.sum(dim=1))
        else:
            assert not torch.allclose(weight[:, 0], rgb.mean(dim=1) * 3 / frames)
    backbone = build_vision_backbone(VisionConfig(name="efficientnet_lite0", pretrained="IMAGENET"), frames, 64)
    assert backbone(torch.randn(2, frames, 64, 64)).shape == (2, 1280)


def test_lite0_names_its_one_weight():
    with pytest.raises(ValueError, match="no pretrained weights 'DEFAULT'; known: IMAGENET"):
        VisionConfig(name="efficientnet_lite0", pretrained="DEFAULT")


@pytest.mark.slow
def test_a_tiny_train_with_the_pretrained_lite0_at_64_px(tmp_path):
    from connector_bc.cli import main
    from connector_bc.data.synthetic import write_synthetic_store

    store = write_synthetic_store(tmp_path / "s.zarr", n_train=2, n_val=1, image_size=64, steps=(8, 10))
    run = tmp_path / "run"
    assert main(["train", "--data", str(store.path), "--out", str(run), "--preset", "tiny", "--vision",
                 "efficientnet_lite0", "--pretrained", "IMAGENET", "--image-size", "64", "--trials", "0",
                 "--no-progress", "--threads", "1"]) == 0
    import json

    vision = json.loads((run / "best" / "config.json").read_text())["config"]["vision"]
    assert (vision["name"], vision["pretrained"], vision["stem_init"]) == ("efficientnet_lite0", "IMAGENET", "reinit")


def test_pretrained_torchvision_weights_without_the_cache_are_one_line_and_exit_2(tmp_path, monkeypatch, capsys):
    """The paper's torchvision path reads the user's torch cache and never downloads: an empty cache
    names the folder and the file it looked for."""
    from connector_bc.cli import main
    from connector_bc.data.synthetic import write_synthetic_store

    monkeypatch.setenv("TORCH_HOME", str(tmp_path / "torch"))
    store = write_synthetic_store(tmp_path / "s.zarr", n_train=2, n_val=1, image_size=64, steps=(8, 10))
    code = main(["train", "--data", str(store.path), "--out", str(tmp_path / "run"), "--preset", "tiny", "--vision",
                 "resnet18", "--pretrained", "DEFAULT", "--image-size", "64", "--trials", "0", "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert f"{tmp_path}/torch/hub/checkpoints/resnet18-f37072fd.pth" in err[0] and "never downloaded" in err[0]


def test_frozen_lite0_trains_only_its_projection_and_the_memo_gives_the_same_features():
    from connector_bc.policy.lite0 import FROZEN_PROJECTION, LITE0_FEATURES

    backbone = build_vision_backbone(VisionConfig(name="efficientnet_lite0", pretrained="IMAGENET", frozen=True),
                                     3, 64)
    trainable = {n for n, p in backbone.named_parameters() if p.requires_grad}
    assert trainable == {"project.0.weight", "project.0.bias"} and backbone.out_features == 3 * FROZEN_PROJECTION
    backbone.train()
    assert not backbone.encoder.training  # ImageNet's batch-norm statistics stay
    frames = torch.randn(2, 3, 64, 64)
    features = backbone.frame_features(frames.flatten(0, 1)).view(2, 3, LITE0_FEATURES)
    with torch.no_grad():
        from_cache, from_frames = backbone(features), backbone(frames)  # the rollout path: through the memo
        again = backbone(frames)  # every frame from the memo now
    torch.testing.assert_close(from_cache, from_frames)
    torch.testing.assert_close(again, from_frames)
    with pytest.raises(ValueError, match="only efficientnet_lite0 can be frozen"):
        VisionConfig(name="small_cnn", frozen=True)


def test_the_frame_memo_keeps_a_frame_every_step_still_shows_however_long_ago_it_first_came():
    """A still plug shows one frame for many steps: that frame, first stored long ago, is in every
    stack since, so the memo must drop the least recently used frame, not the oldest stored."""
    from connector_bc.policy.lite0 import FrameFeatureMemo

    memo, encoded = FrameFeatureMemo(capacity=4), []

    def encode(frames):
        encoded.append(len(frames))
        return frames.flatten(1)[:, :2].clone()

    still = torch.zeros(3, 3)
    for step in range(10):  # the still frame, then a new frame each step, in a stack of 2
        stack = torch.stack([still, torch.full((3, 3), float(step + 1))])
        out = memo(stack, encode)
        torch.testing.assert_close(out, stack.flatten(1)[:, :2])
    assert encoded == [2] + [1] * 9  # the still frame was encoded once
