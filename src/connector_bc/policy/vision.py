"""Vision backbones: the 25 torchvision classifiers of the paper's Table I, a small CPU CNN, and
five small torchvision classifiers for the CPU subset of Table I (``in_table1=False``).

Every backbone maps the k stacked, z-normalised grayscale frames ``(B, k, H, W)`` to a feature
vector ``(B, F)``; ``out_features`` is F.

Torchvision image models (paper §III-A): the classifier's last ``Linear`` is replaced by
``Identity`` (F is read from its ``in_features``) and the first convolution is rebuilt with k input
channels. Video models (``r3d_18``, ``mc3_18``, ``r2plus1d_18``, ``swin3d_t``) instead take the k
frames as their time axis, ``(B, 1, k, H, W)``, so their stem is rebuilt with **one** input channel.
The paper's Table I cannot tell 1 from 3 input channels for the video models (the difference is at
most 0.04 M, below its rounding); one channel is the faithful reading of "grayscale frames as time".
The image models' k-channel stem is confirmed by ViT-B/32, whose 32x32 patch conv is large enough
to show it: 89.3 M with k = 5 channels (paper 89.3), versus 87.7 M with 3.

Pretrained weights come from torchvision's Weights enums (``pretrained="DEFAULT"`` or a member name
such as ``"IMAGENET1K_V2"``) and the torch hub cache (``$TORCH_HOME/hub/checkpoints``). Nothing is
downloaded implicitly: when the file is not cached, :class:`PretrainedWeightsNotFoundError` says
where to put it. A stem adapted from a pretrained RGB stem is initialised with the mean of the RGB
filters, replicated over the new input channels.

``small_cnn`` (the ``cpu`` preset) is a plain stride-2 3x3 conv stack with a configurable readout:
``spatial_softmax`` (default; expected (x, y) keypoint per channel, sub-pixel and position-aware,
because global average pooling threw away the plug's yaw in the feasibility probe), ``flatten``
(the whole final map) or ``gap`` (global average pooling, for comparison). ``strides`` can set a
conv's stride to 1, so that the readout sees a finer map (6 px at 96 px input with the default
four stride-2 convs, 24 px with 2-2-1-1); issue 13's ``supervised`` probe found that the finer map
did not read D's yaw better, so no preset uses it.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar, Literal
from urllib.parse import urlparse

import torch
from torch import nn

Readout = Literal["spatial_softmax", "flatten", "gap"]
READOUTS: tuple[str, ...] = ("spatial_softmax", "flatten", "gap")


class PretrainedWeightsNotFoundError(FileNotFoundError):
    """Requested pretrained weights are not in the local torch hub cache."""


@dataclass(frozen=True)
class VisionSpec:
    """How one registered backbone is built and adapted."""

    kind: Literal["image", "video", "custom"]
    stem: str = ""  # dotted path of the first convolution (torchvision models)
    classifier: str = ""  # dotted path of the final Linear, replaced by Identity
    patch: int = 1  # image_size must be a multiple of this (ViT patch size)
    build: Callable[[VisionConfig, int, int], VisionBackbone] | None = None  # custom builders
    pooled_features: int = 0
    """For a classifier without a final Linear (SqueezeNet's is a 1x1 conv): the channels it sees;
    the classifier is replaced by global average pooling instead of Identity."""
    in_table1: bool = True
    """One of the paper's 25 Table I backbones (False: the CPU subset's small models, issue 15)."""
    weights: tuple[str, ...] = ()
    """A custom backbone's own pretrained weights (``pretrained`` values), where it has any."""


