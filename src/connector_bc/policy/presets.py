"""Named policy presets. A preset is a :class:`PolicyConfig` value; any field can be overridden.

| preset  | vision                                       | px  | k  | h  | sensor / head | lr   | batch | epochs |
|---------|----------------------------------------------|-----|----|----|---------------|------|-------|--------|
| `cpu`   | small_cnn 32-64-64-64, spatial-softmax readout | 96  | 10 | 10 | FF / FF       | 1e-3 | 8     | 10     |
| `paper` | regnet_x_3_2gf (random init unless `pretrained`) | 224 | 10 | 10 | FF / FF       | 1e-3 | 8     | 10     |
| `tiny`  | small_cnn 8-8, spatial-softmax readout       | 32  | 2  | 2  | FF / FF       | 1e-3 | 8     | 1      |

Policy kinds (``get_preset(name, kind=...)``, ``train --policy``): ``bc`` is the table above
unchanged; ``act`` and ``diffusion`` start from the same preset (vision, sensor, k, image size,
batch, epochs) and replace what the kind's paper sets, scaled per preset (:data:`KIND_PRESETS`; the
sizes and every difference from the papers are in policy/act.py and policy/diffusion.py):

| kind        | preset  | h  | lr   | network                                                      |
|-------------|---------|----|------|--------------------------------------------------------------|
| `act`       | `cpu`   | 20 | 1e-4 | d 128, 4 heads, ff 512, 2 + 1 layers, CVAE 2 layers, z 32, beta 10 |
| `act`       | `paper` | 40 | 1e-5 | d 512, 8 heads, ff 3200, 4 + 1 layers, CVAE 4 layers, z 32, beta 10 |
| `act`       | `tiny`  | 4  | 1e-3 | d 16, 2 heads, ff 32, 1 + 1 layers, CVAE 1 layer, z 4        |
| `diffusion` | `cpu`   | 16 | 1e-4 | U-Net 64-128, step embedding 64, DDPM 100 / DDIM 10 steps     |
| `diffusion` | `paper` | 16 | 1e-4 | U-Net 256-512-1024, step embedding 128, DDPM 100 / DDIM 10    |
| `diffusion` | `tiny`  | 8  | 1e-3 | U-Net 8-16, kernel 3, 4 groups, step embedding 8, DDIM 4      |

``cpu`` is the default (``PolicyConfig()``): measured on these 2-core CPUs (k = 10, batch 8, 2
threads) training runs at about 354 samples/s for a 4-conv small CNN at 96 px, versus 57 for
regnet_x_400mf and 37 for resnet18 at 96 px, so 108 demos x ~120 steps x 10 epochs takes minutes.
It has ~0.22 M parameters and ~48 MFLOPs per step. ``paper`` is the paper's final architecture
(14,637,468 parameters, ~6.4 GFLOPs per step, about 190 ms per frame on these CPUs).
"""

from __future__ import annotations

import copy
import dataclasses

from connector_bc.policy.kinds import POLICY_KINDS, ACTConfig, DiffusionConfig
from connector_bc.policy.model import PolicyConfig
from connector_bc.policy.vision import VisionConfig

PRESETS: dict[str, PolicyConfig] = {
    "cpu": PolicyConfig(),
    "paper": PolicyConfig(vision=VisionConfig(name="regnet_x_3_2gf"), image_size=224),
    "tiny": PolicyConfig(vision=VisionConfig(name="small_cnn", channels=(8, 8)), image_size=32, history=2, horizon=2, epochs=1),
}
DEFAULT_PRESET = "cpu"

KIND_PRESETS: dict[str, dict[str, dict]] = {
    "bc": {},
    "act": {
        "cpu": dict(horizon=20, lr=1e-4, act=ACTConfig()),
        "paper": dict(horizon=40, lr=1e-5, act=ACTConfig(dim=512, heads=8, dim_feedforward=3200, encoder_layers=4,
                                                         decoder_layers=1, cvae_layers=4)),
        "tiny": dict(horizon=4, act=ACTConfig(dim=16, heads=2, dim_feedforward=32, encoder_layers=1, decoder_layers=1,
                                              cvae_layers=1, latent_dim=4)),
    },
    "diffusion": {
        "cpu": dict(horizon=16, lr=1e-4, diffusion=DiffusionConfig()),
        "paper": dict(horizon=16, lr=1e-4, diffusion=DiffusionConfig(down_dims=(256, 512, 1024), step_embed_dim=128)),
        "tiny": dict(horizon=8, diffusion=DiffusionConfig(down_dims=(8, 16), kernel_size=3, n_groups=4,
                                                          step_embed_dim=8, inference_steps=4)),
    },
}
"""kind -> preset -> the PolicyConfig fields the kind replaces in that preset (none for bc)."""


def get_preset(name: str = DEFAULT_PRESET, kind: str = "bc", **overrides) -> PolicyConfig:
    """A fresh copy of preset ``name`` for policy ``kind`` (bc | act | diffusion), with top-level
    fields replaced by ``overrides``."""
    try:
        base = PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown preset {name!r}; known: {', '.join(PRESETS)}") from None
    if kind not in POLICY_KINDS:
        raise ValueError(f"unknown policy kind {kind!r}; known: {', '.join(POLICY_KINDS)}")
    config = copy.deepcopy(base)
    if kind != "bc":
        config = dataclasses.replace(config, kind=kind, **copy.deepcopy(KIND_PRESETS[kind].get(name, {})))
    return dataclasses.replace(config, **overrides)


__all__ = ["DEFAULT_PRESET", "KIND_PRESETS", "PRESETS", "get_preset"]
