"""Diffusion Policy (Chi et al. 2023), the CNN variant, on the project's inputs.

``DiffusionNetwork(images (B, k, H, W), wrench (B, k, 6)) -> (B, h, 6)``, the ``diffusion`` policy
kind (``train --policy diffusion``): a 1D temporal convolutional U-Net over the h-step action chunk,
FiLM-conditioned on the observation features and the diffusion step.

- **Observation features**: the project's vision backbone (policy/vision.py) on the k stacked
  frames and its sensor backbone (policy/sensor.py) on the wrench history, concatenated (as the
  paper's network): the global condition, ``(B, F_vision + F_sensor)``.
- **U-Net** (DP's ``ConditionalUnet1D``): the diffusion step t -> sinusoidal embedding -> Linear,
  Mish, Linear; cond = [step embedding, observation features]. Down path: per level two
  conditional residual blocks (Conv1d -> GroupNorm -> Mish, twice; FiLM ``scale * x + bias`` from
  Linear(Mish(cond)) after the first conv; a 1x1 residual conv where the widths differ) and a
  stride-2 conv; two middle blocks; the up path mirrors it with skip connections and transposed
  convs; a final conv block and a 1x1 conv to 6 channels. Chunks whose length is not a multiple of
  2^(levels - 1) are zero-padded at the end inside the U-Net and cropped back.
- **Noise schedules from ``diffusers``** (pinned in pyproject.toml), never written here: training
  draws t ~ U{0..T-1} and noises the chunk with ``DDPMScheduler.add_noise``; the loss is the MSE of
  the predicted noise (``prediction_type = "epsilon"``), masked past an episode's end like the
  paper's. Inference runs ``DDIMScheduler`` (the same betas) for ``inference_steps`` steps from
  Gaussian noise, with clipping to [-1, 1].
- **Min-max normalised actions**, as DP (its LinearNormalizer) and LeRobot (MIN_MAX): the U-Net
  denoises each axis mapped from the training split's [min, max] to [-1, 1]
  (:meth:`DiffusionNetwork.fit_action_stats`, saved as buffers with the weights); the chunk it
  returns is in the action units. Our actions span about +-0.48 of their +-1 range.
- **Randomness at inference**: the initial noise comes from the network's own generator, seeded
  with ``inference_seed`` at every episode start (``reset_sampling``), so a rollout is a function
  of its observations and evaluation with N workers equals 1 worker. The validation MSE (checkpoint
  selection) samples with a fresh generator of the same seed, so it is deterministic.

Sizes (``cpu`` preset, the kind's default; presets.py) against Diffusion Policy's:

| setting               | Diffusion Policy (CNN)           | here (`cpu`)        | `paper` preset   | `tiny`    |
|-----------------------|----------------------------------|---------------------|------------------|-----------|
| U-Net widths          | 256, 512, 1024 (3 levels)        | 64, 128 (2 levels)  | 256, 512, 1024   | 8, 16     |
| kernel, GroupNorm groups | 5, 8                          | 5, 8                | 5, 8             | 3, 4      |
| step embedding        | 128 (DP) / 256 (LeRobot)         | 64                  | 128              | 8         |
| observation horizon   | T_o = 2                          | k = 10 (the cpu preset's, same inputs as bc) | 10 | 2   |
| prediction horizon    | T_p = 16, T_a = 8 executed       | h = 16, ``--execute n:8`` | 16        | 8         |
| DDPM training steps   | 100, squaredcos_cap_v2           | 100, squaredcos_cap_v2 | 100           | 100       |
| DDIM inference steps  | 10-16 (~0.1 s on an RTX 3080)    | 10 (``--inference-steps``) | 10         | 4         |
| optimiser             | AdamW 1e-4, wd 1e-6, cosine, warm-up 500, EMA | Adam 1e-4 (the project's loop), no EMA | same | Adam 1e-3 |
| epochs                | 3000 (PushT)                     | 10 (the cpu preset's, as bc) | 10      | 1         |
| vision                | ResNet18 per frame, GroupNorm, spatial softmax | small_cnn 32-64-64-64 (GroupNorm, spatial softmax) on the stacked frames | the preset's backbone | small_cnn 8-8 |

With the ``cpu`` preset the network has 1,456,935 parameters (tests/policy/test_kinds.py pins it).
Two levels, not three: on one CPU thread a U-Net call costs about its number of ops (the chunk is
only 16 steps long), and the third level (64-128-256, 4.9 M parameters) took 22 ms a call against
8 ms for 64-128 on the loaded 2-core dev box, i.e. 10 DDIM steps could not hold the 50 ms deadline.
benchmarks/inference_latency.py times the DDIM step counts against it. Measured on the dev box
while two study workers ran (load average 3.3-4.3 on 2 cores, nice 19; bc's cpu preset took
6.6 ms median there against 1.45 ms on the paused machine, docs/results), per planning step:
DDIM 2: 29 ms median / 49 p99 / 107 worst; 4: 57 / 162 / 222; 10 (the default): 106 / 166 / 272;
16: 149 / 208 / 262. So under that load no step count holds 50 ms in the worst case and only
2 steps holds it in the median; scaled by bc's 4.5x load factor, 10 steps would be about 24 ms
median on a free core, which was an estimate. Measured on the quiet box (2026-12-17, every study
stopped, docs/results/README.md#models): DDIM 10 (the default) 37.2 ms median / 41.8 p99 / 43.8
worst, so the default holds the 50 ms deadline there; 16 steps does not (58.7 / 88.4 / 90.5).
With ``--execute n:8`` one step in eight plans.

Other differences, all deliberate: one grayscale camera with a k-frame history stacked as channels
(DP encodes each of its T_o frames separately) and a wrench history instead of the robot's pose;
no EMA of the weights and no LR schedule, because the project has one training loop for every
kind (a later change could add both there); far fewer epochs.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, ClassVar

import torch
from torch import nn

from connector_bc.policy.kinds import BETA_SCHEDULES, PREDICTION_TYPES, DiffusionConfig  # re-exported
from connector_bc.policy.losses import masked_mse, masked_per_dim, per_dim_metrics
from connector_bc.policy.sensor import build_sensor_backbone
from connector_bc.policy.vision import build_vision_backbone

if TYPE_CHECKING:
    from connector_bc.policy.model import PolicyConfig

ACTION_DIM = 6
WRENCH_DIM = 6


# --------------------------------------------------------------------------- U-Net


class StepEmbedding(nn.Module):
    """Sinusoidal embedding of the diffusion step: (B,) -> (B, dim)."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.dim = dim

    def forward(self, t: torch.Tensor) -> torch.Tensor:
        half = self.dim // 2
        freq = torch.exp(torch.arange(half, device=t.device) * -(math.log(10000.0) / max(half - 1, 1)))
        arg = t.to(torch.float32)[:, None] * freq[None]  # (B, half)
        return torch.cat([arg.sin(), arg.cos()], dim=-1)


