"""The registry of policy kinds (``PolicyConfig.kind``, ``train --policy``): each kind's name, the
config section it adds to :class:`~connector_bc.policy.model.PolicyConfig` and where its network is.

| kind        | config section       | network (module, class)                          |
|-------------|----------------------|--------------------------------------------------|
| `bc`        | (PolicyConfig's own) | ``connector_bc.policy.model``, ``PolicyNetwork``     |
| `act`       | :class:`ACTConfig`   | ``connector_bc.policy.act``, ``ACTNetwork``          |
| `diffusion` | :class:`DiffusionConfig` | ``connector_bc.policy.diffusion``, ``DiffusionNetwork`` |

Both sides import this module and not each other: ``model.py`` builds a PolicyConfig from the
sections here and a network through :func:`network_class`, and ``act.py`` and ``diffusion.py``
(whose networks take a PolicyConfig) read their sections here. A network's module is imported when
a network of its kind is first asked for, as ``cli.COMMANDS`` imports a command. A new kind adds
its row to :data:`NETWORKS`, its section here and a field of that name to PolicyConfig.

The sections are plain dataclasses (no torch); their sizes and every difference from the papers
are in policy/act.py and policy/diffusion.py.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass

NETWORKS: dict[str, tuple[str, str]] = {
    "bc": ("connector_bc.policy.model", "PolicyNetwork"),
    "act": ("connector_bc.policy.act", "ACTNetwork"),
    "diffusion": ("connector_bc.policy.diffusion", "DiffusionNetwork"),
}
"""kind -> (module, class) of its network; the class is called with the PolicyConfig."""
POLICY_KINDS: tuple[str, ...] = tuple(NETWORKS)
"""The known kinds, ``bc`` (the paper's network) first."""


def network_class(kind: str) -> type:
    """The network class of a policy kind; an unknown one lists the known ones."""
    try:
        module, name = NETWORKS[kind]
    except KeyError:
        raise ValueError(f"unknown policy kind {kind!r}; known: {', '.join(NETWORKS)}") from None
    return getattr(importlib.import_module(module), name)


# --------------------------------------------------------------------------- act (policy/act.py)

IMAGE_ENCODERS = ("stacked", "per_frame")


@dataclass
class ACTConfig:
    """The ACT network (kind ``act``); defaults are the ``cpu`` preset's."""

    dim: int = 128
    """d, the transformers' width."""
    heads: int = 4
    dim_feedforward: int = 512
    encoder_layers: int = 2
    decoder_layers: int = 1
    cvae_layers: int = 2
    """Layers of the CVAE encoder (training only)."""
    latent_dim: int = 32
    kl_weight: float = 10.0
    """beta of L1 + beta * KL."""
    dropout: float = 0.1
    image_encoder: str = "stacked"
    """stacked (the k frames as channels of the vision backbone: one token) | per_frame (small_cnn
    conv stack per frame: one token per feature-map cell and frame, as ACT)."""

    def __post_init__(self) -> None:
        if self.image_encoder not in IMAGE_ENCODERS:
            raise ValueError(f"ACTConfig.image_encoder = {self.image_encoder!r}: known: {', '.join(IMAGE_ENCODERS)}")
        for name in ("dim", "heads", "dim_feedforward", "encoder_layers", "decoder_layers", "cvae_layers",
                     "latent_dim"):
            if getattr(self, name) < 1:
                raise ValueError(f"ACTConfig.{name} = {getattr(self, name)}: must be >= 1")
        if self.dim % self.heads:
            raise ValueError(f"ACTConfig.dim = {self.dim}: must be divisible by heads = {self.heads}")
        if self.dim % 4:
            raise ValueError(f"ACTConfig.dim = {self.dim}: must be divisible by 4 (2D sinusoidal positions)")
        if not (math.isfinite(self.kl_weight) and self.kl_weight >= 0):
            raise ValueError(f"ACTConfig.kl_weight = {self.kl_weight}: must be a finite number >= 0")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"ACTConfig.dropout = {self.dropout}: must be in [0, 1)")


# --------------------------------------------------------------------------- diffusion (policy/diffusion.py)

BETA_SCHEDULES = ("linear", "scaled_linear", "squaredcos_cap_v2")
PREDICTION_TYPES = ("epsilon", "sample")


@dataclass
class DiffusionConfig:
    """The Diffusion Policy network (kind ``diffusion``); defaults are the ``cpu`` preset's."""

    down_dims: tuple[int, ...] = (64, 128)
    """U-Net channel widths per level."""
    kernel_size: int = 5
    n_groups: int = 8
    """GroupNorm groups in every conv block (each width must be divisible by it)."""
    step_embed_dim: int = 64
    """Diffusion-step embedding width."""
    train_timesteps: int = 100
    """DDPM steps T of the training schedule."""
    inference_steps: int = 10
    """DDIM steps at inference (``train --inference-steps``)."""
    beta_schedule: str = "squaredcos_cap_v2"
    prediction_type: str = "epsilon"
    """epsilon (DP's default: predict the noise) | sample."""
    clip_sample: bool = True
    """Clip the denoised chunk to [-1, 1], the action range."""
    inference_seed: int = 0
    """Seed of the initial noise, reset at every episode start."""

    def __post_init__(self) -> None:
        self.down_dims = tuple(int(v) for v in self.down_dims)
        if not self.down_dims or min(self.down_dims) < 1:
            raise ValueError(f"DiffusionConfig.down_dims = {self.down_dims}: must be positive ints")
        if self.n_groups < 1 or any(v % self.n_groups for v in self.down_dims):
            raise ValueError(f"DiffusionConfig.down_dims = {self.down_dims}: each must be divisible by "
                             f"n_groups = {self.n_groups}")
        if self.kernel_size < 1 or self.kernel_size % 2 == 0:
            raise ValueError(f"DiffusionConfig.kernel_size = {self.kernel_size}: must be odd and >= 1")
        if self.step_embed_dim < 2 or self.step_embed_dim % 2:
            raise ValueError(f"DiffusionConfig.step_embed_dim = {self.step_embed_dim}: must be even and >= 2")
        if self.train_timesteps < 1:
            raise ValueError(f"DiffusionConfig.train_timesteps = {self.train_timesteps}: must be >= 1")
        if not 1 <= self.inference_steps <= self.train_timesteps:
            raise ValueError(f"DiffusionConfig.inference_steps = {self.inference_steps}: must be in 1.."
                             f"{self.train_timesteps} (train_timesteps)")
        if self.beta_schedule not in BETA_SCHEDULES:
            raise ValueError(f"DiffusionConfig.beta_schedule = {self.beta_schedule!r}: known: {', '.join(BETA_SCHEDULES)}")
        if self.prediction_type not in PREDICTION_TYPES:
            raise ValueError(f"DiffusionConfig.prediction_type = {self.prediction_type!r}: known: "
                             f"{', '.join(PREDICTION_TYPES)}")

    def scheduler_kwargs(self) -> dict:
        return {"num_train_timesteps": self.train_timesteps, "beta_schedule": self.beta_schedule,
                "clip_sample": self.clip_sample, "prediction_type": self.prediction_type}


__all__ = ["ACTConfig", "BETA_SCHEDULES", "DiffusionConfig", "IMAGE_ENCODERS", "NETWORKS", "POLICY_KINDS", "PREDICTION_TYPES",
           "network_class"]
