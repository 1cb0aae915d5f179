"""A frozen backbone's per-frame features, computed once per store and cached (issue 38).

Training a frozen EfficientNet-Lite0 (policy/lite0.py) at 224 px reads each store frame's 1280
features from here instead of running Lite0 on k frames per sample: a store of 12,795 frames costs
one pass (about 870 s on one loaded CPU thread, benchmarks/lite0_cost.py), then every epoch of
every seed trains the projection and the rest of the policy only.

A cache file holds ``(T_total + 1, 1280)`` float32: every step's normalised frame, then the zero
frame that stands for a missing history step. Its sidecar JSON is the :class:`FeatureCacheKey`,
and a cache is served only when every field matches the request: the backbone and the digest of
its frozen weights (ImageNet's, or the one random-init draw), the image size, the store's path and
content (its episodes' SHA-256 checksums), the image normalisation the frames went in with, and the numerics version. Anything else is
recomputed, never served: another backbone's or store's features would train silently on the
wrong inputs.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from connector_bc.locks import file_lock

CACHE_FORMAT = 1
BATCH_FRAMES = 32
"""Frames per Lite0 pass while filling the cache."""


class FeatureCacheMismatchError(ValueError):
    """A cache file was asked for under a key it was not computed with."""


@dataclass(frozen=True)
class FeatureCacheKey:
    backbone: str
    weights_sha256: str
    image_size: int
    store: str
    store_digest: str
    image_mean: float
    image_std: float
    numerics: int
    format: int = CACHE_FORMAT

    def file_stem(self) -> str:
        digest = hashlib.sha256(json.dumps(dataclasses.asdict(self), sort_keys=True).encode()).hexdigest()[:16]
        return f"{self.backbone}-{self.image_size}px-{digest}"


def store_digest(store) -> str:
    """SHA-256 over the store's episode checksums and step count: changes with any stored frame,
    without reading the frames again (data/integrity.py checked them when they were written)."""
    digest = hashlib.sha256(str(store.n_steps).encode())
    for checksum in store.episodes_table()["checksum"].astype(str):
        digest.update(checksum.encode())
    return digest.hexdigest()


def cache_key(store, backbone: str, weights_sha256: str, image_size: int, stats) -> FeatureCacheKey:
    from connector_bc.numerics import NUMERICS_VERSION

    return FeatureCacheKey(backbone=backbone, weights_sha256=weights_sha256, image_size=int(image_size),
                           store=str(Path(store.path).resolve()), store_digest=store_digest(store),
                           image_mean=float(stats.image_mean), image_std=float(stats.image_std),
                           numerics=NUMERICS_VERSION)


def cache_dir(store) -> Path:
    """Beside the store: ``<store>.features/`` (a store is read-only to training otherwise)."""
    path = Path(store.path)
    return path.with_name(path.name + ".features")


def load_features(path: Path, key: FeatureCacheKey) -> np.ndarray:
    """The cached features at ``path`` if they were computed under ``key``; a mismatch is refused
    with the first field that differs."""
    meta_path = path.with_suffix(".json")
    try:
        stored = json.loads(meta_path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise FeatureCacheMismatchError(f"{meta_path}: no readable cache key ({type(exc).__name__})") from None
    for field, wanted in dataclasses.asdict(key).items():
        if stored.get(field) != wanted:
            raise FeatureCacheMismatchError(f"{meta_path}: field {field} is {stored.get(field)!r}, this run needs "
                                            f"{wanted!r}: the cache belongs to another backbone, store or normalisation")
    return np.load(path, mmap_mode="r")


def compute_features(store, backbone: torch.nn.Module, stats, progress: bool = True) -> np.ndarray:
    """(T_total + 1, F) float32: ``backbone.frame_features`` of every normalised store frame, then
    of the zero frame."""
    from tqdm.auto import tqdm

    n = store.n_steps
    images = store.array("data/image")
    rows = []
    with torch.inference_mode():
        for start in tqdm(range(0, n, BATCH_FRAMES), desc="frame features", unit="batch", disable=not progress):
            frames = np.asarray(images[start:min(n, start + BATCH_FRAMES)]).astype(np.float32)
            frames = (frames - stats.image_mean) / stats.image_std
            rows.append(backbone.frame_features(torch.from_numpy(frames)).numpy())
        h, w = store.image_size
        rows.append(backbone.frame_features(torch.zeros(1, h, w)).numpy())
    return np.concatenate(rows).astype(np.float32)


def frame_features(store, backbone: torch.nn.Module, backbone_name: str, image_size: int, stats,
                   progress: bool = True) -> np.ndarray:
    """The store's cached features under this key, computed and written first if missing. The
    file is written to a temporary name and renamed, so an interrupted pass leaves no cache. A
    lock per key makes a second study worker on the same store wait for the first worker's pass
    (about 20 min at 224 px) instead of repeating it on the other core."""
    key = cache_key(store, backbone_name, backbone.weights_digest(), image_size, stats)
    path = cache_dir(store) / f"{key.file_stem()}.npy"
    if path.is_file():
        return load_features(path, key)
    with file_lock(path.with_suffix(".lock")):
        if not path.is_file():
            features = compute_features(store, backbone, stats, progress)
            tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.npy")
            np.save(tmp, features)
            path.with_suffix(".json").write_text(
                json.dumps(dataclasses.asdict(key), indent=1, sort_keys=True) + "\n")
            os.replace(tmp, path)
    return load_features(path, key)


__all__ = ["CACHE_FORMAT", "FeatureCacheKey", "FeatureCacheMismatchError", "cache_dir", "cache_key",
           "compute_features", "frame_features", "load_features", "store_digest"]