class Conv1dBlock(nn.Sequential):
    """Conv1d -> GroupNorm -> Mish: (B, C_in, T) -> (B, C_out, T)."""

    def __init__(self, c_in: int, c_out: int, kernel: int, groups: int) -> None:
        super().__init__(nn.Conv1d(c_in, c_out, kernel, padding=kernel // 2), nn.GroupNorm(groups, c_out), nn.Mish())


class ConditionalResidualBlock1D(nn.Module):
    """Two conv blocks, FiLM (per-channel scale and bias from the condition) after the first."""

    def __init__(self, c_in: int, c_out: int, cond_dim: int, kernel: int, groups: int) -> None:
        super().__init__()
        self.block1 = Conv1dBlock(c_in, c_out, kernel, groups)
        self.block2 = Conv1dBlock(c_out, c_out, kernel, groups)
        self.film = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, 2 * c_out))
        self.residual = nn.Conv1d(c_in, c_out, 1) if c_in != c_out else nn.Identity()
        self.c_out = c_out

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        out = self.block1(x)  # (B, C_out, T)
        scale, bias = self.film(cond)[:, :, None].chunk(2, dim=1)  # 2 x (B, C_out, 1)
        out = self.block2(scale * out + bias)
        return out + self.residual(x)


class ConditionalUnet1D(nn.Module):
    """DP's 1D U-Net: ``(x (B, T, 6), t (B,), global_cond (B, G)) -> (B, T, 6)``."""

    def __init__(self, action_dim: int, global_cond_dim: int, cfg: DiffusionConfig) -> None:
        super().__init__()
        e, k, g = cfg.step_embed_dim, cfg.kernel_size, cfg.n_groups
        self.step_encoder = nn.Sequential(StepEmbedding(e), nn.Linear(e, 4 * e), nn.Mish(), nn.Linear(4 * e, e))
        cond_dim = e + global_cond_dim
        dims = (action_dim, *cfg.down_dims)
        pairs = list(zip(dims[:-1], dims[1:]))
        self.down = nn.ModuleList()
        for i, (c_in, c_out) in enumerate(pairs):
            last = i == len(pairs) - 1
            self.down.append(nn.ModuleList([
                ConditionalResidualBlock1D(c_in, c_out, cond_dim, k, g),
                ConditionalResidualBlock1D(c_out, c_out, cond_dim, k, g),
                nn.Conv1d(c_out, c_out, 3, 2, 1) if not last else nn.Identity(),
            ]))  # fmt: skip
        mid = cfg.down_dims[-1]
        self.mid = nn.ModuleList([ConditionalResidualBlock1D(mid, mid, cond_dim, k, g) for _ in range(2)])
        self.up = nn.ModuleList()
        for c_in, c_out in reversed(pairs[1:]):  # one upsampling per downsampling
            self.up.append(nn.ModuleList([
                ConditionalResidualBlock1D(2 * c_out, c_in, cond_dim, k, g),
                ConditionalResidualBlock1D(c_in, c_in, cond_dim, k, g),
                nn.ConvTranspose1d(c_in, c_in, 4, 2, 1),
            ]))  # fmt: skip
        start = cfg.down_dims[0]
        self.final = nn.Sequential(Conv1dBlock(start, start, k, g), nn.Conv1d(start, action_dim, 1))
        self.multiple = 2 ** (len(cfg.down_dims) - 1)

    def forward(self, x: torch.Tensor, t: torch.Tensor, global_cond: torch.Tensor) -> torch.Tensor:
        length = x.shape[1]
        pad = (-length) % self.multiple
        h = nn.functional.pad(x.transpose(1, 2), (0, pad))  # (B, 6, T')
        cond = torch.cat([self.step_encoder(t), global_cond], dim=-1)  # (B, e + G)
        skips = []
        for res1, res2, downsample in self.down:
            h = res2(res1(h, cond), cond)
            skips.append(h)
            h = downsample(h)
        for block in self.mid:
            h = block(h, cond)
        for res1, res2, upsample in self.up:
            h = torch.cat([h, skips.pop()], dim=1)
            h = upsample(res2(res1(h, cond), cond))
        return self.final(h)[:, :, :length].transpose(1, 2)  # (B, T, 6)


