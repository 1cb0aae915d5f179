"""Action heads: the feature vector x ``(B, F)`` -> the action chunk ``(B, h, 6)`` (paper §III-A).

| name                  | structure                                                              |
|-----------------------|------------------------------------------------------------------------|
| `feedforward`         | F -> 256 -> 128 (ReLU) -> h*6                                          |
| `transformer_encoder` | Linear(F, d1); replicate over h + learned temporal embedding E (h, d1); |
|                       | TransformerEncoder(L=2, 4 heads, width d2 = d1 = 128); Linear(128, 6)   |
|                       | shared over the h steps                                                |
| `transformer_full`    | Linear(F, d3 = 64) as a length-1 source; h learned queries (h, 64) as   |
|                       | the decoder input; nn.Transformer(2 + 2 layers, 4 heads); Linear(64, 6) |

Choices the paper leaves open (documented here, defaults of :class:`HeadConfig`):

- d1 = d2 = 128 (the paper's d2; no extra projection between them).
- ``dim_feedforward = 512`` (4 x width) in both transformers; torch's default 2048 would put both
  ~5.5 % above the paper. Post-norm layers (torch default), ReLU, dropout 0.1, no final encoder
  norm in ``transformer_encoder``; ``nn.Transformer``'s own final encoder and decoder norms in
  ``transformer_full``.
- With regnet_x_3_2gf, k = h = 10 and the feedforward sensor this gives 14,858,086 parameters for
  ``transformer_encoder`` (paper 14,830,950, +0.18 %) and 14,757,670 for ``transformer_full``
  (paper 14,748,966, +0.06 %). A search over widths, feed-forward sizes, final norms and shared vs
  per-step output layers found no natural setting that reproduces either number exactly.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch import nn


@dataclass
class HeadConfig:
    """The action head."""

    name: str = "feedforward"
    """feedforward | transformer_encoder | transformer_full."""
    hidden: tuple[int, ...] = (256, 128)
    """feedforward only: hidden layer sizes."""
    encoder_width: int = 128
    """transformer_encoder: d1 = d2."""
    full_width: int = 64
    """transformer_full: d3."""
    layers: int = 2
    """transformer heads: L (encoder) / encoder and decoder layers (full)."""
    heads: int = 4
    """transformer heads: attention heads."""
    dim_feedforward: int = 512
    """transformer heads: feed-forward width inside each layer."""
    dropout: float = 0.1
    """transformer heads: dropout."""

    def __post_init__(self) -> None:
        self.hidden = tuple(int(v) for v in self.hidden)
        head_builder(self.name)
        for width in (self.encoder_width, self.full_width):
            if width % self.heads:
                raise ValueError(f"transformer width {width} must be divisible by heads={self.heads}")
        if min(self.hidden, default=1) < 1 or self.layers < 1 or self.dim_feedforward < 1:
            raise ValueError("hidden, layers and dim_feedforward must be positive")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {self.dropout}")


class ActionHead(nn.Module):
    """Base: ``forward(x (B, F)) -> (B, h, action_dim)``."""


class FeedforwardHead(ActionHead):
    def __init__(self, cfg: HeadConfig, in_features: int, horizon: int, action_dim: int) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        prev = in_features
        for width in cfg.hidden:
            layers += [nn.Linear(prev, width), nn.ReLU()]
            prev = width
        layers.append(nn.Linear(prev, horizon * action_dim))
        self.net = nn.Sequential(*layers)
        self.horizon, self.action_dim = horizon, action_dim

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x).view(-1, self.horizon, self.action_dim)  # (B, h*6) -> (B, h, 6)


class TransformerEncoderHead(ActionHead):
    def __init__(self, cfg: HeadConfig, in_features: int, horizon: int, action_dim: int) -> None:
        super().__init__()
        d = cfg.encoder_width
        self.proj = nn.Linear(in_features, d)
        self.temporal = nn.Parameter(torch.randn(horizon, d) * 0.02)  # E: (h, d1)
        layer = nn.TransformerEncoderLayer(d, cfg.heads, cfg.dim_feedforward, cfg.dropout, batch_first=True)
        self.encoder = nn.TransformerEncoder(layer, cfg.layers, enable_nested_tensor=False)
        self.out = nn.Linear(d, action_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        z = self.proj(x)  # (B, d1)
        tokens = z.unsqueeze(1) + self.temporal  # (B, h, d1)
        return self.out(self.encoder(tokens))  # (B, h, d2) -> (B, h, 6)


class TransformerFullHead(ActionHead):
    def __init__(self, cfg: HeadConfig, in_features: int, horizon: int, action_dim: int) -> None:
        super().__init__()
        d = cfg.full_width
        self.proj = nn.Linear(in_features, d)
        self.queries = nn.Parameter(torch.randn(horizon, d) * 0.02)  # Q: (h, d3)
        self.transformer = nn.Transformer(
            d, cfg.heads, cfg.layers, cfg.layers, cfg.dim_feedforward, cfg.dropout, batch_first=True
        )
        self.out = nn.Linear(d, action_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        src = self.proj(x).unsqueeze(1)  # S: (B, 1, d3)
        tgt = self.queries.unsqueeze(0).expand(x.shape[0], -1, -1)  # (B, h, d3)
        return self.out(self.transformer(src, tgt))  # (B, h, d3) -> (B, h, 6)


ACTION_HEADS: dict[str, Callable[[HeadConfig, int, int, int], ActionHead]] = {
    "feedforward": FeedforwardHead,
    "transformer_encoder": TransformerEncoderHead,
    "transformer_full": TransformerFullHead,
}
"""name -> class(cfg, in_features, horizon, action_dim)."""


def head_builder(name: str) -> Callable[[HeadConfig, int, int, int], ActionHead]:
    try:
        return ACTION_HEADS[name]
    except KeyError:
        raise ValueError(f"unknown action head {name!r}; known: {', '.join(ACTION_HEADS)}") from None


def build_action_head(cfg: HeadConfig, in_features: int, horizon: int, action_dim: int = 6) -> ActionHead:
    return head_builder(cfg.name)(cfg, in_features, horizon, action_dim)


__all__ = [
    "ACTION_HEADS",
    "ActionHead",
    "FeedforwardHead",
    "HeadConfig",
    "TransformerEncoderHead",
    "TransformerFullHead",
    "build_action_head",
]
