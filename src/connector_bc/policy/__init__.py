"""Policy models (paper §III-A): vision and sensor backbones, action heads, presets, checkpoints,
the rollout runtime and ONNX export.

=====================  ===========================================================
module                 contents
=====================  ===========================================================
``vision``             VisionConfig, VISION_BACKBONES (25 torchvision + small_cnn + the CPU Table I subset)
``sensor``             SensorConfig, SENSOR_BACKBONES (feedforward, lstm, cnn1d, rocket)
``heads``              HeadConfig, ACTION_HEADS (feedforward, transformer_encoder/full)
``kinds``              the registry of policy kinds: POLICY_KINDS, ACTConfig, DiffusionConfig, network_class
``model``              PolicyConfig, PolicyNetwork, build_network, count_parameters
``act``                ACTNetwork (kind act: CVAE + transformer, Zhao et al. 2023)
``diffusion``          DiffusionNetwork (kind diffusion: 1D U-Net, Chi et al. 2023)
``execution``          ExecutionConfig (--execute first | n:N | ensemble:m), with_execution
``presets``            PRESETS (cpu, paper, tiny), get_preset
``runtime``            BCPolicy, NormStats, batch key constants
``checkpoint``         save_checkpoint, load_network, CheckpointError
``export``             export_onnx, onnx_session
``residual``           ResidualPolicy, ResidualController (BC + a residual trained by finetune-rl)
=====================  ===========================================================

Names are re-exported lazily, so importing the package does not import torch.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "VisionConfig": "vision",
    "VISION_BACKBONES": "vision",
    "SensorConfig": "sensor",
    "SENSOR_BACKBONES": "sensor",
    "HeadConfig": "heads",
    "ACTION_HEADS": "heads",
    "PolicyConfig": "model",
    "PolicyNetwork": "model",
    "POLICY_KINDS": "kinds",
    "build_network": "model",
    "ACTConfig": "kinds",
    "DiffusionConfig": "kinds",
    "ExecutionConfig": "execution",
    "count_parameters": "model",
    "PRESETS": "presets",
    "get_preset": "presets",
    "BCPolicy": "runtime",
    "NormStats": "runtime",
    "OBS_IMAGES": "runtime",
    "OBS_WRENCH": "runtime",
    "OBS_MASK": "runtime",
    "ACTION": "runtime",
    "ACTION_MASK": "runtime",
    "CheckpointError": "checkpoint",
    "export_onnx": "export",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
