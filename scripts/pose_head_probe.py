"""How precisely a pose head sees, by the plug's height above the socket (issue 37).

Reads a run trained with ``--pose-head`` and its store's validation demos, and prints the head's RMSE
of (dx, dy, dyaw) against the hindsight labels in bins of the true height (privileged dz, the twin's
analysis-only column). A fixed camera looking down at 45° sees the plug's offset towards it (dy) and
its height (dz) along the same image axis, so far above the face the two are one unknown; this
shows where the estimate is good enough to aim from. Writes the table as JSON.

    .venv/bin/python scripts/pose_head_probe.py RUN --json docs/results/studies/cpu-hardware/probes/pose_head_car_door.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from connector_bc.data.dataset import DemoDataset, SamplerConfig
from connector_bc.data.store import DemoStore
from connector_bc.policy.runtime import load_policy
from connector_bc.training.trainer import _collate

HEIGHT_BINS_MM = ((-np.inf, 0.5), (0.5, 3.0), (3.0, 8.0), (8.0, np.inf))
"""Below 0.5 mm: in the mouth or on the face; the others: the approach."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--json", type=Path, required=True)
    args = parser.parse_args()
    torch.set_num_threads(1)

    config = json.loads((args.run / "train_config.json").read_text())
    store = DemoStore.open(config["train"]["data"], mode="r")
    policy = load_policy(args.run)
    policy.eval()
    sampler = SamplerConfig(history=policy.config.history, horizon=policy.config.horizon, hindsight=True)
    val = DemoDataset(store, "val", sampler, stats=policy.stats)
    height_mm = store.step_data("privileged_pose")[:, 2] * 1e3
    estimates, labels, heights = [], [], []
    with torch.no_grad():
        for start in range(0, len(val), 64):
            idx = range(start, min(start + 64, len(val)))
            batch = _collate([val[i] for i in idx])
            estimates.append(policy.pose_estimate(batch).numpy())
            labels.append(batch["pose"].numpy())
            for i in idx:  # the sample's current step, where its label is
                episode, t = val.sample_location(i)
                heights.append(height_mm[store.episode_slice(episode).start + t])
    error = np.concatenate(estimates) - np.concatenate(labels)
    label = np.concatenate(labels)
    heights = np.asarray(heights)
    rows = []
    print(f"{args.run}: pose head RMSE on {len(val.episodes)} validation demos, by the plug's height")
    print("| height mm | steps | dx mm | dy mm | yaw deg | label std dy mm |")
    print("|---|---|---|---|---|---|")
    for lo, hi in HEIGHT_BINS_MM:
        m = (heights >= lo) & (heights < hi)
        if not m.any():
            continue
        rmse = np.sqrt((error[m] ** 2).mean(0))
        row = {"height_mm": [v if np.isfinite(v) else None for v in (lo, hi)], "steps": int(m.sum()), "dx_mm": float(rmse[0]), "dy_mm": float(rmse[1]),
               "dyaw_deg": float(rmse[2]), "label_std_dy_mm": float(label[m, 1].std())}
        rows.append(row)
        print(f"| [{lo:g}, {hi:g}) | {row['steps']} | {row['dx_mm']:.2f} | {row['dy_mm']:.2f} | "
              f"{row['dyaw_deg']:.2f} | {row['label_std_dy_mm']:.2f} |")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"run": str(args.run), "store": str(store.path), "pose_head": policy.config.pose_head,
                                     "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
