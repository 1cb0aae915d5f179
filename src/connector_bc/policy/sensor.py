"""Sensor backbones for the k x 6 wrench history (paper §III-A).

Every backbone maps the z-normalised wrench history ``(B, k, 6)`` (oldest first) to ``(B, F)``.

| name          | layers (exactly as the paper states them)                          | F    |
|---------------|--------------------------------------------------------------------|------|
| `feedforward` | flatten k*6 -> 128 -> 128 -> 64, ReLU after each                    | 64   |
| `lstm`        | LSTM(6, 128, 3 layers), last layer's final hidden state            | 128  |
| `cnn1d`       | Conv1d 64x5, 128x5, 64x3 ("same" padding, ReLU), adaptive avg pool | 64   |
| `rocket`      | 512 fixed random kernels -> 1024 features (PPV, max) -> Linear 128 | 128  |

With regnet_x_3_2gf and the feedforward head these give the paper's Table II exactly
(14,637,468 / 14,955,100 / 14,672,604 / 14,752,476).

ROCKET (Dempster et al. 2020), written in torch so it runs batched on any device. Multivariate
channels are handled as in sktime's multivariate ROCKET: each kernel reads a random subset of the 6
channels (size ``floor(2 ** U(0, log2(7)))``), its weights ~ N(0, 1) centred per channel (length-1
kernels are not centred, which would zero them), bias ~ U(-1, 1), dilation
``floor(2 ** U(0, log2(max_dilation + 1)))`` (so 1 or 2), length drawn from {1, 3, 5}, and padding
``(length - 1) * dilation // 2`` with probability 1/2 (always when the dilated kernel is longer
than k). Each kernel gives two features, PPV (fraction of positive outputs) and max, interleaved
``[ppv_0, max_0, ppv_1, ...]``. The kernels are buffers drawn from ``rocket_seed`` with NumPy and
saved in the checkpoint; only the final Linear(1024, 128) is trained.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn



@dataclass
class SensorConfig:
    """The sensor (wrench-history) backbone."""

    name: str = "feedforward"
    """feedforward | lstm | cnn1d | rocket."""
    rocket_kernels: int = 512
    """rocket only: number of random kernels (features = 2x this)."""
    rocket_lengths: tuple[int, ...] = (1, 3, 5)
    """rocket only: candidate kernel lengths."""
    rocket_max_dilation: int = 2
    """rocket only: largest dilation."""
    rocket_seed: int = 0
    """rocket only: seed of the kernels (they are also saved in the checkpoint)."""

    def __post_init__(self) -> None:
        self.rocket_lengths = tuple(int(v) for v in self.rocket_lengths)
        sensor_builder(self.name)
        if self.rocket_kernels < 1 or self.rocket_max_dilation < 1:
            raise ValueError("rocket_kernels and rocket_max_dilation must be >= 1")
        if not self.rocket_lengths or min(self.rocket_lengths) < 1 or any(v % 2 == 0 for v in self.rocket_lengths):
            raise ValueError(f"rocket_lengths must be odd positive ints, got {self.rocket_lengths}")


class SensorBackbone(nn.Module):
    """Base: ``forward(wrench (B, k, C)) -> (B, out_features)``."""

    out_features: int


class FeedforwardSensor(SensorBackbone):
    def __init__(self, history: int, channels: int) -> None:
        super().__init__()
        dims = (history * channels, 128, 128, 64)
        layers: list[nn.Module] = [nn.Flatten()]
        for a, b in zip(dims[:-1], dims[1:]):
            layers += [nn.Linear(a, b), nn.ReLU()]
        self.net = nn.Sequential(*layers)
        self.out_features = dims[-1]

    def forward(self, wrench: torch.Tensor) -> torch.Tensor:
        return self.net(wrench)  # (B, k, C) -> (B, k*C) -> (B, 64)


class LSTMSensor(SensorBackbone):
    def __init__(self, history: int, channels: int) -> None:
        super().__init__()
        self.lstm = nn.LSTM(channels, 128, num_layers=3, batch_first=True)
        self.out_features = 128

    def forward(self, wrench: torch.Tensor) -> torch.Tensor:
        _, (h_n, _) = self.lstm(wrench)  # h_n: (layers, B, 128)
        return h_n[-1]  # (B, 128)


class CNN1dSensor(SensorBackbone):
    def __init__(self, history: int, channels: int) -> None:
        super().__init__()
        self.net = nn.Sequential(
            nn.Conv1d(channels, 64, 5, padding=2), nn.ReLU(),
            nn.Conv1d(64, 128, 5, padding=2), nn.ReLU(),
            nn.Conv1d(128, 64, 3, padding=1), nn.ReLU(),
            nn.AdaptiveAvgPool1d(1), nn.Flatten(),
        )  # fmt: skip
        self.out_features = 64

    def forward(self, wrench: torch.Tensor) -> torch.Tensor:
        return self.net(wrench.transpose(1, 2))  # (B, C, k) -> (B, 64)


@dataclass(frozen=True)
class RocketKernels:
    """NumPy description of the random kernels (the buffers of :class:`RocketTransform`)."""

    weights: np.ndarray  # (K, C, Lmax) float32, zero outside the kernel's channels and length
    lengths: np.ndarray  # (K,) int64
    biases: np.ndarray  # (K,) float32
    dilations: np.ndarray  # (K,) int64
    paddings: np.ndarray  # (K,) int64


def generate_rocket_kernels(
    num_kernels: int, channels: int, history: int, lengths: tuple[int, ...], max_dilation: int, seed: int
) -> RocketKernels:
    """Draw ROCKET kernels for a ``channels`` x ``history`` series (see the module docstring)."""
    rng = np.random.default_rng(seed)
    lmax = max(lengths)
    weights = np.zeros((num_kernels, channels, lmax), np.float32)
    ker_len = rng.choice(np.asarray(lengths, np.int64), num_kernels)
    biases = rng.uniform(-1.0, 1.0, num_kernels).astype(np.float32)
    dilations = np.floor(2.0 ** rng.uniform(0.0, np.log2(max_dilation + 1), num_kernels)).astype(np.int64)
    dilations = np.minimum(dilations, max_dilation)
    paddings = np.zeros(num_kernels, np.int64)
    for i in range(num_kernels):
        n_ch = int(2 ** rng.uniform(0.0, np.log2(channels + 1)))
        n_ch = min(max(n_ch, 1), channels)
        chans = rng.choice(channels, n_ch, replace=False)
        length = int(ker_len[i])
        w = rng.normal(0.0, 1.0, (n_ch, length))
        if length > 1:
            w -= w.mean(axis=1, keepdims=True)
        weights[i, chans, :length] = w
        span = (length - 1) * int(dilations[i]) + 1
        if span > history or rng.integers(2) == 1:
            paddings[i] = (length - 1) * int(dilations[i]) // 2
    return RocketKernels(weights, ker_len, biases, dilations, paddings)


class RocketTransform(nn.Module):
    """Fixed random-kernel transform: (B, k, C) -> (B, 2K) as [ppv_0, max_0, ppv_1, max_1, ...]."""

    def __init__(self, kernels: RocketKernels) -> None:
        super().__init__()
        self.register_buffer("weights", torch.from_numpy(kernels.weights.copy()))
        self.register_buffer("lengths", torch.from_numpy(kernels.lengths.copy()))
        self.register_buffer("biases", torch.from_numpy(kernels.biases.copy()))
        self.register_buffer("dilations", torch.from_numpy(kernels.dilations.copy()))
        self.register_buffer("paddings", torch.from_numpy(kernels.paddings.copy()))
        self._groups = self._make_groups(kernels.lengths, kernels.dilations, kernels.paddings)

    @staticmethod
    def _make_groups(lengths, dilations, paddings) -> list[tuple[int, int, int, list[int]]]:
        """Kernels sharing (length, dilation, padding) run as one conv1d."""
        groups: dict[tuple[int, int, int], list[int]] = {}
        for i, key in enumerate(zip(np.asarray(lengths).tolist(), np.asarray(dilations).tolist(), np.asarray(paddings).tolist())):
            groups.setdefault(key, []).append(i)
        return [(length, d, p, idx) for (length, d, p), idx in sorted(groups.items())]

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs) -> None:
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)
        self._groups = self._make_groups(self.lengths.cpu(), self.dilations.cpu(), self.paddings.cpu())
        self._order = None
        self._indices = None

    _order: torch.Tensor | None = None
    _indices: dict | None = None

    def _index(self, idx: tuple[int, ...], device: torch.device) -> torch.Tensor:
        """Cached index tensor of one kernel group on ``device``."""
        if self._indices is None:
            self._indices = {}
        key = (idx, device)
        if key not in self._indices:
            self._indices[key] = torch.as_tensor(idx, device=device)
        return self._indices[key]

    def forward(self, wrench: torch.Tensor) -> torch.Tensor:
        x = wrench.transpose(1, 2)  # (B, C, k)
        b, k = x.shape[0], self.weights.shape[0]
        feats, order = [], []
        for length, dilation, padding, idx in self._groups:
            sel = self._index(tuple(idx), x.device)
            w = self.weights.index_select(0, sel)[:, :, :length]  # (n, C, length)
            out = nn.functional.conv1d(x, w, self.biases.index_select(0, sel), padding=padding, dilation=dilation)
            feats += [(out > 0).to(x.dtype).mean(-1), out.amax(-1)]  # 2 x (B, n)
            order += idx
        ppv = torch.cat(feats[0::2], dim=1)  # (B, K) in group order
        mx = torch.cat(feats[1::2], dim=1)
        if self._order is None or self._order.device != x.device:
            inv = torch.empty(k, dtype=torch.long)
            inv[torch.as_tensor(order)] = torch.arange(k)
            self._order = inv.to(x.device)
        ppv, mx = ppv.index_select(1, self._order), mx.index_select(1, self._order)  # kernel order
        return torch.stack([ppv, mx], dim=2).reshape(b, 2 * k)  # (B, 2K)


class RocketSensor(SensorBackbone):
    def __init__(self, history: int, channels: int, cfg: SensorConfig) -> None:
        super().__init__()
        kernels = generate_rocket_kernels(
            cfg.rocket_kernels, channels, history, cfg.rocket_lengths, cfg.rocket_max_dilation, cfg.rocket_seed
        )
        self.transform = RocketTransform(kernels)
        self.proj = nn.Linear(2 * cfg.rocket_kernels, 128)
        self.out_features = 128

    def forward(self, wrench: torch.Tensor) -> torch.Tensor:
        return self.proj(self.transform(wrench))  # (B, 2K) -> (B, 128)


SENSOR_BACKBONES: dict[str, Callable[[SensorConfig, int, int], SensorBackbone]] = {
    "feedforward": lambda cfg, k, c: FeedforwardSensor(k, c),
    "lstm": lambda cfg, k, c: LSTMSensor(k, c),
    "cnn1d": lambda cfg, k, c: CNN1dSensor(k, c),
    "rocket": lambda cfg, k, c: RocketSensor(k, c, cfg),
}
"""name -> builder(cfg, history, channels)."""


def sensor_builder(name: str) -> Callable[[SensorConfig, int, int], SensorBackbone]:
    try:
        return SENSOR_BACKBONES[name]
    except KeyError:
        raise ValueError(f"unknown sensor backbone {name!r}; known: {', '.join(SENSOR_BACKBONES)}") from None


def build_sensor_backbone(cfg: SensorConfig, history: int, channels: int = 6) -> SensorBackbone:
    return sensor_builder(cfg.name)(cfg, history, channels)


__all__ = [
    "SENSOR_BACKBONES",
    "CNN1dSensor",
    "FeedforwardSensor",
    "LSTMSensor",
    "RocketKernels",
    "RocketSensor",
    "RocketTransform",
    "SensorBackbone",
    "SensorConfig",
    "build_sensor_backbone",
    "generate_rocket_kernels",
]
