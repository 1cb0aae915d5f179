"""ACT, Action Chunking with Transformers (Zhao et al. 2023, ALOHA), on the project's inputs.

``ACTNetwork(images (B, k, H, W), wrench (B, k, 6)) -> (B, h, 6)``, the ``act`` policy kind
(``train --policy act``). A conditional VAE over the h-step action chunk:

- **Observation tokens.** The wrench history goes through the project's sensor backbone
  (policy/sensor.py) to one token. The image history goes through the project's vision backbone
  (policy/vision.py) in one of two ways (``image_encoder``):
  ``stacked`` (default): the k frames stacked as channels, as the paper's network sees them, one
  feature vector -> one token; ``per_frame``: ACT's way, each frame through the small CNN's conv
  stack (``small_cnn`` only, one input channel) to a spatial feature map, a 1x1 conv to d, one
  token per cell and frame (k x s x s tokens) with a fixed 2D sinusoidal position plus a learned
  per-frame embedding.
- **CVAE encoder** (training only): [CLS, wrench token, image summary token (the mean of the image
  tokens), h action tokens] + fixed 1D sinusoidal positions -> transformer encoder -> CLS output ->
  (mu, log sigma^2) of z (``latent_dim``). Padded actions past an episode's end are masked out of its
  attention.
- **Decoder side**: [z token, wrench token, image tokens] + positions -> transformer encoder
  (``encoder_layers``) -> memory; h learned queries -> transformer decoder (``decoder_layers``) ->
  Linear(d, 6) per step.
- **Loss**: L1 over the chunk (masked like the paper's MSE) + ``kl_weight`` x KL(q(z | chunk, obs)
  || N(0, I)), KL summed over z's dimensions and averaged over the batch, as ACT. At inference
  z = 0 (the prior's mean).
- **Standardised actions**, as ACT (its dataset's norm_stats) and LeRobot (MEAN_STD): the CVAE
  encoder reads and the decoder predicts (a - mean) / std per axis, with the training split's
  statistics (:meth:`ACTNetwork.fit_action_stats`, saved as buffers with the weights); the chunk
  it returns is in the action units (our actions have std 0.12-0.16 per force axis).

Sizes (``cpu`` preset, the kind's default; presets.py) against ACT's (its paper and code):

| setting                  | ACT                   | here (`cpu`)       | `paper` preset | `tiny` |
|--------------------------|-----------------------|--------------------|----------------|--------|
| d (hidden)               | 512                   | 128                | 512            | 16     |
| heads                    | 8                     | 4                  | 8              | 2      |
| feed-forward             | 3200                  | 512                | 3200           | 32     |
| encoder / decoder layers | 4 / 7 (only the first used, a known bug; LeRobot: 1) | 2 / 1 | 4 / 1 | 1 / 1 |
| CVAE encoder layers      | 4                     | 2                  | 4              | 1      |
| latent z                 | 32                    | 32                 | 32             | 4      |
| KL weight beta           | 10                    | 10                 | 10             | 10     |
| chunk h                  | 100 at 50 Hz (2 s)    | 20 at 20 Hz (1 s)  | 40 (2 s)       | 4      |
| lr (batch 8)             | 1e-5, AdamW, wd 1e-4  | 1e-4, Adam         | 1e-5, Adam     | 1e-3   |
| epochs                   | 2000-5000 (50 demos)  | 10 (the cpu preset's, as bc) | 10   | 1      |
| image encoder            | ResNet18 per camera, layer4 map | stacked small_cnn (or per_frame) | the preset's backbone | small_cnn 8-8 |
| ensembling m             | 0.01                  | 0.01 (``--execute ensemble``) | 0.01 | 0.01 |

With the ``cpu`` preset (small_cnn 32-64-64-64, k = 10, h = 20) the network has 1,228,135
parameters (1,218,630 with ``per_frame``; tests/policy/test_kinds.py pins the first).

Other differences from ACT, all deliberate: one grayscale camera with a k-frame history and a
wrench history instead of four RGB cameras and joint positions; positions are added once to the
input tokens (DETR and ACT add them in every attention layer); the image features are the
project's backbones, not an ImageNet ResNet18 (pretrained weights are never downloaded); Adam at a
higher lr because the study trains 10 epochs, not thousands; no separate backbone lr; the CVAE's
observation input is the wrench and image tokens (ACT gives it the joint positions only), detached:
the KL trains the CVAE encoder, never the shared backbones (undetached, it flattened the image and
wrench tokens until the decoder predicted the mean chunk whatever the observation: val MSE 0.0135
against the mean chunk's 0.0132, 0/30 on the car door, docs/results/policies).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, ClassVar

import torch
from torch import nn

from connector_bc.policy.kinds import IMAGE_ENCODERS, ACTConfig  # re-exported; defined with the registry of kinds
from connector_bc.policy.losses import masked_mse, masked_per_dim, per_dim_metrics
from connector_bc.policy.sensor import build_sensor_backbone
from connector_bc.policy.vision import SmallCNN, build_vision_backbone

if TYPE_CHECKING:
    from connector_bc.policy.model import PolicyConfig

ACTION_DIM = 6
WRENCH_DIM = 6


def sinusoid(n: int, dim: int) -> torch.Tensor:
    """Fixed 1D sinusoidal positions (n, dim) (Vaswani et al.)."""
    pos = torch.arange(n, dtype=torch.float32)[:, None]
    freq = torch.exp(torch.arange(0, dim, 2, dtype=torch.float32) * (-math.log(10000.0) / dim))  # (dim/2,)
    out = torch.zeros(n, dim)
    out[:, 0::2] = torch.sin(pos * freq)
    out[:, 1::2] = torch.cos(pos * freq[: dim // 2])
    return out


def sinusoid_2d(size: int, dim: int) -> torch.Tensor:
    """Fixed 2D sinusoidal positions of a size x size map, row-major: (size*size, dim), half y, half x."""
    one = sinusoid(size, dim // 2)  # (s, d/2)
    y = one[:, None, :].expand(size, size, dim // 2)
    x = one[None, :, :].expand(size, size, dim // 2)
    return torch.cat([y, x], dim=-1).reshape(size * size, dim)


def _encoder(d: int, cfg: ACTConfig, layers: int) -> nn.TransformerEncoder:
    layer = nn.TransformerEncoderLayer(d, cfg.heads, cfg.dim_feedforward, cfg.dropout, batch_first=True)
    return nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)


class ACTNetwork(nn.Module):
    """CVAE over the action chunk with a transformer encoder-decoder (see the module docstring)."""

    PARTS: ClassVar[tuple[str, ...]] = ("vision", "sensor", "encoder", "decoder", "cvae")

    def __init__(self, config: PolicyConfig) -> None:
        super().__init__()
        self.config = config
        a, d, k, h = config.act, config.act.dim, config.history, config.horizon
        self.sensor = build_sensor_backbone(config.sensor, k, WRENCH_DIM)
        self.sensor_proj = nn.Linear(self.sensor.out_features, d)
        if a.image_encoder == "stacked":
            self.vision = build_vision_backbone(config.vision, k, config.image_size)
            self.vision_proj: nn.Module = nn.Linear(self.vision.out_features, d)
            image_tokens = 1
        else:
            if config.vision.name != "small_cnn":
                raise ValueError(f"ACTConfig.image_encoder = 'per_frame' needs vision small_cnn, got "
                                 f"{config.vision.name!r} (use image_encoder = 'stacked')")
            cnn = SmallCNN(1, config.vision.channels, "gap", config.image_size)
            self.vision = cnn.convs  # (B*k, 1, H, W) -> (B*k, C, s, s)
            size = config.image_size
            for _ in config.vision.channels:
                size = (size - 1) // 2 + 1
            self.vision_proj = nn.Conv2d(config.vision.channels[-1], d, 1)
            self.frame_embed = nn.Parameter(torch.randn(k, 1, d) * 0.02)  # (k, 1, d)
            self.register_buffer("image_pos", sinusoid_2d(size, d), persistent=False)  # (s*s, d)
            image_tokens = k * size * size
        self.latent_proj = nn.Linear(a.latent_dim, d)
        self.token_pos = nn.Parameter(torch.randn(2, d) * 0.02)  # z and wrench tokens
        self.image_tokens = image_tokens
        self.feature_dim = 2 * d  # forward_with_features: wrench token + mean image token
        self.encoder = _encoder(d, a, a.encoder_layers)
        dec_layer = nn.TransformerDecoderLayer(d, a.heads, a.dim_feedforward, a.dropout, batch_first=True)
        self.decoder = nn.TransformerDecoder(dec_layer, a.decoder_layers, norm=nn.LayerNorm(d))
        self.queries = nn.Parameter(torch.randn(h, d) * 0.02)  # (h, d)
        self.action_out = nn.Linear(d, ACTION_DIM)
        # CVAE encoder q(z | chunk, observation): training only
        self.cls = nn.Parameter(torch.randn(1, 1, d) * 0.02)
        self.action_in = nn.Linear(ACTION_DIM, d)
        self.cvae = _encoder(d, a, a.cvae_layers)
        self.register_buffer("cvae_pos", sinusoid(3 + h, d), persistent=False)  # (3 + h, d)
        self.latent_out = nn.Linear(d, 2 * a.latent_dim)
        # ACT's beta is set for actions standardised to mean 0, std 1 (its dataset's norm_stats, and
        # LeRobot's MEAN_STD for ACT); ours are in the action units (std 0.12-0.16 per force axis
        # on the car door). The CVAE works in standardised actions, with the training split's
        # statistics (fit_action_stats) saved with the weights.
        self.register_buffer("action_mean", torch.zeros(ACTION_DIM))
        self.register_buffer("action_std", torch.ones(ACTION_DIM))

    # ------------------------------------------------------------------ pieces

    def fit_action_stats(self, actions: torch.Tensor, floor: float = 1e-3) -> None:
        """Set the standardisation from the training split's actions (N, 6); an axis that never
        moves (std below ``floor``, e.g. Tx, Ty) keeps std 1."""
        actions = torch.as_tensor(actions, dtype=torch.float32).reshape(-1, ACTION_DIM)
        std = actions.std(0)
        self.action_mean.copy_(actions.mean(0))
        self.action_std.copy_(torch.where(std < floor, torch.ones_like(std), std))

    def _standardise(self, actions: torch.Tensor) -> torch.Tensor:
        return (actions - self.action_mean) / self.action_std

    def _observation(self, images: torch.Tensor, wrench: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(wrench token (B, 1, d), image tokens (B, n, d) with their positions)."""
        w = self.sensor_proj(self.sensor(wrench))[:, None]  # (B, 1, d)
        if self.config.act.image_encoder == "stacked":
            img = self.vision_proj(self.vision(images))[:, None]  # (B, 1, d)
            return w, img
        b, k, hh, ww = images.shape
        feat = self.vision_proj(self.vision(images.reshape(b * k, 1, hh, ww)))  # (B*k, d, s, s)
        feat = feat.flatten(2).transpose(1, 2).reshape(b, k, -1, feat.shape[1])  # (B, k, s*s, d)
        feat = feat + self.image_pos + self.frame_embed  # positions in space and time
        return w, feat.reshape(b, -1, feat.shape[-1])  # (B, k*s*s, d)

    def _decode(self, z: torch.Tensor, w: torch.Tensor, img: torch.Tensor) -> torch.Tensor:
        zt = self.latent_proj(z)[:, None]  # (B, 1, d)
        fixed = torch.cat([zt, w], dim=1) + self.token_pos  # (B, 2, d)
        memory = self.encoder(torch.cat([fixed, img], dim=1))  # (B, 2 + n, d)
        tgt = self.queries.unsqueeze(0).expand(z.shape[0], -1, -1)  # (B, h, d)
        return self.action_out(self.decoder(tgt, memory))  # (B, h, 6), standardised

    def posterior(self, w: torch.Tensor, img: torch.Tensor, actions: torch.Tensor,
                  action_mask: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
        """(mu, log sigma^2) of q(z | chunk, observation), each (B, latent); ``actions`` standardised."""
        b = actions.shape[0]
        tokens = torch.cat([self.cls.expand(b, -1, -1), w, img.mean(1, keepdim=True), self.action_in(actions)], 1)
        tokens = tokens + self.cvae_pos  # (B, 3 + h, d)
        pad = None
        if action_mask is not None:  # True = ignored by attention
            real = torch.ones(b, 3, dtype=torch.bool, device=actions.device)
            pad = ~torch.cat([real, action_mask.to(torch.bool)], dim=1)  # (B, 3 + h)
        out = self.cvae(tokens, src_key_padding_mask=pad)[:, 0]  # (B, d)
        mu, logvar = self.latent_out(out).chunk(2, dim=-1)
        return mu, logvar

    # ------------------------------------------------------------------ contract

    def forward_with_features(self, images: torch.Tensor, wrench: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(the chunk at z = 0 (B, h, 6), x (B, 2d)): x is the wrench token beside the mean image
        token, the observation summary the CVAE encoder reads too."""
        w, img = self._observation(images, wrench)
        z = torch.zeros(images.shape[0], self.config.act.latent_dim, device=images.device, dtype=images.dtype)
        chunk = self._decode(z, w, img) * self.action_std + self.action_mean
        return chunk, torch.cat([w[:, 0], img.mean(1)], dim=1)

    def forward(self, images: torch.Tensor, wrench: torch.Tensor) -> torch.Tensor:
        """The chunk at z = 0: (B, k, H, W), (B, k, 6) -> (B, h, 6)."""
        return self.forward_with_features(images, wrench)[0]

    def training_loss(self, images: torch.Tensor, wrench: torch.Tensor, target: torch.Tensor,
                      action_mask: torch.Tensor | None) -> tuple[torch.Tensor, dict[str, float]]:
        """L1 + beta * KL with z drawn from the posterior (reparameterised)."""
        w, img = self._observation(images, wrench)
        target = self._standardise(target)
        # the CVAE encoder reads the observation tokens but sends no gradient into them: ACT's encoder
        # sees only the joint positions, through its own projection, so its KL never reaches the
        # image backbone. Ours shares the tokens, and undetached the KL pressure flattened them
        # until the decoder predicted the mean chunk whatever the observation (docs/results/policies)
        mu, logvar = self.posterior(w.detach(), img.detach(), target, action_mask)
        z = mu + torch.exp(0.5 * logvar) * torch.randn_like(mu)
        pred = self._decode(z, w, img)  # (B, h, 6), standardised
        l1_dim = masked_per_dim((pred - target).abs(), action_mask)  # (6,), in standardised actions
        kl = (-0.5 * (1 + logvar - mu.pow(2) - logvar.exp())).sum(-1).mean()
        loss = l1_dim.mean() + self.config.act.kl_weight * kl
        metrics = per_dim_metrics(l1_dim, "l1") | {"kl": float(kl.detach()), "loss": float(loss.detach())}
        return loss, metrics

    def validation_loss(self, images, wrench, target, action_mask) -> tuple[torch.Tensor, dict[str, float]]:
        """The MSE of the z = 0 chunk (what the rollout executes; comparable with bc's)."""
        return masked_mse(self(images, wrench), target, action_mask)

    def reset_sampling(self) -> None:
        """Deterministic at inference (z = 0): nothing to reset."""

    def example_inputs(self, batch: int = 1, device: torch.device | str = "cpu") -> tuple[torch.Tensor, torch.Tensor]:
        c = self.config
        return (torch.zeros(batch, c.history, c.image_size, c.image_size, device=device),
                torch.zeros(batch, c.history, WRENCH_DIM, device=device))


__all__ = ["IMAGE_ENCODERS", "ACTConfig", "ACTNetwork", "sinusoid", "sinusoid_2d"]
