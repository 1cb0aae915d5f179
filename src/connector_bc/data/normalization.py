"""Normalisation statistics, computed from the training episodes only and stored in the checkpoint."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class NormStats:
    """z-norm statistics: per-dimension for the wrench, one scalar for the (grayscale) image."""

    wrench_mean: np.ndarray  # (6,)
    wrench_std: np.ndarray  # (6,), floored at std_floor
    image_mean: float  # pixel units, 0..255
    image_std: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "wrench_mean", np.asarray(self.wrench_mean, np.float32).reshape(6))
        object.__setattr__(self, "wrench_std", np.asarray(self.wrench_std, np.float32).reshape(6))
        if np.any(self.wrench_std <= 0) or not self.image_std > 0:
            raise ValueError("normalisation std must be > 0")

    def to_dict(self) -> dict[str, Any]:
        return {
            "wrench_mean": self.wrench_mean.tolist(),
            "wrench_std": self.wrench_std.tolist(),
            "image_mean": float(self.image_mean),
            "image_std": float(self.image_std),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> NormStats:
        return cls(d["wrench_mean"], d["wrench_std"], float(d["image_mean"]), float(d["image_std"]))

    def normalize_wrench(self, w: np.ndarray) -> np.ndarray:
        return (w - self.wrench_mean) / self.wrench_std

    def normalize_image(self, img: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """(img - mean) / std; ``out=img`` normalises a float32 array in place."""
        out = np.subtract(img, np.float32(self.image_mean), out=out, dtype=np.float32)
        return np.multiply(out, np.float32(1.0 / self.image_std), out=out)


def compute_stats(wrenches: Iterable[np.ndarray], images: Iterable[np.ndarray], std_floor: float = 1e-6) -> NormStats:
    """Stats over every step of the given episodes ((T, 6) wrenches, (T, H, W) uint8 images)."""
    w_sum = np.zeros(6)
    w_sq = np.zeros(6)
    n_w = 0
    for w in wrenches:
        w = np.asarray(w, np.float64)
        w_sum += w.sum(0)
        w_sq += (w**2).sum(0)
        n_w += len(w)
    counts = np.zeros(256, np.int64)  # uint8 histogram: exact and fast
    for img in images:
        counts += np.bincount(np.asarray(img, np.uint8).reshape(-1), minlength=256)
    n_i = int(counts.sum())
    if n_w == 0 or n_i == 0:
        raise ValueError("no training steps to compute normalisation statistics from")
    w_mean = w_sum / n_w
    w_std = np.sqrt(np.maximum(w_sq / n_w - w_mean**2, 0.0))
    levels = np.arange(256, dtype=np.float64)
    i_mean = float(counts @ levels / n_i)
    i_std = float(np.sqrt(max(counts @ (levels - i_mean) ** 2 / n_i, 0.0)))
    return NormStats(w_mean, np.maximum(w_std, std_floor), i_mean, max(i_std, std_floor))
