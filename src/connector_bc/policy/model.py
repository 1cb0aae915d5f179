"""The policy network f_theta and its config (paper §III-A).

``PolicyNetwork(images (B, k, H, W), wrench (B, k, 6)) -> actions (B, h, 6)``: the vision and
sensor features are concatenated into x ``(B, F_vision + F_sensor)`` and the action head maps x to
the h-step chunk. Inputs are z-normalised (see :mod:`connector_bc.policy.runtime`); index 0 of the
history axis is the oldest step, index k - 1 the current one.

:class:`PolicyConfig` defaults are the ``cpu`` preset (see :mod:`connector_bc.policy.presets`).
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Iterator
from dataclasses import dataclass, field

import torch
from torch import nn

from connector_bc.policy.heads import HeadConfig, build_action_head
from connector_bc.policy.sensor import SensorConfig, build_sensor_backbone
from connector_bc.policy.vision import VisionConfig, build_vision_backbone

ACTION_DIM = 6
WRENCH_DIM = 6


@dataclass
class PolicyConfig:
    """Everything needed to rebuild a policy network, plus the training hyperparameters a preset
    recommends (read by the training command)."""

    vision: VisionConfig = field(default_factory=VisionConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    head: HeadConfig = field(default_factory=HeadConfig)
    history: int = 10
    """k: number of past steps (including the current one) the policy sees."""
    horizon: int = 10
    """h: number of future actions predicted per step (only the first is executed)."""
    image_size: int = 96
    """Square grayscale image side, px."""
    lr: float = 1e-3
    """Adam learning rate."""
    batch_size: int = 8
    epochs: int = 10

    def __post_init__(self) -> None:
        if self.history < 1 or self.horizon < 1:
            raise ValueError(f"history and horizon must be >= 1, got k={self.history}, h={self.horizon}")
        if self.image_size < 16:
            raise ValueError(f"image_size must be >= 16 px, got {self.image_size}")
        if self.lr <= 0 or self.batch_size < 1 or self.epochs < 1:
            raise ValueError("lr must be > 0, batch_size and epochs >= 1")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


class PolicyNetwork(nn.Module):
    """Vision backbone + sensor backbone -> concat -> action head."""

    def __init__(self, config: PolicyConfig) -> None:
        super().__init__()
        self.config = config
        self.vision = build_vision_backbone(config.vision, config.history, config.image_size)
        self.sensor = build_sensor_backbone(config.sensor, config.history, WRENCH_DIM)
        self.feature_dim = self.vision.out_features + self.sensor.out_features
        self.head = build_action_head(config.head, self.feature_dim, config.horizon, ACTION_DIM)

    def forward(self, images: torch.Tensor, wrench: torch.Tensor) -> torch.Tensor:
        # images: (B, k, H, W), wrench: (B, k, 6), both z-normalised
        x = torch.cat([self.vision(images), self.sensor(wrench)], dim=1)  # (B, F)
        return self.head(x)  # (B, h, 6)

    def feature_sizes(self) -> dict[str, int]:
        return {
            "vision": self.vision.out_features,
            "sensor": self.sensor.out_features,
            "feature": self.feature_dim,
            "action": self.config.horizon * ACTION_DIM,
        }

    def example_inputs(self, batch: int = 1, device: torch.device | str = "cpu") -> tuple[torch.Tensor, torch.Tensor]:
        c = self.config
        return (
            torch.zeros(batch, c.history, c.image_size, c.image_size, device=device),
            torch.zeros(batch, c.history, WRENCH_DIM, device=device),
        )


def count_parameters(module: nn.Module, trainable_only: bool = False) -> int:
    """Number of parameters (buffers such as ROCKET kernels are not parameters)."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad or not trainable_only)


@contextlib.contextmanager
def meta_parameters() -> Iterator[None]:
    """Create every parameter on the meta device: build huge models for counting, without memory
    or init cost. Buffers stay real. Not thread-safe (patches ``nn.Module.register_parameter``)."""
    original = nn.Module.register_parameter

    def register(self: nn.Module, name: str, param: nn.Parameter | None) -> None:
        original(self, name, param)
        if param is not None and param.device.type != "meta":
            self._parameters[name] = nn.Parameter(param.to("meta"), requires_grad=param.requires_grad)

    nn.Module.register_parameter = register  # type: ignore[method-assign]
    try:
        yield
    finally:
        nn.Module.register_parameter = original  # type: ignore[method-assign]


def build_meta_network(config: PolicyConfig) -> PolicyNetwork:
    """The network with parameters and buffers on the meta device (no pretrained weights)."""
    cfg = dataclasses.replace(config, vision=dataclasses.replace(config.vision, pretrained=None))
    with meta_parameters():
        net = PolicyNetwork(cfg)
    return net.to("meta")


def flops_per_step(network: PolicyNetwork) -> int:
    """FLOPs of one forward pass at batch 1 (torch's FlopCounterMode; works on meta networks)."""
    from torch.utils.flop_counter import FlopCounterMode

    device = next(network.parameters()).device
    was_training = network.training
    network.eval()
    counter = FlopCounterMode(display=False)
    with counter:
        network(*network.example_inputs(1, device))
    network.train(was_training)
    return int(counter.get_total_flops())


__all__ = [
    "ACTION_DIM",
    "WRENCH_DIM",
    "PolicyConfig",
    "PolicyNetwork",
    "build_meta_network",
    "count_parameters",
    "flops_per_step",
    "meta_parameters",
]