# --------------------------------------------------------------------------- policy network


def _schedulers(cfg: DiffusionConfig):
    from diffusers import DDIMScheduler, DDPMScheduler

    train = DDPMScheduler(**cfg.scheduler_kwargs())
    infer = DDIMScheduler(**cfg.scheduler_kwargs())
    return train, infer


class DiffusionNetwork(nn.Module):
    """Observation features -> DDIM-sampled action chunk (see the module docstring)."""

    PARTS: ClassVar[tuple[str, ...]] = ("vision", "sensor", "unet")

    def __init__(self, config: PolicyConfig) -> None:
        super().__init__()
        self.config = config
        c = config.diffusion
        self.vision = build_vision_backbone(config.vision, config.history, config.image_size)
        self.sensor = build_sensor_backbone(config.sensor, config.history, WRENCH_DIM)
        self.feature_dim = self.vision.out_features + self.sensor.out_features
        self.unet = ConditionalUnet1D(ACTION_DIM, self.feature_dim, c)
        self.train_scheduler, self.inference_scheduler = _schedulers(c)
        self._generator: torch.Generator | None = None
        # DP min-max normalises each action axis to [-1, 1] (its LinearNormalizer; LeRobot's MIN_MAX),
        # the range its clipping and noise schedule assume; ours span about +-0.48 of the +-1 action
        # range. The training split's range (fit_action_stats) is saved with the weights.
        self.register_buffer("action_center", torch.zeros(ACTION_DIM))
        self.register_buffer("action_half_range", torch.ones(ACTION_DIM))

    def fit_action_stats(self, actions: torch.Tensor, floor: float = 1e-3) -> None:
        """Set the min-max normalisation from the training split's actions (N, 6); an axis that
        never moves (range below ``floor``, e.g. Tx, Ty) stays as it is."""
        actions = torch.as_tensor(actions, dtype=torch.float32).reshape(-1, ACTION_DIM)
        low, high = actions.min(0).values, actions.max(0).values
        fixed = (high - low) / 2 < floor
        self.action_center.copy_(torch.where(fixed, torch.zeros_like(low), (high + low) / 2))
        self.action_half_range.copy_(torch.where(fixed, torch.ones_like(low), (high - low) / 2))

    def _normalise(self, actions: torch.Tensor) -> torch.Tensor:
        return (actions - self.action_center) / self.action_half_range

    def _denormalise(self, chunk: torch.Tensor) -> torch.Tensor:
        return chunk * self.action_half_range + self.action_center

    def observation_features(self, images: torch.Tensor, wrench: torch.Tensor) -> torch.Tensor:
        return torch.cat([self.vision(images), self.sensor(wrench)], dim=1)  # (B, F)

    def sample(self, cond: torch.Tensor, generator: torch.Generator | None, steps: int | None = None) -> torch.Tensor:
        """DDIM from Gaussian noise: the chunk (B, h, 6) for the features ``cond`` (B, F), in the
        action units."""
        sched = self.inference_scheduler
        sched.set_timesteps(steps or self.config.diffusion.inference_steps, device=cond.device)
        shape = (cond.shape[0], self.config.horizon, ACTION_DIM)
        x = torch.randn(shape, generator=generator, device=cond.device, dtype=cond.dtype)
        for t in sched.timesteps:
            model_out = self.unet(x, t.expand(cond.shape[0]).to(cond.device), cond)
            x = sched.step(model_out, t, x).prev_sample  # eta = 0: deterministic given x_T
        return self._denormalise(x)

    def _inference_generator(self, device: torch.device) -> torch.Generator:
        if self._generator is None or self._generator.device != device:
            self._generator = torch.Generator(device).manual_seed(self.config.diffusion.inference_seed)
        return self._generator

    # ------------------------------------------------------------------ contract

    def forward_with_features(self, images: torch.Tensor, wrench: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(the DDIM-sampled chunk (B, h, 6), its conditioning features (B, F)) from one pass."""
        cond = self.observation_features(images, wrench)
        return self.sample(cond, self._inference_generator(cond.device)), cond

    def forward(self, images: torch.Tensor, wrench: torch.Tensor) -> torch.Tensor:
        """A DDIM-sampled chunk: (B, k, H, W), (B, k, 6) -> (B, h, 6)."""
        return self.forward_with_features(images, wrench)[0]

    def training_loss(self, images: torch.Tensor, wrench: torch.Tensor, target: torch.Tensor,
                      action_mask: torch.Tensor | None) -> tuple[torch.Tensor, dict[str, float]]:
        """Denoising loss: MSE of the predicted noise (or chunk) at a random DDPM step."""
        cond = self.observation_features(images, wrench)
        target = self._normalise(target)
        noise = torch.randn_like(target)
        t = torch.randint(0, self.config.diffusion.train_timesteps, (target.shape[0],), device=target.device)
        noisy = self.train_scheduler.add_noise(target, noise, t)  # (B, h, 6)
        pred = self.unet(noisy, t, cond)
        goal = noise if self.config.diffusion.prediction_type == "epsilon" else target
        per_dim = masked_per_dim((pred - goal) ** 2, action_mask)  # (6,)
        loss = per_dim.mean()
        return loss, per_dim_metrics(per_dim, "denoise_mse")

    def validation_loss(self, images, wrench, target, action_mask) -> tuple[torch.Tensor, dict[str, float]]:
        """The MSE of a DDIM-sampled chunk against the demonstration (fixed noise seed)."""
        cond = self.observation_features(images, wrench)
        generator = torch.Generator(cond.device).manual_seed(self.config.diffusion.inference_seed)
        return masked_mse(self.sample(cond, generator), target, action_mask)

    def reset_sampling(self) -> None:
        """Episode start: the inference noise restarts from ``inference_seed``."""
        self._generator = None

    def set_inference_steps(self, steps: int) -> None:
        """Change the DDIM step count (the config is updated, so a save records it)."""
        import dataclasses

        self.config.diffusion = dataclasses.replace(self.config.diffusion, inference_steps=steps)

    def example_inputs(self, batch: int = 1, device: torch.device | str = "cpu") -> tuple[torch.Tensor, torch.Tensor]:
        c = self.config
        return (torch.zeros(batch, c.history, c.image_size, c.image_size, device=device),
                torch.zeros(batch, c.history, WRENCH_DIM, device=device))


__all__ = ["BETA_SCHEDULES", "ConditionalUnet1D", "DiffusionConfig", "DiffusionNetwork"]
