"""Normalisation statistics, computed from the training episodes only and stored in the checkpoint."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True, eq=False)
class NormStats:
    """z-norm statistics from the training split, in raw units: per-dimension for the wrench
    (Fx, Fy, Fz N; Tx, Ty, Tz N·m), one scalar for the grayscale image (0..255). The sampler
    normalises with them and the policy checkpoint stores them. The defaults are the identity for
    the wrench and 127.5 / 127.5 for the image."""

    wrench_mean: np.ndarray = field(default_factory=lambda: np.zeros(6))  # (6,)
    wrench_std: np.ndarray = field(default_factory=lambda: np.ones(6))  # (6,), floored at std_floor
    image_mean: float = 127.5
    image_std: float = 127.5

    def __post_init__(self) -> None:
        for name in ("wrench_mean", "wrench_std"):
            value = np.asarray(getattr(self, name), np.float32)
            if value.size != 6:
                raise ValueError(f"NormStats.{name} must have 6 entries, got {value.size}")
            object.__setattr__(self, name, value.reshape(6))
        object.__setattr__(self, "image_mean", float(self.image_mean))
        object.__setattr__(self, "image_std", float(self.image_std))
        values = np.concatenate([self.wrench_mean, self.wrench_std, [self.image_mean, self.image_std]])
        if not np.all(np.isfinite(values)):
            raise ValueError("NormStats: normalisation statistics must be finite")
        if np.any(self.wrench_std <= 0) or not self.image_std > 0:
            raise ValueError("NormStats: standard deviations must be > 0 (floor constant dimensions)")

    def __eq__(self, other: object) -> bool:
        return isinstance(other, NormStats) and self.to_dict() == other.to_dict()

    __hash__ = None  # mutable arrays inside: not hashable

    def to_dict(self) -> dict[str, Any]:
        return {
            "wrench_mean": self.wrench_mean.tolist(),
            "wrench_std": self.wrench_std.tolist(),
            "image_mean": float(self.image_mean),
            "image_std": float(self.image_std),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> NormStats:
        # a stored record must be whole: the defaults are for constructing, not for filling gaps
        fields = {"wrench_mean", "wrench_std", "image_mean", "image_std"}
        unknown, missing = set(d) - fields, fields - set(d)
        if unknown or missing:
            raise ValueError(f"NormStats: unknown fields {sorted(unknown)}, missing fields {sorted(missing)}")
        return cls(**d)

    @classmethod
    def from_data(cls, wrench: np.ndarray, images: np.ndarray, std_floor: float = 1e-8) -> NormStats:
        """Statistics of one array of wrenches (T, 6) and uint8 images (T, H, W)."""
        return compute_stats([wrench], [images], std_floor)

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