@dataclass
class VisionConfig:
    """The vision backbone."""

    name: str = "small_cnn"
    """Registered backbone name (torchvision name or ``small_cnn``)."""
    pretrained: str | None = None
    """Torchvision Weights member (``DEFAULT``, ``IMAGENET1K_V1``, ...); None = random init."""
    channels: tuple[int, ...] = (32, 64, 64, 64)
    """small_cnn only: output channels of each 3x3 conv."""
    strides: tuple[int, ...] | None = None
    """small_cnn only: the stride (1 or 2) of each conv; None = 2 for every conv. A stride of 1
    in the last convs keeps a finer map for the readout (the module docstring)."""
    readout: Readout = "spatial_softmax"
    """small_cnn only: spatial_softmax | flatten | gap."""
    stem_init: Literal["reinit", "rgb_mean"] = "reinit"
    """efficientnet_lite0: the first conv for k grayscale frames, re-initialised (the paper) or the
    pretrained RGB filters' mean over k, scaled by 3 / k (policy/lite0.py)."""

    frozen: bool = False
    """efficientnet_lite0 only: the network (ImageNet's, or its random init as a control) is not
    trained; each frame's features are computed once and a per-frame projection is trained
    (policy/lite0.py)."""

    OPTIONAL_KEYS: ClassVar[tuple[str, ...]] = ("strides", "stem_init", "frozen")
    """Keys a checkpoint written before they existed may lack (policy/checkpoint.py)."""

    def __post_init__(self) -> None:
        self.channels = tuple(int(c) for c in self.channels)
        spec = vision_spec(self.name)
        if self.readout not in READOUTS:
            raise ValueError(f"unknown readout {self.readout!r}; known: {', '.join(READOUTS)}")
        if not self.channels or min(self.channels) < 1:
            raise ValueError(f"channels must be a non-empty tuple of positive ints, got {self.channels}")
        if self.strides is not None:
            self.strides = tuple(int(s) for s in self.strides)
            if len(self.strides) != len(self.channels) or not set(self.strides) <= {1, 2}:
                raise ValueError(f"strides must give 1 or 2 for each of the {len(self.channels)} convs, got {self.strides}")
        if self.pretrained is not None and spec.kind == "custom" and self.pretrained not in spec.weights:
            raise ValueError(f"{self.name!r} has no pretrained weights {self.pretrained!r}; "
                             + (f"known: {', '.join(spec.weights)}" if spec.weights else "set pretrained=None"))
        if self.stem_init not in ("reinit", "rgb_mean"):
            raise ValueError(f"unknown stem_init {self.stem_init!r}; known: reinit, rgb_mean")
        if self.frozen and self.name != "efficientnet_lite0":
            raise ValueError(f"frozen: only efficientnet_lite0 can be frozen (policy/lite0.py), not {self.name}")


def _build_torchvision(cfg: VisionConfig, frames: int, image_size: int) -> VisionBackbone:
    return TorchvisionBackbone(cfg, frames, image_size)


def _build_small_cnn(cfg: VisionConfig, frames: int, image_size: int) -> VisionBackbone:
    return SmallCNN(frames, cfg.channels, cfg.readout, image_size, cfg.strides)


def _build_lite0(cfg: VisionConfig, frames: int, image_size: int) -> VisionBackbone:
    if cfg.frozen:
        from connector_bc.policy.lite0 import Lite0FrozenBackbone

        return Lite0FrozenBackbone(frames, pretrained=cfg.pretrained is not None)
    return Lite0Backbone(cfg, frames)


_REGNET = dict(stem="stem.0", classifier="fc")
_RESNET = dict(stem="conv1", classifier="fc")
_DENSENET = dict(stem="features.conv0", classifier="classifier")
_EFFNET = dict(stem="features.0.0", classifier="classifier.1")
_VIDEO_RESNET = dict(stem="stem.0", classifier="fc")

VISION_BACKBONES: dict[str, VisionSpec] = {
    **{
        f"regnet_{v}_{s}": VisionSpec("image", **_REGNET)
        for v in ("x", "y")
        for s in ("1_6gf", "3_2gf", "8gf", "16gf", "32gf")
    },
    "densenet121": VisionSpec("image", **_DENSENET),
    "densenet169": VisionSpec("image", **_DENSENET),
    "densenet201": VisionSpec("image", **_DENSENET),
    "efficientnet_v2_s": VisionSpec("image", **_EFFNET),
    "efficientnet_v2_m": VisionSpec("image", **_EFFNET),
    "resnet18": VisionSpec("image", **_RESNET),
    "resnet34": VisionSpec("image", **_RESNET),
    "resnet50": VisionSpec("image", **_RESNET),
    "vit_b_32": VisionSpec("image", stem="conv_proj", classifier="heads.head", patch=32),
    "swin_t": VisionSpec("image", stem="features.0.0", classifier="head"),
    "convnext_tiny": VisionSpec("image", stem="features.0.0", classifier="classifier.2"),
    "r3d_18": VisionSpec("video", **_VIDEO_RESNET),
    "mc3_18": VisionSpec("video", **_VIDEO_RESNET),
    "r2plus1d_18": VisionSpec("video", **_VIDEO_RESNET),
    "swin3d_t": VisionSpec("video", stem="patch_embed.proj", classifier="head"),
    "small_cnn": VisionSpec("custom", build=_build_small_cnn),
    # Not in the paper's Table I: the one ImageNet checkpoint that installs offline (issue 38)
    "efficientnet_lite0": VisionSpec("custom", build=_build_lite0, in_table1=False, weights=("IMAGENET",)),
    # The CPU Table I subset (issue 15): the lowest-FLOP torchvision classifiers of other families.
    "mobilenet_v3_small": VisionSpec("image", stem="features.0.0", classifier="classifier.3", in_table1=False),
    "shufflenet_v2_x0_5": VisionSpec("image", stem="conv1.0", classifier="fc", in_table1=False),
    "squeezenet1_1": VisionSpec("image", stem="features.0", classifier="classifier", pooled_features=512,
                                in_table1=False),
    "mnasnet0_5": VisionSpec("image", stem="layers.0", classifier="classifier.1", in_table1=False),
    "regnet_x_400mf": VisionSpec("image", **_REGNET, in_table1=False),
}
"""name -> spec. The 25 torchvision names of Table I, ``small_cnn``, and five small torchvision
models for the CPU subset of Table I."""

