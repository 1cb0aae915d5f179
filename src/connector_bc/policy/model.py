"""The policy network f_theta and its config (paper §III-A).

``PolicyNetwork(images (B, k, H, W), wrench (B, k, 6)) -> actions (B, h, 6)``: the vision and
sensor features are concatenated into x ``(B, F_vision + F_sensor)`` and the action head maps x to
the h-step chunk. Inputs are z-normalised (see :mod:`connector_bc.policy.runtime`); index 0 of the
history axis is the oldest step, index k - 1 the current one.

:class:`PolicyConfig` defaults are the ``cpu`` preset (see :mod:`connector_bc.policy.presets`).

Policy kinds (``PolicyConfig.kind``, ``train --policy``), one network class each in the registry
of kinds (:mod:`connector_bc.policy.kinds`), all with the same contract: ``forward(images, wrench) -> (B, h, 6)`` (the
inference chunk), ``training_loss(images, wrench, target, action_mask) -> (loss, metrics)``,
``validation_loss(...)`` (the MSE of the inference chunk: comparable across kinds),
``reset_sampling()`` (called at every episode start) and ``forward_with_features(images, wrench) ->
(chunk (B, h, 6), x (B, feature_dim))``: the same chunk as ``forward`` together with the feature vector
the kind computes on the way (bc, diffusion: the concatenated vision and sensor features; act: the
wrench token and the mean image token). A residual policy (connector_bc.policy.residual) reads x.

| kind        | network                                        | module                              |
|-------------|------------------------------------------------|-------------------------------------|
| `bc`        | the paper's: backbones -> concat -> action head | here                                |
| `act`       | ACT's CVAE + transformer encoder-decoder        | :mod:`connector_bc.policy.act`       |
| `diffusion` | Diffusion Policy's FiLM 1D conv U-Net           | :mod:`connector_bc.policy.diffusion` |

A ``bc`` config's dict (config.json) has no ``kind``, ``act`` or ``diffusion`` key, so checkpoints
of the paper's network are unchanged; ``act`` and ``diffusion`` configs carry their own section and
no ``head``.
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import ClassVar

import torch
from torch import nn

from connector_bc.data.inputs import PAPER_INPUTS, check_oracle_noise, extra_dim, parse_inputs
from connector_bc.policy.heads import HeadConfig, build_action_head
from connector_bc.policy.kinds import POLICY_KINDS, ACTConfig, DiffusionConfig, network_class
from connector_bc.policy.losses import ACTION_NAMES, masked_mse
from connector_bc.policy.pose_head import PoseHead, action_head_pose, check_pose_head, feeds_action_head, pose_loss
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
    kind: str = "bc"
    """bc (the paper's network) | act | diffusion."""
    act: ACTConfig = field(default_factory=ACTConfig)
    """kind act only: the ACT network (policy/act.py)."""
    diffusion: DiffusionConfig = field(default_factory=DiffusionConfig)
    """kind diffusion only: the Diffusion Policy network (policy/diffusion.py)."""
    inputs: tuple[str, ...] = PAPER_INPUTS
    """What the policy reads (data/inputs.py): the paper's wrench and image, and extras (motion,
    oracle) appended to the wrench as further sensor channels; extras only for kind bc."""
    oracle_noise: tuple[float, float] = (0.0, 0.0)
    """With the oracle input: per-step σ of its (dx, dy), mm, and of its yaw, deg."""
    pose_head: str = "off"
    """off | aux | input | label: a head that estimates the plug's offset from the socket from the vision
    features, trained on hindsight labels (policy/pose_head.py); kind bc only."""
    pose_weight: float = 0.1
    """The pose MSE's weight in the training loss (mm / deg units)."""
    pose_noise: tuple[float, float] = (0.5, 1.0)
    """Mode label: σ of the per-sample noise on the labels the action head trains on, mm and deg."""

    OPTIONAL_KEYS: ClassVar[tuple[str, ...]] = ("kind", "head", "act", "diffusion", "inputs", "oracle_noise",
                                                "pose_head", "pose_weight", "pose_noise")
    """Keys :meth:`to_dict` leaves out where the kind does not use them (a checkpoint may lack them)."""

    def __post_init__(self) -> None:
        if self.kind not in POLICY_KINDS:
            raise ValueError(f"PolicyConfig.kind = {self.kind!r}: known: {', '.join(POLICY_KINDS)}")
        if self.history < 1 or self.horizon < 1:
            raise ValueError(f"history and horizon must be >= 1, got k={self.history}, h={self.horizon}")
        if self.image_size < 16:
            raise ValueError(f"image_size must be >= 16 px, got {self.image_size}")
        if self.lr <= 0 or self.batch_size < 1 or self.epochs < 1:
            raise ValueError("lr must be > 0, batch_size and epochs >= 1")
        self.inputs = parse_inputs(self.inputs)
        self.oracle_noise = check_oracle_noise(self.oracle_noise)
        if extra_dim(self.inputs) and self.kind != "bc":
            raise ValueError(f"--inputs {','.join(self.inputs)}: extra inputs are for --policy bc only, not {self.kind}")
        check_pose_head(self.pose_head, self.pose_weight)
        self.pose_noise = tuple(float(v) for v in self.pose_noise)
        if len(self.pose_noise) != 2 or min(self.pose_noise) < 0:
            raise ValueError(f"PolicyConfig.pose_noise = {self.pose_noise}: expected two sigmas >= 0, mm and deg")
        if self.pose_head != "off" and self.kind != "bc":
            raise ValueError(f"--pose-head {self.pose_head}: for --policy bc only, not {self.kind}")

    def to_dict(self) -> dict:
        """As config.json stores it: a ``bc`` config exactly as before policy kinds existed."""
        d = dataclasses.asdict(self)
        if self.kind == "bc":
            del d["kind"]
        else:
            del d["head"]
        for section in ("act", "diffusion"):
            if self.kind != section:
                del d[section]
        # the paper's inputs leave config.json as it was before extra inputs existed
        if self.inputs == PAPER_INPUTS:
            del d["inputs"]
        if "oracle" not in self.inputs:
            del d["oracle_noise"]
        if self.pose_head == "off":  # the paper's network: config.json as before the pose head
            del d["pose_head"], d["pose_weight"]
        if self.pose_head != "label":  # checkpoints of the other modes stay as they were written
            del d["pose_noise"]
        return d


class PolicyNetwork(nn.Module):
    """Vision backbone + sensor backbone -> concat -> action head."""

    PARTS: ClassVar[tuple[str, ...]] = ("vision", "sensor", "head")

    def __init__(self, config: PolicyConfig) -> None:
        super().__init__()
        self.config = config
        self.vision = build_vision_backbone(config.vision, config.history, config.image_size)
        self.sensor = build_sensor_backbone(config.sensor, config.history, sensor_channels(config))
        self.pose = PoseHead(self.vision.out_features) if config.pose_head != "off" else None
        self.feature_dim = self.vision.out_features + self.sensor.out_features + (3 if feeds_action_head(config.pose_head) else 0)
        self.head = build_action_head(config.head, self.feature_dim, config.horizon, ACTION_DIM)
        self.pose_override: torch.Tensor | None = None
        """A diagnostic only (scripts/pose_source_probe.py): (B, 3) poses, mm / mm / deg, that the
        action head reads in place of the estimate; None on every product path."""

    def features_and_pose(self, images: torch.Tensor, wrench: torch.Tensor, label: torch.Tensor | None = None,
                          label_mask: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor | None]:
        """(x (B, F), the pose head's estimate (B, 3) or None). ``label``: the hindsight labels of a
        training batch, which mode ``label`` feeds the action head in place of the estimate."""
        # images: (B, k, H, W), wrench: (B, k, 6 + extras), both normalised
        vision = self.vision(images)
        parts = [vision, self.sensor(wrench)]
        pose = self.pose(vision) if self.pose is not None else None
        if feeds_action_head(self.config.pose_head):
            # an estimator: the action loss does not bend it (policy/pose_head.py)
            fed = self.pose_override if self.pose_override is not None else pose.detach()
            parts.append(action_head_pose(self.config, fed, label, label_mask))
        return torch.cat(parts, dim=1), pose

    def observation_features(self, images: torch.Tensor, wrench: torch.Tensor) -> torch.Tensor:
        return self.features_and_pose(images, wrench)[0]  # x: (B, F)

    def forward_with_features(self, images: torch.Tensor, wrench: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(chunk (B, h, 6), x (B, F)) from one pass."""
        x = self.observation_features(images, wrench)
        return self.head(x), x

    def forward(self, images: torch.Tensor, wrench: torch.Tensor) -> torch.Tensor:
        return self.forward_with_features(images, wrench)[0]  # (B, h, 6)

    def training_loss(self, images: torch.Tensor, wrench: torch.Tensor, target: torch.Tensor,
                      action_mask: torch.Tensor | None, pose: torch.Tensor | None = None,
                      pose_mask: torch.Tensor | None = None) -> tuple[torch.Tensor, dict[str, float]]:
        """MSE over the horizon (paper eq. 4), masked targets left out; with a pose head and its
        hindsight labels ``pose`` (B, 3), plus ``pose_weight`` x the pose MSE."""
        x, estimate = self.features_and_pose(images, wrench, pose, pose_mask)
        loss, metrics = masked_mse(self.head(x), target, action_mask)  # pred: (B, h, 6)
        if estimate is not None and pose is not None:
            p_loss, p_metrics = pose_loss(estimate, pose, pose_mask)
            loss = loss + self.config.pose_weight * p_loss
            metrics.update(p_metrics)
        return loss, metrics

    def validation_loss(self, images, wrench, target, action_mask, pose=None, pose_mask=None
                        ) -> tuple[torch.Tensor, dict[str, float]]:
        """The action MSE (checkpoint selection, comparable with and without a pose head); the
        pose head's metrics with it."""
        x, estimate = self.features_and_pose(images, wrench)
        loss, metrics = masked_mse(self.head(x), target, action_mask)
        if estimate is not None and pose is not None:
            metrics.update(pose_loss(estimate, pose, pose_mask)[1])
        return loss, metrics

    def reset_sampling(self) -> None:
        """Deterministic network: nothing to reset."""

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
            torch.zeros(batch, c.history, sensor_channels(c), device=device),
        )


def sensor_channels(config: PolicyConfig) -> int:
    """The wrench's 6 channels plus the extra inputs' (data/inputs.py)."""
    return WRENCH_DIM + extra_dim(config.inputs)


def build_network(config: PolicyConfig) -> nn.Module:
    """The network of ``config.kind``, freshly initialised (``bc``: exactly ``PolicyNetwork(config)``)."""
    return network_class(config.kind)(config)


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
        net = build_network(cfg)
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
    "ACTION_NAMES",
    "POLICY_KINDS",
    "build_network",
    "network_class",
    "WRENCH_DIM",
    "sensor_channels",
    "PolicyConfig",
    "PolicyNetwork",
    "build_meta_network",
    "count_parameters",
    "flops_per_step",
    "meta_parameters",
]
