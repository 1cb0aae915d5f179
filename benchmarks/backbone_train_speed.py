"""Training cost of the backbones study's rows (Table I at the ``cpu`` scale) on one torch thread:
forward + backward + fused Adam of the whole ``cpu``-preset policy at k = 5, h = 1, batch 8, with
each vision backbone at its study image size, and the training time of one cell that follows
(10 epochs over the 108-demo car-door set's ~11,900 samples; evaluation adds a few minutes).

Interleaved repeats; compare the ratios against small_cnn, measured in the same run.

    .venv/bin/python benchmarks/backbone_train_speed.py [--repeats 3] [--steps 20]
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from connector_bc.experiments.scales import SCALES

SAMPLES_PER_EPOCH = 11_900  # car_door_108 train split under hardware (train_config.json of its cells)
EPOCHS = 10


def step_ms(policy, batch: dict[str, torch.Tensor], optimizer, steps: int) -> float:
    for i in range(steps + 3):
        if i == 3:
            start = time.perf_counter()
        loss, _ = policy(batch)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    return (time.perf_counter() - start) / steps * 1000


def build(backbone, image_size: int, batch_size: int):
    from connector_bc.data import keys
    from connector_bc.policy.presets import get_preset
    from connector_bc.policy.runtime import BCPolicy

    config = get_preset("cpu", history=5, horizon=1)
    config.vision.name = backbone.vision
    if backbone.readout:
        config.vision.readout = backbone.readout
    config.image_size = image_size
    policy = BCPolicy(config)
    batch = {keys.OBS_IMAGES: torch.randn(batch_size, 5, image_size, image_size),
             keys.OBS_WRENCH: torch.randn(batch_size, 5, 6), keys.OBS_MASK: torch.ones(batch_size, 5, dtype=torch.bool),
             keys.ACTION: torch.randn(batch_size, 1, 6), keys.ACTION_MASK: torch.ones(batch_size, 1, dtype=torch.bool)}
    optimizer = torch.optim.Adam(policy.network.parameters(), lr=1e-3, fused=True)
    return policy, batch, optimizer


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--steps", type=int, default=20)
    args = parser.parse_args()
    torch.set_num_threads(1)
    scale = SCALES["cpu"]
    rows = [(b, b.image_size or scale.image_size) for b in scale.backbone_rows()]
    built = {b.label: build(b, size, 8) for b, size in rows}
    times: dict[str, list[float]] = {label: [] for label in built}
    for _ in range(args.repeats):
        for label, (policy, batch, optimizer) in built.items():
            times[label].append(step_ms(policy, batch, optimizer, args.steps))
    base = statistics.median(next(iter(times.values())))
    print("| backbone | px | parameters | ms / step (batch 8) | samples/s | vs first row | est. training h / cell |")
    print("|---|---|---|---|---|---|---|")
    for (b, size), (label, ts) in zip(rows, times.items(), strict=True):
        med = statistics.median(ts)
        params = sum(p.numel() for p in built[label][0].network.parameters())
        hours = SAMPLES_PER_EPOCH * EPOCHS / (8 / med * 1000) / 3600
        print(f"| {label} | {size} | {params:,} | {med:.1f} | {8 / med * 1000:.0f} | {med / base:.2f}x | {hours:.2f} |")


if __name__ == "__main__":
    main()
