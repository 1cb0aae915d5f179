"""The paper's image augmentation (§III-C): brightness and contrast, one draw per sample.

``I' = m·(1 + b) + c·(I − m)`` with ``b ~ U(−brightness, +brightness)`` (the mean intensity shifts by
up to ±20 %) and ``c ~ U(1, 1 + contrast)`` (the std grows by up to 20 %), where m is the mean over
the sample's real history frames. One affine map for the whole history (k frames), so the frames
stay consistent with each other. Applied to raw 0..255 intensities, clipped, before normalisation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class AugmentConfig:
    enabled: bool = True
    """Augment the training split (never the validation split)."""
    brightness: float = 0.2
    contrast: float = 0.2

    def __post_init__(self) -> None:
        if not 0 <= self.brightness < 1 or not 0 <= self.contrast < 1:
            raise ValueError(f"brightness and contrast must be in [0, 1), got {self.brightness}, {self.contrast}")


def augment_history(images: np.ndarray, valid: np.ndarray, rng: np.random.Generator, cfg: AugmentConfig) -> np.ndarray:
    """images (k, H, W) float32 in 0..255, valid (k,) bool -> augmented in place (same map on every frame)."""
    b = rng.uniform(-cfg.brightness, cfg.brightness)
    c = rng.uniform(1.0, 1.0 + cfg.contrast)
    m = float(images[valid].mean(dtype=np.float64)) if valid.any() else 0.0
    # I' = c*I + (m*(1+b) - c*m)
    np.multiply(images, np.float32(c), out=images)
    images += np.float32(m * (1.0 + b) - c * m)
    return np.clip(images, 0.0, 255.0, out=images)
