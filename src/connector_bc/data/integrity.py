"""The store's knowledge of its own integrity: per-episode checksums and a chunk inventory.

Zarr reads a missing chunk back as the fill value, so a deleted ``data/action/c/0/0`` used to
train on all-zero actions with a validation MSE of 0.00000. Two checks close that:

- **fast** (:func:`missing_chunks`, run by ``dataset validate`` and before ``train``): every chunk
  that covers a committed row exists on disk. It reads no data, only the directory.
- **deep** (:func:`deep_check`, ``dataset validate --deep``): every chunk is read and decoded, and
  every episode's SHA-256 over its per-step arrays (written with the episode, format v2) is
  compared. A truncated chunk fails to decode; a flipped bit that still decodes changes a checksum.

Every problem is one line naming the array, the chunk or episode, and what is wrong.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping
from itertools import product
from pathlib import Path

import numpy as np
import zarr

from connector_bc.data import schema


def episode_checksum(data: Mapping[str, np.ndarray]) -> str:
    """SHA-256 over the per-step arrays of one episode, in STEP_KEYS order, as stored."""
    digest = hashlib.sha256()
    for key, col in schema.STEP_KEYS.items():
        value = np.ascontiguousarray(np.asarray(data[key], dtype=col.dtype))
        digest.update(key.encode())
        digest.update(str(value.shape).encode())
        digest.update(value.tobytes())
    return digest.hexdigest()


def actor_checksum(actor: np.ndarray) -> str:
    """SHA-256 of one episode's ``data/actor`` column, as stored (format >= 3)."""
    value = np.ascontiguousarray(np.asarray(actor, dtype=schema.ACTOR.dtype).reshape(-1))
    digest = hashlib.sha256(schema.ACTOR_COLUMN.encode())
    digest.update(str(value.shape).encode())
    digest.update(value.tobytes())
    return digest.hexdigest()


def missing_chunk_coords(root_path: Path, arr: zarr.Array, rows: int) -> list[tuple[int, ...]]:
    """Grid coordinates of the chunks that cover rows [0, rows) of ``arr`` and are not on disk."""
    if rows <= 0:
        return []
    grid = [range(math.ceil(rows / arr.chunks[0]))] + [range(math.ceil(s / c)) for s, c in
                                                       zip(arr.shape[1:], arr.chunks[1:], strict=True)]
    encode = arr.metadata.chunk_key_encoding.encode_chunk_key
    return [coords for coords in product(*grid) if not (root_path / arr.path / encode(coords)).is_file()]


def missing_chunks(root_path: Path, arr: zarr.Array, rows: int) -> list[str]:
    """Chunk keys (relative to the store root) that cover rows [0, rows) of ``arr`` and are not on disk."""
    encode = arr.metadata.chunk_key_encoding.encode_chunk_key
    return [f"{arr.path}/{encode(coords)}" for coords in missing_chunk_coords(root_path, arr, rows)]


def committed_arrays(root: zarr.Group, n_steps: int, n_episodes: int) -> dict[str, int]:
    """Every array of the store with the number of its rows that are committed."""
    out = {f"data/{key}": n_steps for key in schema.STEP_KEYS}
    if f"data/{schema.ACTOR_COLUMN}" in root:
        out[f"data/{schema.ACTOR_COLUMN}"] = n_steps
    out["meta/episode_ends"] = n_episodes
    episodes = root["meta/episodes"]
    out.update({f"meta/episodes/{name}": n_episodes for name in episodes.array_keys()})
    failed = root["meta/failed_attempts"]
    n_failed = failed[schema.FAILED_COMMIT].shape[0] if schema.FAILED_COMMIT in failed else 0
    out.update({f"meta/failed_attempts/{name}": n_failed for name in failed.array_keys()})
    return out


def fast_check(root_path: Path, root: zarr.Group, n_steps: int, n_episodes: int) -> dict[str, str]:
    """{array: problem} for every array with missing chunks (the first few keys named)."""
    problems = {}
    for name, rows in committed_arrays(root, n_steps, n_episodes).items():
        if name not in root:
            continue  # reported as missing by the schema checks
        missing = missing_chunks(root_path, root[name], rows)
        if missing:
            more = f" and {len(missing) - 3} more" if len(missing) > 3 else ""
            problems[name] = (f"{name}: {len(missing)} chunk(s) missing on disk ({', '.join(missing[:3])}{more}); "
                              "zarr would read them as zeros")
    return problems


def first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"[:200]


def deep_check(root: zarr.Group, ends: np.ndarray, checksums: np.ndarray | None,
               actor_checksums: np.ndarray | None = None) -> list[str]:
    """Decode every chunk of every data array (one problem per unreadable chunk) and compare the
    per-episode checksums (one problem per mismatching episode); ``actor_checksums`` (format >= 3)
    those of the actor column."""
    problems: list[str] = []
    n_steps = int(ends[-1]) if len(ends) else 0
    readable = {}
    actor = actor_checksums is not None and f"data/{schema.ACTOR_COLUMN}" in root
    for key in [*schema.STEP_KEYS, *([schema.ACTOR_COLUMN] if actor else [])]:
        arr = root[f"data/{key}"]
        ok = True
        for lo in range(0, n_steps, arr.chunks[0]):
            try:
                arr[lo:min(lo + arr.chunks[0], n_steps)]
            except Exception as exc:  # noqa: BLE001 - any decode error is a damaged chunk
                problems.append(f"data/{key}: rows {lo}-{min(lo + arr.chunks[0], n_steps) - 1} unreadable "
                                f"({first_line(exc)})")
                ok = False
        readable[key] = ok
    if checksums is None or not all(readable.values()):
        return problems
    starts = np.concatenate([[0], ends[:-1]])
    for i, (lo, hi) in enumerate(zip(starts, ends, strict=True)):
        data = {key: root[f"data/{key}"][int(lo):int(hi)] for key in schema.STEP_KEYS}
        if checksums[i] and episode_checksum(data) != checksums[i]:
            problems.append(f"episode {i} (rows {lo}-{hi - 1}): checksum mismatch: its data changed after it was "
                            "written")
        if actor and actor_checksums[i] and \
                actor_checksum(root[f"data/{schema.ACTOR_COLUMN}"][int(lo):int(hi)]) != actor_checksums[i]:
            problems.append(f"episode {i} (rows {lo}-{hi - 1}): actor_checksum mismatch: data/{schema.ACTOR_COLUMN} "
                            "changed after it was written")
    return problems


__all__ = ["actor_checksum", "committed_arrays", "deep_check", "episode_checksum", "fast_check", "first_line", "missing_chunk_coords",
           "missing_chunks"]