TORCHVISION_BACKBONES: tuple[str, ...] = tuple(n for n, s in VISION_BACKBONES.items()
                                               if s.kind != "custom" and s.in_table1)
"""The paper's 25 Table I backbones, in its order."""


def vision_spec(name: str) -> VisionSpec:
    try:
        return VISION_BACKBONES[name]
    except KeyError:
        raise ValueError(f"unknown vision backbone {name!r}; known: {', '.join(VISION_BACKBONES)}") from None


def build_vision_backbone(cfg: VisionConfig, frames: int, image_size: int) -> VisionBackbone:
    """Build the backbone for ``frames`` (= k) stacked frames of ``image_size`` px."""
    spec = vision_spec(cfg.name)
    if image_size % spec.patch:
        raise ValueError(f"{cfg.name} needs image_size divisible by {spec.patch}, got {image_size}")
    return (spec.build or _build_torchvision)(cfg, frames, image_size)


class VisionBackbone(nn.Module):
    """Base: ``forward(images (B, k, H, W)) -> (B, out_features)``."""

    out_features: int


# --------------------------------------------------------------------------- torchvision


def resolve_weights(name: str, pretrained: str):
    """The torchvision Weights enum member for ``name``; unknown members list the known ones."""
    from torchvision.models import get_model_weights

    enum = get_model_weights(name)
    try:
        return enum[pretrained]
    except KeyError:
        known = ", ".join(enum.__members__)
        raise ValueError(f"unknown weights {pretrained!r} for {name}; known: {known}") from None


def cached_weights_path(weights) -> Path:
    """Where torch hub caches ``weights`` (``$TORCH_HOME/hub/checkpoints/<file>``)."""
    return Path(torch.hub.get_dir()) / "checkpoints" / os.path.basename(urlparse(weights.url).path)


def _require_cached(name: str, weights) -> None:
    path = cached_weights_path(weights)
    if not path.is_file():
        raise PretrainedWeightsNotFoundError(
            f"pretrained weights {weights} for {name} are not cached and are never downloaded "
            f"implicitly. Download {weights.url} and put it at {path} "
            f"(the cache is $TORCH_HOME/hub/checkpoints; TORCH_HOME is "
            f"{os.environ.get('TORCH_HOME', 'unset, default ~/.cache/torch')}), "
            f"or set pretrained=None."
        )


def adapt_stem(model: nn.Module, path: str, in_channels: int, from_rgb_mean: bool) -> nn.Module:
    """Replace the conv at ``path`` with one taking ``in_channels``; returns the new conv.

    With ``from_rgb_mean`` the new filters are the mean of the old filters over their input
    channels (the RGB filters of a pretrained stem), replicated to ``in_channels``.
    """
    old = model.get_submodule(path)
    if not isinstance(old, (nn.Conv2d, nn.Conv3d)):
        raise TypeError(f"{path} is {type(old).__name__}, expected a convolution")
    new = type(old)(
        in_channels,
        old.out_channels,
        kernel_size=old.kernel_size,
        stride=old.stride,
        padding=old.padding,
        dilation=old.dilation,
        groups=old.groups,
        bias=old.bias is not None,
        padding_mode=old.padding_mode,
        device=old.weight.device,
        dtype=old.weight.dtype,
    )
    if from_rgb_mean:
        with torch.no_grad():
            mean = old.weight.mean(dim=1, keepdim=True)  # (out, 1, *kernel)
            new.weight.copy_(mean.expand_as(new.weight))
            if old.bias is not None:
                new.bias.copy_(old.bias)
    _set_submodule(model, path, new)
    return new


def _set_submodule(model: nn.Module, path: str, module: nn.Module) -> None:
    parent_path, _, leaf = path.rpartition(".")
    parent = model.get_submodule(parent_path) if parent_path else model
    setattr(parent, leaf, module)


