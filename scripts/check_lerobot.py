"""Run by scripts/check_lerobot.sh in the side venv (Python 3.12, lerobot): load an export with
LeRobotDataset, read batches through a torch DataLoader, compare with the store's values.

    python scripts/check_lerobot.py DATASET_DIR REFERENCE.npz

Exits 1 on the first mismatch; prints what it compared.
"""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

import numpy as np
import torch

import lerobot
from lerobot.datasets.lerobot_dataset import LeRobotDataset

CAMERA = "observation.images.camera"


def check(ok: bool, what: str) -> None:
    print(f"  {'ok  ' if ok else 'FAIL'} {what}")
    if not ok:
        raise SystemExit(1)


def main() -> None:
    root, ref_path = Path(sys.argv[1]), Path(sys.argv[2])
    ref = np.load(ref_path)
    ends = ref["episode_ends"]
    print(f"lerobot {lerobot.__version__}, torch {torch.__version__}, Python {platform.python_version()}")
    backend = os.environ.get("LEROBOT_VIDEO_BACKEND") or None
    ds = LeRobotDataset("local/connector_bc_export", root=root, video_backend=backend)
    print(f"loaded {root.name}: codebase {ds.meta.info.codebase_version}, {ds.num_episodes} episodes, "
          f"{ds.num_frames} frames, fps {ds.fps}, video backend {ds._video_backend}")
    print(f"features: {sorted(k for k in ds.features if '.' in k or k in ('action', 'privileged_pose', 'time'))}")
    check(ds.num_episodes == len(ends), f"episodes {ds.num_episodes} == store {len(ends)}")
    check(ds.num_frames == int(ends[-1]), f"frames {ds.num_frames} == store {int(ends[-1])}")
    lengths = [int(ds.meta.episodes[i]["length"]) for i in range(ds.num_episodes)]
    check(lengths == np.diff(ends, prepend=0).tolist(), "episode lengths == store's")
    tasks = ds.meta.tasks.index.tolist()
    check(len(tasks) >= 1 and all(t.startswith("insert the ") for t in tasks), f"tasks (the index) {tasks}")

    loader = torch.utils.data.DataLoader(ds, batch_size=16, shuffle=True, num_workers=0,
                                         generator=torch.Generator().manual_seed(0))
    h, w = ref["image"].shape[1:]
    n_batches = max_err = 0
    for n_batches, batch in enumerate(loader, start=1):
        idx = batch["index"].numpy()
        if n_batches == 1:
            shapes = {k: tuple(v.shape) for k, v in batch.items() if isinstance(v, torch.Tensor)}
            print(f"batch 1 shapes: {shapes}")
            print(f"batch 1 task[0]: {batch['task'][0]!r}")
            b = len(idx)
            check(shapes[CAMERA] == (b, 3, h, w), f"{CAMERA} {shapes[CAMERA]} == (B, 3, {h}, {w})")
            for key in ("observation.state", "observation.wrench", "action"):
                check(shapes[key] == (b, 6), f"{key} {shapes[key]} == (B, 6)")
        ep = batch["episode_index"].numpy()
        check(bool(np.all(np.searchsorted(ends, idx, side="right") == ep)), f"batch {n_batches}: episode_index of every row")
        start = np.where(ep > 0, ends[np.maximum(ep - 1, 0)], 0)
        check(bool(np.all(batch["frame_index"].numpy() == idx - start)), f"batch {n_batches}: frame_index")
        for key, name in (("wrench", "observation.wrench"), ("wrench", "observation.state"), ("action", "action"),
                          ("privileged_pose", "privileged_pose")):
            check(np.array_equal(batch[name].numpy(), ref[key][idx]), f"batch {n_batches}: {name} == store {key}")
        check(np.allclose(batch["time"].numpy(), ref["time"][idx]), f"batch {n_batches}: time == store time")
        img = batch[CAMERA].numpy()  # (B, 3, H, W) float in [0, 1]
        want = ref["image"][idx].astype(np.float64) / 255.0
        err = float(np.abs(img - want[:, None]).max()) * 255
        max_err = max(max_err, err)
        check(err < 0.5, f"batch {n_batches}: {CAMERA} == store image in all 3 channels (max |diff| {err:.3f}/255)")
        if n_batches == 4:
            break
    stats = ds.meta.stats
    check(np.allclose(stats["observation.wrench"]["mean"], ref["wrench"].mean(0), atol=1e-5),
          "stats observation.wrench mean == store's")
    print(f"LeRobot check passed: lerobot {lerobot.__version__} read {ds.num_episodes} episodes / {ds.num_frames} "
          f"frames and {n_batches} batches of 16; image max |diff| {max_err:.3f}/255")


if __name__ == "__main__":
    main()
