"""A pose head on the vision features: BC's own estimate of where the socket is (``train --pose-head``).

The error budget (issue 36) found that BC's camera features do not carry the plug's offset from
the mouth precisely enough: given that offset as an input (the ``oracle`` rows) BC gains 30-42
points, which no robot can give. This head learns the offset from the camera, with the hindsight
labels a real UR has after each successful demo (data/hindsight.py), so that it runs through
`robot run`. It reads the vision backbone's feature vector of the k stacked frames and predicts the
current step's (dx, dy, dyaw) in mm, mm, deg.

| mode | what the head does | what the action head reads |
|---|---|---|
| ``off`` | nothing (the paper's network; a checkpoint without the head) | vision + sensor features |
| ``aux`` | an auxiliary loss only: it shapes the vision features to encode the pose | vision + sensor features |
| ``input`` | the same loss, and its estimate, detached, joins the features: a learned stand-in for the oracle input | vision + sensor features + the estimate (3) |
| ``label`` | as ``input`` at run time; in training the action head reads the hindsight label plus per-sample noise of ``pose_noise`` (0.5 mm, 1°) instead of the estimate | vision + sensor features + label or estimate (3) |

Why ``label`` (issue 37): in ``input`` mode the action head trains on the head's estimates of the
frames it was trained on, which are more precise than its estimates anywhere else, so it learns
to trust a precision it does not have on new poses. ``label`` trains the action head as the
budget's ``oracle 0.5mm/1deg`` row is trained (77 % on the car door, 75 % on D, seed 0) and runs
it on the estimate: the difference from that row is what the estimate's own errors cost.

In ``input`` mode the estimate is detached, so the action loss cannot bend it away from the pose:
it stays an estimator, and the action head learns to act on an estimate, as the oracle rows act on
the truth. On the training demos the estimate is more accurate than on new poses (it has seen
them); the validation RMSE in the run log says how far it sees where it has not.

The loss is ``action MSE + pose_weight * pose MSE``, the pose in mm / deg (the labels span a few
units). The default 0.1 was set before any run, not tuned. Measured on the car door (cpu preset,
seed 0, issue 37): the validation action MSE ended at 0.0086 and the pose MSE near 1 (RMSE dx 0.26
mm, dy 1.33 mm, yaw 1.06°), so the weighted pose term was about ten times the action term: the
vision features serve the pose first. Checkpoint selection stays on the action MSE.
"""

from __future__ import annotations

import torch
from torch import nn

from connector_bc.data.hindsight import POSE_DIM

POSE_HEAD_MODES: tuple[str, ...] = ("off", "aux", "input", "label")
POSE_NAMES: tuple[str, ...] = ("dx_mm", "dy_mm", "dyaw_deg")


def check_pose_head(mode: str, weight: float) -> None:
    if mode not in POSE_HEAD_MODES:
        raise ValueError(f"--pose-head {mode}: known: {', '.join(POSE_HEAD_MODES)}")
    if not weight > 0:
        raise ValueError(f"--pose-weight {weight}: must be > 0")


def feeds_action_head(mode: str) -> bool:
    """Whether the action head reads a pose (modes input and label)."""
    return mode in ("input", "label")


def action_head_pose(config, estimate: torch.Tensor, label: torch.Tensor | None,
                     label_mask: torch.Tensor | None) -> torch.Tensor:
    """What the action head reads: the (detached) estimate, or in mode ``label`` with a training
    batch's labels, each labelled sample's label plus Gaussian noise of ``config.pose_noise``."""
    if config.pose_head != "label" or label is None:
        return estimate
    sigma_mm, sigma_deg = config.pose_noise
    noisy = label + torch.randn_like(label) * label.new_tensor([sigma_mm, sigma_mm, sigma_deg])
    if label_mask is None:
        return noisy
    return torch.where(label_mask[:, None], noisy, estimate)


class PoseHead(nn.Module):
    """(B, F) vision features -> (B, 3) pose estimate, mm / mm / deg."""

    def __init__(self, in_features: int, hidden: int = 64) -> None:
        super().__init__()
        self.mlp = nn.Sequential(nn.Linear(in_features, hidden), nn.ReLU(), nn.Linear(hidden, POSE_DIM))

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        return self.mlp(features)


def pose_errors(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
    """(summed squared error per channel (3,), number of labelled samples) of a batch."""
    weight = torch.ones(len(pred), device=pred.device) if mask is None else mask.to(pred.dtype)
    return (((pred - target) ** 2) * weight[:, None]).sum(0), weight.sum()


def pose_loss(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor | None) -> tuple[torch.Tensor, dict[str, float]]:
    """The masked pose MSE (mean over channels) and its per-channel RMSE metrics."""
    sq, n = pose_errors(pred, target, mask)
    per_channel = sq / n.clamp_min(1.0)
    metrics = {"pose_mse": float(per_channel.mean().detach())}
    metrics.update({f"pose_rmse/{name}": float(v) for name, v in zip(POSE_NAMES, per_channel.detach().sqrt())})
    return per_channel.mean(), metrics


__all__ = ["POSE_HEAD_MODES", "POSE_NAMES", "PoseHead", "action_head_pose", "check_pose_head", "feeds_action_head",
           "pose_errors", "pose_loss"]