class TorchvisionBackbone(VisionBackbone):
    """A torchvision classifier without its classifier, stem adapted to the stacked frames."""

    def __init__(self, cfg: VisionConfig, frames: int, image_size: int) -> None:
        super().__init__()
        from torchvision.models import get_model

        spec = vision_spec(cfg.name)
        kwargs: dict = {}
        if spec.patch > 1:  # ViT's positional embedding depends on the image size
            kwargs["image_size"] = image_size
        weights = None
        if cfg.pretrained is not None:
            weights = resolve_weights(cfg.name, cfg.pretrained)
            _require_cached(cfg.name, weights)
        net = get_model(cfg.name, weights=weights, **kwargs)
        head = net.get_submodule(spec.classifier)
        if spec.pooled_features:  # the model flattens what its classifier returns: pooled features
            self.out_features = spec.pooled_features
            _set_submodule(net, spec.classifier, nn.AdaptiveAvgPool2d(1))
        elif not isinstance(head, nn.Linear):
            raise TypeError(f"{cfg.name}.{spec.classifier} is {type(head).__name__}, expected Linear")
        else:
            self.out_features = head.in_features
            _set_submodule(net, spec.classifier, nn.Identity())
        self.video = spec.kind == "video"
        adapt_stem(net, spec.stem, 1 if self.video else frames, from_rgb_mean=weights is not None)
        self.net = net

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        # images: (B, k, H, W) -> video models see (B, 1, T=k, H, W)
        x = images.unsqueeze(1) if self.video else images
        return self.net(x)  # (B, F)


class Lite0Backbone(VisionBackbone):
    """timm's EfficientNet-Lite0, ImageNet weights from their PyPI package (policy/lite0.py), the
    classifier removed: global-average-pooled 1280 features."""

    def __init__(self, cfg: VisionConfig, frames: int) -> None:
        super().__init__()
        import timm

        from connector_bc.policy.lite0 import adapt_lite0_stem, pretrained_lite0

        net = pretrained_lite0() if cfg.pretrained else timm.create_model("efficientnet_lite0", pretrained=False)
        adapt_lite0_stem(net, frames, cfg.stem_init if cfg.pretrained else "reinit")
        net.reset_classifier(0)
        self.out_features = net.num_features
        self.net = net

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.net(images)  # (B, k, H, W) -> (B, 1280)


# --------------------------------------------------------------------------- small CNN


class SpatialSoftmax(nn.Module):
    """Expected image coordinates of each channel's softmax: (B, C, H, W) -> (B, 2C) in [-1, 1]."""

    def __init__(self, height: int, width: int) -> None:
        super().__init__()
        ys, xs = torch.meshgrid(torch.linspace(-1, 1, height), torch.linspace(-1, 1, width), indexing="ij")
        self.register_buffer("pos", torch.stack([xs.flatten(), ys.flatten()], dim=1), persistent=False)  # (HW, 2)
        self.log_temperature = nn.Parameter(torch.zeros(()))

    def forward(self, feat: torch.Tensor) -> torch.Tensor:
        b, c = feat.shape[:2]
        attn = torch.softmax(feat.flatten(2) / self.log_temperature.exp(), dim=-1)  # (B, C, HW)
        return (attn @ self.pos).reshape(b, 2 * c)  # (B, C, 2) -> (B, 2C)


class SmallCNN(VisionBackbone):
    """3x3 convs (stride 2 unless ``strides`` says 1) + GroupNorm + ReLU, then the chosen readout."""

    def __init__(self, frames: int, channels: tuple[int, ...], readout: str, image_size: int,
                 strides: tuple[int, ...] | None = None) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        prev, size = frames, image_size
        for c, stride in zip(channels, strides or (2,) * len(channels), strict=True):
            layers += [nn.Conv2d(prev, c, 3, stride=stride, padding=1), nn.GroupNorm(math.gcd(8, c), c), nn.ReLU()]
            prev, size = c, (size - 1) // stride + 1
        self.convs = nn.Sequential(*layers)
        self.readout_name = readout
        if readout == "spatial_softmax":
            self.readout: nn.Module = SpatialSoftmax(size, size)
            self.out_features = 2 * prev
        elif readout == "flatten":
            self.readout = nn.Flatten()
            self.out_features = prev * size * size
        else:
            self.readout = nn.Sequential(nn.AdaptiveAvgPool2d(1), nn.Flatten())
            self.out_features = prev

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        # channels-last input: a forward + backward is 1.21x as fast on one CPU thread at the cpu
        # preset's batch of 8 (benchmarks/train_step_speed.py, quiet dev VM); inference is
        # unchanged, and the weights keep the default layout (safetensors stores contiguous tensors only).
        images = images.contiguous(memory_format=torch.channels_last)
        return self.readout(self.convs(images))  # (B, k, H, W) -> (B, C', h', w') -> (B, F)


__all__ = [
    "READOUTS",
    "TORCHVISION_BACKBONES",
    "VISION_BACKBONES",
    "PretrainedWeightsNotFoundError",
    "SmallCNN",
    "SpatialSoftmax",
    "TorchvisionBackbone",
    "VisionBackbone",
    "VisionConfig",
    "VisionSpec",
    "adapt_stem",
    "build_vision_backbone",
    "cached_weights_path",
    "resolve_weights",
    "vision_spec",
]
