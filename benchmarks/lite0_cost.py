"""The cost of EfficientNet-Lite0 at 224 px against the ``cpu`` preset's small CNN (issue 38), on
one torch thread, in one run so that the ratios hold on a loaded machine:

1. fine-tuned: forward + backward + fused Adam of the whole policy, k = h = 10, batch 8 (the cpu
   preset's), small_cnn at 96 px against Lite0 at 224 px;
2. frozen: Lite0's features of one 224-px frame (no gradient; computed once per store frame and
   cached), and the training step of the rest of the policy on the cached features.

It prints ms per step and the seconds per epoch over the car door's 108 demos (11,900 training
samples, 12,795 frames in the store) that follow.

    .venv/bin/python benchmarks/lite0_cost.py [--steps 5]
"""

from __future__ import annotations

import argparse
import time

import torch

SAMPLES_PER_EPOCH = 11_900
STORE_FRAMES = 12_795  # car_door_108 under hardware: 118 episodes


def _policy(vision: str, image_size: int, pretrained: str | None, frozen: bool = False):
    import dataclasses

    from connector_bc.policy.presets import get_preset
    from connector_bc.policy.runtime import BCPolicy

    config = get_preset("cpu")
    config.vision = dataclasses.replace(config.vision, name=vision, pretrained=pretrained, frozen=frozen)
    config.image_size = image_size
    return BCPolicy(config)


def _batch(k: int, h: int, size: int, batch: int) -> dict[str, torch.Tensor]:
    from connector_bc.data import keys

    return {keys.OBS_IMAGES: torch.randn(batch, k, size, size), keys.OBS_WRENCH: torch.randn(batch, k, 6),
            keys.OBS_MASK: torch.ones(batch, k, dtype=torch.bool), keys.ACTION: torch.randn(batch, h, 6),
            keys.ACTION_MASK: torch.ones(batch, h, dtype=torch.bool)}


def train_step_ms(policy, batch, steps: int) -> float:
    """Forward + backward + fused Adam, as backbone_train_speed.py times it (the same loop)."""
    from backbone_train_speed import step_ms  # this folder is on sys.path when run as a script

    return step_ms(policy, batch, torch.optim.Adam(policy.network.parameters(), lr=1e-4, fused=True), steps)


@torch.inference_mode()
def frame_feature_ms(steps: int, batch: int = 16) -> float:
    from connector_bc.policy.vision import VisionConfig, build_vision_backbone

    net = build_vision_backbone(VisionConfig(name="efficientnet_lite0", pretrained="IMAGENET"), 1, 224).eval()
    frames = torch.randn(batch, 1, 224, 224)
    net(frames)
    start = time.perf_counter()
    for _ in range(steps):
        net(frames)
    return (time.perf_counter() - start) / (steps * batch) * 1000


def main() -> None:
    from connector_bc.data import keys

    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=5)
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    batch_size = 8
    steps_per_epoch = SAMPLES_PER_EPOCH / batch_size
    small = train_step_ms(_policy("small_cnn", 96, None), _batch(10, 10, 96, batch_size), args.steps * 4)
    lite0 = train_step_ms(_policy("efficientnet_lite0", 224, "IMAGENET"), _batch(10, 10, 224, batch_size), args.steps)
    feature = frame_feature_ms(args.steps)
    cached = _batch(10, 10, 224, batch_size)
    cached[keys.OBS_IMAGES] = torch.randn(batch_size, 10, 1280)  # what the feature cache serves
    frozen = train_step_ms(_policy("efficientnet_lite0", 224, "IMAGENET", frozen=True), cached, args.steps * 4)
    print(f"{'row':42s} {'ms/step':>9s} {'s/epoch':>9s} {'x small_cnn':>12s}")
    print(f"{'small_cnn 96 px, fine-tuned (cpu preset)':42s} {small:9.1f} {small * steps_per_epoch / 1e3:9.0f} {1:12.1f}")
    print(f"{'efficientnet_lite0 224 px, fine-tuned':42s} {lite0:9.1f} {lite0 * steps_per_epoch / 1e3:9.0f} "
          f"{lite0 / small:12.1f}")
    print(f"{'efficientnet_lite0 224 px, one frame frozen':42s} {feature:9.1f} "
          f"{feature * STORE_FRAMES / 1e3:9.0f} (once per store: the feature cache)")
    print(f"{'efficientnet_lite0 224 px, frozen, cached':42s} {frozen:9.1f} {frozen * steps_per_epoch / 1e3:9.0f} "
          f"{frozen / small:12.1f}")


if __name__ == "__main__":
    main()
