"""Synthetic stores for tests and benchmarks (no simulator needed).

Episodes have random lengths, a moving bright blob on a dark image, a smooth random wrench and
actions in [-1, 1]; step values encode (episode, t) so tests can check which step a sample read:
``time[t] = t * 0.05``, ``privileged_pose[t, 0] = episode`` and ``tcp_pose[t] = (0.1 mm, -0.2 mm,
-0.1 mm, 0.5°) * t`` from the tip's start, so that an episode's own motion is known in closed form.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from connector_bc.data.store import DemoStore, EpisodeMeta

SYNTHETIC_MOTION = np.array([1e-4, -2e-4, -1e-4, np.radians(0.5)])
"""The synthetic tip's displacement per step (m, m, m, rad)."""


def synthetic_episode(rng: np.random.Generator, steps: int, image_size: int, episode: int = 0) -> dict[str, np.ndarray]:
    t = np.arange(steps)
    yy, xx = np.mgrid[0:image_size, 0:image_size]
    cx = image_size * (0.3 + 0.4 * t / max(1, steps - 1))
    img = 40 + 180 * np.exp(-((xx[None] - cx[:, None, None]) ** 2 + (yy[None] - image_size / 2) ** 2) / (0.02 * image_size**2))
    img = img + rng.normal(0, 5, img.shape)
    scale = np.array([2.0, 2.0, 5.0, 1e-3, 1e-3, 1e-3])
    wrench = np.cumsum(rng.normal(0, 0.1, (steps, 6)), axis=0) * scale
    return {
        "wrench": wrench.astype(np.float32),
        "image": np.clip(img, 0, 255).astype(np.uint8),
        "action": np.tanh(rng.normal(0, 1, (steps, 6))).astype(np.float32),
        "time": t * 0.05,
        "privileged_pose": np.column_stack([np.full(steps, episode), t, np.zeros(steps), np.zeros(steps)]).astype(np.float32),
        "tcp_pose": (np.array([0.0, 0.0, 0.01, 0.0]) + np.outer(t, SYNTHETIC_MOTION)).astype(np.float32),
    }



def write_synthetic_store(
    path: str | Path,
    *,
    n_train: int = 4,
    n_val: int = 2,
    image_size: int = 32,
    steps: tuple[int, int] = (20, 40),
    seed: int = 0,
    attrs: dict | None = None,
    tcp_pose: bool = True,
) -> DemoStore:
    """A valid store with ``n_train`` + ``n_val`` episodes of ``steps[0] <= T < steps[1]`` steps.
    ``attrs``: the store's attributes (default connector ``synthetic``, setup ``none``); e.g. a real
    connector's spec attrs, setup and realism, for a run that the twin must be able to load."""
    rng = np.random.default_rng(seed)
    attrs = {"connector": "synthetic", "setup": "none"} if attrs is None else attrs
    store = DemoStore.create(path, image_size=(image_size, image_size), attrs=attrs)
    poses = {"train": rng.uniform(-1e-3, 1e-3, (n_train, 4)), "val": rng.uniform(-1e-3, 1e-3, (n_val, 4)), "test": np.zeros((3, 4))}
    store.set_start_poses(poses, {"synthetic": True, "seed": seed})
    splits = ["train"] * n_train + ["val"] * n_val
    index = {"train": 0, "val": 0}
    for e, split in enumerate(splits):
        data = synthetic_episode(rng, int(rng.integers(*steps)), image_size, episode=e)
        if not tcp_pose:  # as a writer from before the column existed: NaN in the store
            del data["tcp_pose"]
        i = index[split]
        index[split] += 1
        meta = EpisodeMeta("synthetic", "none", "expert", split, i, tuple(poses[split][i]), seed=e)
        store.add_episode(data, meta)
    return store
