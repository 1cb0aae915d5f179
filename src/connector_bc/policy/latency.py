"""Batch-1 inference latency of a policy, as the run loop sees it (history buffer and normalisation
included): used by the studies (t_inf,max) and by `robot run`'s warm-up check."""

from __future__ import annotations

import time
from typing import Any

import numpy as np


def inference_latency(policy: Any, steps: int, warmup: int = 20, seed: int = 0,
                      image_size: int | None = None) -> dict[str, Any]:
    """``select_action`` latency in ms over ``steps`` random observations after ``warmup`` steps.
    ``policy``: a BCPolicy or any controller around one (policy/execution.py; pass ``image_size``)."""
    size = image_size or policy.config.image_size
    rng = np.random.default_rng(seed)
    # a new frame every step, as a camera gives: a frozen backbone's memo (policy/lite0.py) must not
    # serve a frame it saw 16 steps before
    observations = [{"image": rng.integers(0, 256, (size, size), dtype=np.uint8),
                     "wrench": rng.normal(size=6).astype(np.float32)} for _ in range(warmup + max(steps, 1))]
    # what a policy with extra inputs (data/inputs.py) reads from the step's info; ignored by the others
    infos = [{"tcp_pose": rng.normal(size=4) * 1e-3, "privileged": {"relative_pose": rng.normal(size=4) * 1e-3}}
             for _ in range(16)]
    policy.reset()
    for i in range(warmup):
        policy.select_action(observations[i], infos[i % len(infos)])
    ms = np.empty(max(steps, 1))
    for i in range(len(ms)):
        tick = time.perf_counter()
        policy.select_action(observations[warmup + i], infos[i % len(infos)])  # numpy: syncs a GPU
        ms[i] = (time.perf_counter() - tick) * 1e3
    return {"median": float(np.median(ms)), "p99": float(np.percentile(ms, 99)), "max": float(ms.max()),
            "steps": int(len(ms))}


__all__ = ["inference_latency"]
