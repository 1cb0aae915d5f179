"""Training-step speed of the ``cpu`` preset's vision backbone (small_cnn, k = 10, 96 px, batch 8),
forward + backward on one torch thread, with the input in the default (NCHW) layout against
channels-last (what ``SmallCNN.forward`` uses). Interleaved repeats, so that a noisy machine
shows in the spread rather than in the ratio.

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
    base = statistics.median(times["NCHW (default)"])
    print(f"| input layout | median ms / step (batch {args.batch}) | min | max | samples/s | vs NCHW |")
    print("|---|---|---|---|---|---|")
    for name, ts in times.items():
        med = statistics.median(ts)
        print(f"| {name} | {med:.1f} | {min(ts):.1f} | {max(ts):.1f} | {args.batch / med * 1000:.0f} | {base / med:.2f} |")


if __name__ == "__main__":
    main()
