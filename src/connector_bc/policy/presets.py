"""Named policy presets. A preset is a :class:`PolicyConfig` value; any field can be overridden.

| preset  | vision                                       | px  | k  | h  | sensor / head | lr   | batch | epochs |
|---------|----------------------------------------------|-----|----|----|---------------|------|-------|--------|
| `cpu`   | small_cnn 32-64-64-64, spatial-softmax readout | 96  | 10 | 10 | FF / FF       | 1e-3 | 8     | 10     |
| `paper` | regnet_x_3_2gf (random init unless `pretrained`) | 224 | 10 | 10 | FF / FF       | 1e-3 | 8     | 10     |
| `tiny`  | small_cnn 8-8, spatial-softmax readout       | 32  | 2  | 2  | FF / FF       | 1e-3 | 8     | 1      |

``cpu`` is the default (``PolicyConfig()``): measured on these 2-core CPUs (k = 10, batch 8, 2
threads) training runs at about 354 samples/s for a 4-conv small CNN at 96 px, versus 57 for
regnet_x_400mf and 37 for resnet18 at 96 px, so 108 demos x ~120 steps x 10 epochs takes minutes.
It has ~0.22 M parameters and ~48 MFLOPs per step. ``paper`` is the paper's final architecture
(14,637,468 parameters, ~6.4 GFLOPs per step, about 190 ms per frame on these CPUs).
"""

from __future__ import annotations

import copy
import dataclasses

from connector_bc.policy.model import PolicyConfig
from connector_bc.policy.vision import VisionConfig

PRESETS: dict[str, PolicyConfig] = {
    "cpu": PolicyConfig(),
    "paper": PolicyConfig(vision=VisionConfig(name="regnet_x_3_2gf"), image_size=224),
    "tiny": PolicyConfig(vision=VisionConfig(name="small_cnn", channels=(8, 8)), image_size=32, history=2, horizon=2, epochs=1),
}
DEFAULT_PRESET = "cpu"


def get_preset(name: str = DEFAULT_PRESET, **overrides) -> PolicyConfig:
    """A fresh copy of preset ``name`` with top-level fields replaced by ``overrides``."""
    try:
        base = PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown preset {name!r}; known: {', '.join(PRESETS)}") from None
    return dataclasses.replace(copy.deepcopy(base), **overrides)


__all__ = ["DEFAULT_PRESET", "PRESETS", "get_preset"]
