"""Sampler throughput: samples/s through a DataLoader (num_workers=0), k=10, h=10, batch 8.

Builds a synthetic store in a temp dir (108 train + 10 val episodes of ~120 steps) at 96 and 224 px
and times full passes over shuffled batches, with the paper's augmentation on (training split).

    .venv/bin/python benchmarks/sampler_speed.py [--episodes 108] [--batches 300]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import torch

from connector_bc.data.dataset import DemoDataset, SamplerConfig
from connector_bc.data.synthetic import write_synthetic_store


def bench(path: Path, in_memory: bool, batches: int) -> tuple[float, float]:
    t0 = time.perf_counter()
    ds = DemoDataset(path, "train", SamplerConfig(history=10, horizon=10, in_memory=in_memory))
    load_s = time.perf_counter() - t0
    loader = torch.utils.data.DataLoader(ds, batch_size=8, shuffle=True, num_workers=0)
    it = iter(loader)
    next(it)
    n = 0
    t0 = time.perf_counter()
    for _ in range(batches):
        try:
            batch = next(it)
        except StopIteration:
            it = iter(loader)
            batch = next(it)
        n += batch["action"].shape[0]
    return n / (time.perf_counter() - t0), load_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=108)
    parser.add_argument("--batches", type=int, default=300)
    args = parser.parse_args()
    torch.set_num_threads(1)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for size in (96, 224):
            path = Path(tmp) / f"s{size}.zarr"
            t0 = time.perf_counter()
            write_synthetic_store(path, n_train=args.episodes, n_val=10, image_size=size, steps=(100, 140))
            write_s = time.perf_counter() - t0
            for in_memory in (True, False):
                rate, load_s = bench(path, in_memory, args.batches if in_memory else max(20, args.batches // 10))
                rows.append((size, "RAM" if in_memory else "zarr", rate, load_s, write_s))
    print(f"{'px':>4} {'mode':>5} {'samples/s':>10} {'load s':>7} {'write s':>8}   (k=10, h=10, batch 8, workers 0)")
    for size, mode, rate, load_s, write_s in rows:
        print(f"{size:>4} {mode:>5} {rate:>10.0f} {load_s:>7.2f} {write_s:>8.1f}")


if __name__ == "__main__":
    main()
