"""Training-step speed on one torch thread, the two choices that the trainer makes:

1. the ``cpu`` preset's vision backbone (small_cnn, k = 10, 96 px, batch 8), forward + backward,
   with the input in the default (NCHW) layout against channels-last (what ``SmallCNN.forward``
   uses);
2. one Adam step over the ``cpu`` preset's parameters, the per-tensor loop against ``fused=True``
   (what ``training/trainer.py`` uses).

Interleaved repeats, so that a noisy machine shows in the spread rather than in the ratio.

    .venv/bin/python benchmarks/train_step_speed.py [--repeats 5] [--steps 30]
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from torch import nn

from connector_bc.policy.vision import SmallCNN


def step_ms(net: SmallCNN, layout: torch.memory_format, steps: int, batch: int) -> float:
    images = torch.randn(batch, 10, 96, 96)
    convs_readout = nn.Sequential(net.convs, net.readout)  # bypasses forward's own layout choice
    for i in range(steps + 5):
        if i == 5:
            start = time.perf_counter()
        convs_readout(images.contiguous(memory_format=layout)).sum().backward()
    return (time.perf_counter() - start) / steps * 1000


def adam_ms(params: list[torch.Tensor], steps: int, **kwargs) -> float:
    optimizer = torch.optim.Adam(params, lr=1e-4, **kwargs)
    for i in range(steps + 5):
        if i == 5:
            start = time.perf_counter()
        optimizer.step()
    return (time.perf_counter() - start) / steps * 1000


def _table(title: str, times: dict[str, list[float]], batch: int) -> None:
    base = statistics.median(next(iter(times.values())))
    print(f"| {title} | median ms | min | max | samples/s at batch {batch} | speed-up |")
    print("|---|---|---|---|---|---|")
    for name, ts in times.items():
        med = statistics.median(ts)
        print(f"| {name} | {med:.2f} | {min(ts):.2f} | {max(ts):.2f} | {batch / med * 1000:.0f} | {base / med:.2f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--batch", type=int, default=8)
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    net = SmallCNN(10, (32, 64, 64, 64), "spatial_softmax", 96)
    layouts = {"NCHW (default)": torch.contiguous_format, "channels-last": torch.channels_last}
    times: dict[str, list[float]] = {name: [] for name in layouts}
    for _ in range(args.repeats):
        for name, layout in layouts.items():
            times[name].append(step_ms(net, layout, args.steps, args.batch))
    _table("input layout (vision fwd + bwd)", times, args.batch)

    from connector_bc.policy.presets import get_preset
    from connector_bc.policy.runtime import BCPolicy

    params = list(BCPolicy(get_preset("cpu", history=10, horizon=1)).network.parameters())
    for p in params:
        p.grad = torch.randn_like(p)
    variants = {"Adam, per-tensor loop": {}, "Adam, fused": {"fused": True}}
    adam: dict[str, list[float]] = {name: [] for name in variants}
    for _ in range(args.repeats):
        for name, kwargs in variants.items():
            adam[name].append(adam_ms(params, args.steps, **kwargs))
    print()
    _table(f"optimizer step ({sum(p.numel() for p in params):,} parameters)", adam, args.batch)

if __name__ == "__main__":
    main()
