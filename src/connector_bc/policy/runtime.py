"""The policy runtime: normalisation + history buffer + network (LeRobot-style contract).

:class:`BCPolicy` is a Controller (docs/ARCHITECTURE.md): ``reset()``, then
``select_action(obs, info=None)`` once per 20 Hz step, with ``obs = {"image": uint8 (H, W),
"wrench": float32 (6,)}`` raw (N, N.m). It z-normalises the observation, appends it to a k-step
history (oldest first), predicts the h x 6 chunk and returns its **first** action, clipped to
[-1, 1] (receding horizon: it re-plans every step, as the paper does). ``info`` is read only by a
policy with extra inputs (data/inputs.py: ``motion`` from ``info["tcp_pose"]``, relative to the
episode's first step; ``oracle`` from ``info["privileged"]``, with its per-step noise drawn from a
generator seeded per episode); they join the wrench history as further channels.

History masking at the start of an episode: the paper masks the missing steps with zeros,
``w_{t<0} = 0, I_{t<0} = 0``. Here the missing entries are zero **after normalisation** (i.e. the
training mean), for images and wrenches alike, the same value the sampler pads with, so that a
padded step carries no signal in the space the network sees. A raw zero would be an extreme input
after z-normalisation (torques are ~1e-3 N.m).

The network is the one of ``config.kind`` (policy/model.py: bc, the paper's; act; diffusion); each
kind owns its loss, and ``reset()`` also restarts a sampling network's noise (diffusion).

Training: ``forward(batch) -> (loss, metrics)``, the kind's loss (bc: the MSE over the horizon,
paper eq. 4; act: L1 + beta KL; diffusion: the denoising MSE), and ``validation_loss(batch)``, the
MSE of the chunk a rollout executes (checkpoint selection), both on the sampler
layout (docs/ARCHITECTURE.md; images normalised float32, or raw uint8 which it normalises), ignoring ``action.mask == False`` targets and zeroing
``observation.mask == False`` inputs. The batch is never mutated.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch import nn

from connector_bc.data import inputs as extra_inputs
from connector_bc.data.normalization import NormStats
from connector_bc.policy.losses import ACTION_NAMES
from connector_bc.policy.model import ACTION_DIM, WRENCH_DIM, PolicyConfig, PolicyNetwork, build_network, sensor_channels

OBS_IMAGES = "observation.images"  # (B, k, H, W) float32, z-normalised
OBS_WRENCH = "observation.wrench"  # (B, k, 6) float32, z-normalised
OBS_MASK = "observation.mask"  # (B, k) bool, True where the step is real
ACTION = "action"  # (B, h, 6) float32 in [-1, 1]
ACTION_MASK = "action.mask"  # (B, h) bool, True where the target is real
POSE = "pose"  # (B, 3) float32: hindsight pose labels, mm / mm / deg (a pose head's target)
POSE_MASK = "pose.mask"  # (B,) bool, True where the label is real


def as_norm_stats(stats: object) -> NormStats:
    """NormStats from itself or from its ``to_dict()`` mapping (as stored in config.json)."""
    if isinstance(stats, NormStats):
        return stats
    if isinstance(stats, dict):
        return NormStats.from_dict(stats)
    raise TypeError(f"cannot make NormStats from {type(stats).__name__}")


class BCPolicy(nn.Module):
    """Config + normalisation statistics + the network of ``config.kind`` (bc: :class:`PolicyNetwork`;
    act, diffusion: policy/act.py, policy/diffusion.py), with the history buffer."""

    def __init__(self, config: PolicyConfig, stats: object | None = None, network: nn.Module | None = None) -> None:
        """``stats``: a NormStats or its dict; None = identity wrench stats, image 127.5 / 127.5."""
        super().__init__()
        self.config = config
        self.stats = NormStats() if stats is None else as_norm_stats(stats)
        self.network = network if network is not None else build_network(config)
        self.register_buffer("wrench_mean", torch.as_tensor(self.stats.wrench_mean, dtype=torch.float32), persistent=False)
        self.register_buffer("wrench_std", torch.as_tensor(self.stats.wrench_std, dtype=torch.float32), persistent=False)
        self._images: torch.Tensor | None = None  # (k, H, W) normalised history, oldest first
        self._wrench: torch.Tensor | None = None  # (k, 6 + extras)
        self._episodes = 0
        self.reset()

    @property
    def device(self) -> torch.device:
        return self.wrench_mean.device

    # ------------------------------------------------------------------ normalisation

    def normalize_images(self, images: np.ndarray | torch.Tensor) -> torch.Tensor:
        """uint8 pixels (..., H, W) -> z-normalised float32 on the policy's device."""
        x = torch.as_tensor(images, device=self.device).to(torch.float32)
        return (x - self.stats.image_mean) / self.stats.image_std

    def normalize_wrench(self, wrench: np.ndarray | torch.Tensor) -> torch.Tensor:
        """Raw wrench (..., 6) in N / N.m -> z-normalised float32."""
        x = torch.as_tensor(wrench, device=self.device).to(torch.float32)
        return (x - self.wrench_mean) / self.wrench_std

    # ------------------------------------------------------------------ rollout

    def reset(self) -> None:
        """Clear the history: every step is 'missing' (zero in the normalised space)."""
        c = self.config
        self._images = torch.zeros(c.history, c.image_size, c.image_size, device=self.device)
        self._wrench = torch.zeros(c.history, sensor_channels(c), device=self.device)
        self._origin: np.ndarray | None = None  # the episode's first TCP pose (motion input)
        self._noise_rng = np.random.default_rng([0x0AC1E, self._episodes])  # the oracle's per-step noise
        self._episodes += 1
        self.network.reset_sampling()

    def _check_obs(self, image: np.ndarray, wrench: np.ndarray, lead: tuple[int, ...]) -> None:
        s = self.config.image_size
        if tuple(image.shape) != (*lead, s, s):
            raise ValueError(f"image shape {tuple(image.shape)}, expected {(*lead, s, s)} (image_size={s})")
        if tuple(wrench.shape) != (*lead, WRENCH_DIM):
            raise ValueError(f"wrench shape {tuple(wrench.shape)}, expected {(*lead, WRENCH_DIM)}")

    @torch.inference_mode()
    def select_action(self, obs: dict, info: dict | None = None) -> np.ndarray:
        """One control step: append ``obs`` to the history, return the first action (6,) float32."""
        self.observe(obs, info)
        return clip_finite(self.plan()[0])

    @torch.inference_mode()
    def observe(self, obs: dict, info: dict | None = None) -> None:
        """Append one raw observation to the k-step history (without running the network): chunk
        execution modes observe every step and plan only some (policy/execution.py). ``info`` is
        needed only with extra inputs."""
        image, wrench = np.asarray(obs["image"]), np.asarray(obs["wrench"], np.float32)
        self._check_obs(image, wrench, ())
        if self._images.device != self.device:  # moved with .to() since the last reset
            self._images, self._wrench = self._images.to(self.device), self._wrench.to(self.device)
        self._images = torch.cat([self._images[1:], self.normalize_images(image)[None]])  # (k, H, W)
        sensor = self.normalize_wrench(wrench)
        if extra_inputs.extra_dim(self.config.inputs):
            sensor = torch.cat([sensor, self._extra_channels(info)])
        self._wrench = torch.cat([self._wrench[1:], sensor[None]])  # (k, 6 + extras)

    def _extra_channels(self, info: dict | None) -> torch.Tensor:
        raw = extra_inputs.from_info(self.config.inputs, info, "BCPolicy.select_action")
        if raw["tcp_pose"] is not None and self._origin is None:
            self._origin = raw["tcp_pose"]  # the episode's first step: motion counts from here
        extra = extra_inputs.extra_channels(self.config.inputs, tcp_pose=raw["tcp_pose"], origin=self._origin,
                                            relative_pose=raw["relative_pose"], noise=self.config.oracle_noise,
                                            rng=self._noise_rng)
        return torch.as_tensor(extra, device=self.device)

    @torch.inference_mode()
    def plan(self) -> np.ndarray:
        """The unclipped chunk (h, 6) float32 for the current history."""
        return self._run(self._images[None], self._wrench[None])[0].cpu().numpy().astype(np.float32)

    @torch.inference_mode()
    def plan_with_features(self) -> tuple[np.ndarray, np.ndarray]:
        """The unclipped chunk (h, 6) and the network's feature vector x (F,) for the current
        history, from one forward pass (``forward_with_features``; a residual policy reads x)."""
        chunk, x = self._run(self._images[None], self._wrench[None], with_features=True)
        return chunk[0].cpu().numpy().astype(np.float32), x[0].cpu().numpy().astype(np.float32)

    @torch.inference_mode()
    def predict_action_chunk(self, obs_history: dict) -> np.ndarray:
        """The unclipped chunk (h, 6) for a raw history ``{"image": uint8 (k, H, W), "wrench": (k, 6)}``,
        oldest first (also batched: (B, k, ...) -> (B, h, 6)). Does not touch the rollout history."""
        if extra_inputs.extra_dim(self.config.inputs):
            raise ValueError(f"predict_action_chunk: the policy reads --inputs {','.join(self.config.inputs)}; "
                             "feed it step by step with select_action(obs, info)")
        image, wrench = np.asarray(obs_history["image"]), np.asarray(obs_history["wrench"], np.float32)
        batched = image.ndim == 4
        lead = (image.shape[0], self.config.history) if batched else (self.config.history,)
        self._check_obs(image, wrench, lead)
        images, wrenches = self.normalize_images(image), self.normalize_wrench(wrench)
        if not batched:
            images, wrenches = images[None], wrenches[None]
        chunk = self._run(images, wrenches)  # (B, h, 6)
        chunk = chunk if batched else chunk[0]
        return chunk.cpu().numpy().astype(np.float32)

    # ------------------------------------------------------------------ training

    def _inputs(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        images, wrench = batch[OBS_IMAGES], batch[OBS_WRENCH]
        if images.dtype == torch.uint8:  # raw pixels are accepted too (ARCHITECTURE: uint8 or normalised)
            images = self.normalize_images(images)
        if OBS_MASK in batch:  # missing history steps -> 0 in the normalised space
            keep = batch[OBS_MASK].to(images.dtype)  # (B, k)
            if images.ndim == 4:  # (B, k, 1280) are a frozen backbone's cached features: the cache
                images = images * keep[:, :, None, None]  # gives a missing step the zero frame's own
            wrench = wrench * keep[:, :, None]
        return images, wrench

    def forward(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """The kind's training loss on a normalised batch (bc: the MSE over the horizon); returns
        (loss, metrics)."""
        images, wrench = self._inputs(batch)
        return self.network.training_loss(images, wrench, batch[ACTION], batch.get(ACTION_MASK), **self._pose_labels(batch))

    def validation_loss(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """The MSE of the chunk the rollout would execute (bc: the training loss itself; act: z = 0;
        diffusion: DDIM from a fixed seed), for checkpoint selection."""
        images, wrench = self._inputs(batch)
        return self.network.validation_loss(images, wrench, batch[ACTION], batch.get(ACTION_MASK),
                                            **self._pose_labels(batch))

    def pose_estimate(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """The pose head's (B, 3) estimate, mm / mm / deg, on a sampler batch (policy/pose_head.py)."""
        if getattr(self.network, "pose", None) is None:
            raise ValueError("pose_estimate: this policy has no pose head (trained without --pose-head)")
        return self.network.features_and_pose(*self._inputs(batch))[1]

    def _pose_labels(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor | None]:
        """A pose head's targets, for the kinds that have one (bc with --pose-head)."""
        if self.config.pose_head == "off" or POSE not in batch:
            return {}
        return {"pose": batch[POSE], "pose_mask": batch.get(POSE_MASK)}

    # ------------------------------------------------------------------ persistence

    def save(self, directory: str | Path) -> Path:
        from connector_bc.policy.checkpoint import save_checkpoint

        return save_checkpoint(directory, self.config, self.stats.to_dict(), self.network)

    @classmethod
    def load(cls, directory: str | Path, device: torch.device | str = "cpu") -> BCPolicy:
        """Load from a checkpoint directory alone (see :mod:`connector_bc.policy.checkpoint`)."""
        from connector_bc.policy.checkpoint import CheckpointError, load_network

        config, stats, network = load_network(directory)
        try:
            norm = as_norm_stats(stats)
        except (TypeError, ValueError) as err:
            raise CheckpointError(f"{directory}: normalization statistics are invalid: {err}") from err
        return cls(config, norm, network).to(device)

    def _run(self, images: torch.Tensor, wrench: torch.Tensor, with_features: bool = False):
        """The network in eval mode (restoring the caller's mode): (B, k, H, W), (B, k, 6) -> (B, h, 6),
        or with ``with_features`` the pair (chunk (B, h, 6), x (B, F))."""
        was_training = self.network.training
        self.network.eval()
        try:
            return self.network.forward_with_features(images, wrench) if with_features else self.network(images, wrench)
        finally:
            self.network.train(was_training)


def clip_finite(action: np.ndarray) -> np.ndarray:
    """Clip to [-1, 1], but hand a non-finite action on as it is: clipping would turn inf into a
    full-scale push, and the run loop stops a non-finite action (``invalid_action``)."""
    action = np.asarray(action, dtype=np.float32)
    return action.clip(-1.0, 1.0) if np.all(np.isfinite(action)) else action


def load_policy(path: str | Path, device: torch.device | str = "cpu") -> BCPolicy:
    """A :class:`BCPolicy` from a checkpoint directory or a training run holding one (``best/``
    first; see :func:`connector_bc.policy.checkpoint.resolve_checkpoint`)."""
    from connector_bc.policy.checkpoint import resolve_checkpoint

    return BCPolicy.load(resolve_checkpoint(path), device)


__all__ = [
    "load_policy",
    "ACTION",
    "ACTION_MASK",
    "ACTION_NAMES",
    "OBS_IMAGES",
    "OBS_MASK",
    "OBS_WRENCH",
    "ACTION_DIM",
    "BCPolicy",
    "NormStats",
]
