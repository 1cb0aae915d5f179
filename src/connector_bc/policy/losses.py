"""Masked losses shared by the policy kinds (policy/model.py, act.py, diffusion.py).

Targets past an episode's end are padded by the sampler (``action.mask == False``) and left out of
every loss: each mean is per action dimension over the real targets, then over the 6 dimensions.
"""

from __future__ import annotations

import torch

ACTION_NAMES = ("fx", "fy", "fz", "tx", "ty", "tz")


def masked_per_dim(err: torch.Tensor, action_mask: torch.Tensor | None) -> torch.Tensor:
    """Mean of ``err`` (B, h, 6) per action dimension over the real targets -> (6,)."""
    if action_mask is not None:
        weight = action_mask.to(err.dtype)[:, :, None].expand_as(err)  # (B, h, 6)
    else:
        weight = torch.ones_like(err)
    return (err * weight).sum((0, 1)) / weight.sum((0, 1)).clamp_min(1.0)


def per_dim_metrics(per_dim: torch.Tensor, prefix: str = "mse") -> dict[str, float]:
    """``{prefix: mean, prefix/fx: ..., ...}`` from a (6,) tensor."""
    metrics = {prefix: float(per_dim.detach().mean())}
    metrics.update({f"{prefix}/{n}": float(v) for n, v in zip(ACTION_NAMES, per_dim.detach())})
    return metrics


def masked_mse(pred: torch.Tensor, target: torch.Tensor, action_mask: torch.Tensor | None
               ) -> tuple[torch.Tensor, dict[str, float]]:
    """The paper's masked MSE over the horizon and its metrics."""
    per_dim = masked_per_dim((pred - target) ** 2, action_mask)  # (6,)
    loss = per_dim.mean()
    metrics = {"mse": float(loss.detach())}
    metrics.update({f"mse/{n}": float(v) for n, v in zip(ACTION_NAMES, per_dim.detach())})
    return loss, metrics


__all__ = ["ACTION_NAMES", "masked_mse", "masked_per_dim", "per_dim_metrics"]
