"""Linear probes of a trained policy: can it see the error it must correct?

A ridge regression from the policy's frozen features x (vision, sensor, or both, as the network
computes them) to the true relative pose of the plug tip (``privileged_pose``, stored with every
demo step for analysis only), fitted on the training demos and scored on the validation demos.
R² per axis says how much of the pose the features carry; the RMSE, in mm and degrees, compares
directly with the connector's capture range (chamfer + clearance / 2) and yaw tolerance.

The same report scores the policy's own prediction of the first action against the
demonstrator's (R² per action axis on the validation demos): which part of the demonstrator the
network failed to fit.

``probes_approach`` scores the same fits on the validation frames with the tip more than
``APPROACH_HEIGHT`` above the mouth only: the approach, where the yaw must be read and corrected.
Over all frames most of a demo sits aligned or inside the socket, with little yaw left to read, so
the all-frames R² of the yaw understates what the features carry where it matters (issue 13).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

POSE_AXES = ("dx", "dy", "dz", "dyaw")
ACTION_AXES = ("fx", "fy", "fz", "tx", "ty", "tz")
FEATURE_SETS = ("vision", "sensor", "both")
APPROACH_HEIGHT = 0.3e-3
"""m: frames with the tip higher than this above the mouth count as the approach."""


def r2_per_axis(y: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """Coefficient of determination per column; nan for a constant column."""
    ss_res = ((y - pred) ** 2).sum(0)
    ss_tot = ((y - y.mean(0)) ** 2).sum(0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(ss_tot > 0, 1.0 - ss_res / ss_tot, np.nan)


def ridge_fit(x: np.ndarray, y: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(mean, std, weights, bias) of a ridge regression on standardised features."""
    mean, std = x.mean(0), x.std(0) + 1e-8
    z = (x - mean) / std
    gram = z.T @ z + alpha * len(z) * np.eye(z.shape[1])
    weights = np.linalg.solve(gram, z.T @ (y - y.mean(0)))
    return mean, std, weights, y.mean(0)


def ridge_predict(model, x: np.ndarray) -> np.ndarray:
    mean, std, weights, bias = model
    return ((x - mean) / std) @ weights + bias


def _features(policy, store, split: str, max_samples: int, seed: int) -> dict[str, np.ndarray]:
    import torch

    from connector_bc.data import keys
    from connector_bc.data.augment import AugmentConfig
    from connector_bc.data.dataset import DemoDataset, SamplerConfig

    c = policy.config
    sampler = SamplerConfig(history=c.history, horizon=c.horizon, augment=AugmentConfig(enabled=False))
    data = DemoDataset(store, split, sampler, stats=policy.stats)
    rng = np.random.default_rng(seed)
    index = np.sort(rng.choice(len(data), size=min(max_samples, len(data)), replace=False))
    pose = store.step_data("privileged_pose")
    out: dict[str, list[np.ndarray]] = {"vision": [], "sensor": [], "action": [], "pred": [], "pose": []}
    net = policy.network.eval()
    with torch.inference_mode():
        for lo in range(0, len(index), 256):
            batch = [data[int(i)] for i in index[lo:lo + 256]]
            images = torch.stack([b[keys.OBS_IMAGES] for b in batch]).to(policy.device)
            wrench = torch.stack([b[keys.OBS_WRENCH] for b in batch]).to(policy.device)
            vision, sensor = net.vision(images), net.sensor(wrench)
            out["vision"].append(vision.cpu().numpy())
            out["sensor"].append(sensor.cpu().numpy())
            out["pred"].append(net.head(torch.cat([vision, sensor], 1))[:, 0].cpu().numpy())
            out["action"].append(torch.stack([b[keys.ACTION][0] for b in batch]).numpy())
            for i in index[lo:lo + 256]:
                episode, t = data.sample_location(int(i))
                out["pose"].append(pose[store.episode_slice(episode).start + t][None])
    arrays = {k: np.concatenate(v).astype(np.float64) for k, v in out.items()}
    arrays["both"] = np.concatenate([arrays["vision"], arrays["sensor"]], 1)
    return arrays


def probe_run(run: str | Path, *, max_samples: int = 4000, alpha: float = 1e-3, seed: int = 0) -> dict[str, Any]:
    """Probe one training run on its own dataset (module docstring). Returns a JSON-able dict."""
    from connector_bc.connectors import spec_from_attrs
    from connector_bc.evaluation.runs import run_dataset
    from connector_bc.policy.runtime import load_policy

    store, record = run_dataset(Path(run))
    policy = load_policy(run)
    spec = spec_from_attrs(record["attrs"], str(run))
    train = _features(policy, store, "train", max_samples, seed)
    val = _features(policy, store, "val", max_samples, seed)
    scale = np.array([1e3, 1e3, 1e3, math.degrees(1.0)])  # m, m, m, rad -> mm, mm, mm, deg
    approach = val["pose"][:, 2] > APPROACH_HEIGHT
    probes: dict[str, Any] = {}
    probes_approach: dict[str, Any] = {}

    def score(pred: np.ndarray, truth: np.ndarray) -> dict[str, Any]:
        rmse = np.sqrt(((pred - truth) ** 2).mean(0)) * scale
        return {"r2": dict(zip(POSE_AXES, r2_per_axis(truth, pred).tolist(), strict=True)),
                "rmse": dict(zip(POSE_AXES, rmse.tolist(), strict=True))}

    for name in FEATURE_SETS:
        pred = ridge_predict(ridge_fit(train[name], train["pose"], alpha), val[name])
        probes[name] = score(pred, val["pose"])
        probes_approach[name] = score(pred[approach], val["pose"][approach])
    action_r2 = r2_per_axis(val["action"], val["pred"])
    return {
        "run": str(run), "connector": spec.name, "samples": {"train": len(train["pose"]), "val": len(val["pose"])},
        "pose_std_val": dict(zip(POSE_AXES, (val["pose"].std(0) * scale).tolist(), strict=True)),
        "approach_frames_val": int(approach.sum()),
        "pose_std_val_approach": dict(zip(POSE_AXES, (val["pose"][approach].std(0) * scale).tolist(), strict=True)),
        "capture_range_mm": (spec.socket.chamfer + spec.socket.clearance / 2) * 1e3,
        "probes": probes, "probes_approach": probes_approach, "action_r2": dict(zip(ACTION_AXES, action_r2.tolist(), strict=True)),
        "units": {"rmse": "mm for dx, dy, dz; deg for dyaw"},
    }


__all__ = ["APPROACH_HEIGHT", "FEATURE_SETS", "POSE_AXES", "probe_run", "r2_per_axis", "ridge_fit", "ridge_predict"]
