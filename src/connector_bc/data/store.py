"""An append-safe zarr v3 store of demonstrations (Diffusion Policy's ReplayBuffer layout).

See :mod:`connector_bc.data.schema` for the layout. Write order per episode: every ``data/<key>``,
then every ``meta/episodes/<field>``, then ``meta/episode_ends`` (the commit). Zarr's local store
writes each chunk and metadata document atomically (temp file + rename), so a crash, SIGKILL or
Ctrl-C at any point leaves at most an uncommitted tail, which readers ignore and
``DemoStore.open(path, mode="a")`` truncates.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import zarr

from connector_bc.data import schema


class StoreError(RuntimeError):
    """The path is not a demonstration store this version can read or write."""


@dataclass(frozen=True)
class EpisodeMeta:
    """Per-episode metadata; ``steps`` is taken from the data when the episode is added."""

    connector: str
    setup: str
    source: str
    split: str
    pose_index: int
    start_pose: tuple[float, float, float, float]
    success: bool = True
    seed: int = 0
    attempt: int = 0

    def __post_init__(self) -> None:
        if self.split not in schema.SPLITS:
            raise ValueError(f"split must be one of {schema.SPLITS}, got {self.split!r}")
        if self.source not in schema.SOURCES:
            raise ValueError(f"source must be one of {schema.SOURCES}, got {self.source!r}")
        if len(self.start_pose) != 4:
            raise ValueError(f"start_pose must be (dx, dy, dz, dyaw), got {self.start_pose!r}")


@dataclass(frozen=True)
class FailedAttempt:
    """One attempt that did not insert: counted and kept, never used as training data."""

    split: str
    pose_index: int
    start_pose: tuple[float, float, float, float]
    failure: str
    steps: int
    seed: int
    source: str
    attempt: int


def read_column(arr: zarr.Array, n: int | None = None) -> np.ndarray:
    """arr[:n] as numpy; variable-length strings come back as a fixed-width ``<U`` array."""
    values = np.asarray(arr[:n] if n is not None else arr[:])
    if values.dtype.kind in ("T", "O"):
        values = np.array(values.tolist(), dtype=str)
    return values


def _append(arr: zarr.Array, values: np.ndarray) -> None:
    # zarr skips writing a chunk equal to the fill value (all zeros) unless told otherwise, and the
    # integrity check could not tell such a chunk from a deleted one. The setting is per handle.
    arr = arr.with_config({"write_empty_chunks": True})
    n = arr.shape[0]
    arr.resize((n + len(values), *arr.shape[1:]))
    arr[n:] = values


def _create(group: zarr.Group, name: str, col: schema.Column, trailing: tuple[int, ...], chunk: int):
    return group.create_array(
        name, shape=(0, *trailing), chunks=(chunk, *trailing), dtype=col.np_dtype() if col.dtype != "str" else str
    )


class DemoStore:
    """Reader/writer of a demonstration store. Use :meth:`create` or :meth:`open`."""

    def __init__(self, root: zarr.Group, path: Path, writable: bool) -> None:
        self._root = root
        self.path = path
        self.writable = writable
        self._ends = np.asarray(root["meta/episode_ends"][:], dtype=np.int64)

    # -- construction -----------------------------------------------------------------------
    @classmethod
    def create(
        cls, path: str | Path, *, image_size: tuple[int, int], attrs: Mapping[str, Any] | None = None
    ) -> DemoStore:
        """Create an empty store at ``path`` (which must not exist)."""
        path = Path(path)
        if path.exists():
            raise StoreError(f"{path} already exists; open it with mode='a' to append")
        height, width = (int(v) for v in image_size)
        root = zarr.open_group(path, mode="w-")
        data = root.create_group("data")
        meta = root.create_group("meta")
        for key, col in schema.STEP_KEYS.items():
            if key == "image":
                _create(data, key, col, (height, width), schema.image_chunk_len(height, width))
            else:
                _create(data, key, col, col.trailing, schema.STEP_CHUNK)
        _create(data, schema.ACTOR_COLUMN, schema.ACTOR, (), schema.STEP_CHUNK)
        for key, col in schema.OPTIONAL_STEP_KEYS.items():
            _create(data, key, col, col.trailing, schema.STEP_CHUNK)
        episodes = meta.create_group("episodes")
        for name, col in schema.EPISODE_FIELDS.items():
            _create(episodes, name, col, col.trailing, schema.META_CHUNK)
        failed = meta.create_group("failed_attempts")
        for name, col in schema.FAILED_FIELDS.items():
            _create(failed, name, col, col.trailing, schema.META_CHUNK)
        poses = meta.create_group("start_poses")
        for name in schema.POSE_SETS:
            poses.create_array(name, shape=(0, 4), chunks=(1, 4), dtype="float64")
        meta.create_array("episode_ends", shape=(0,), chunks=(schema.META_CHUNK,), dtype="int64")
        root.attrs.update(
            {
                **dict(attrs or {}),
                "format": schema.FORMAT,
                "format_version": schema.FORMAT_VERSION,
                "image_size": [height, width],
            }
        )
        return cls(root, path, writable=True)

    @classmethod
    def open(cls, path: str | Path, mode: str = "r") -> DemoStore:
        """Open a store read-only (``"r"``) or for appending (``"a"``, truncates an uncommitted tail)."""
        path = Path(path)
        if mode not in ("r", "a"):
            raise ValueError(f"mode must be 'r' or 'a', got {mode!r}")
        if not (path / "zarr.json").exists():
            raise StoreError(f"{path} is not a zarr store (no zarr.json)")
        root = zarr.open_group(path, mode="r" if mode == "r" else "r+")
        version = root.attrs.get("format_version")
        if not isinstance(version, int) or not schema.MIN_FORMAT_VERSION <= version <= schema.FORMAT_VERSION:
            raise StoreError(
                f"{path}/zarr.json: attrs.format_version = {version!r} is not readable by this version "
                f"(supports {schema.MIN_FORMAT_VERSION}..{schema.FORMAT_VERSION})"
            )
        store = cls(root, path, writable=mode == "a")
        if mode == "a":
            store.truncate_uncommitted()
            if version < 2:
                store._upgrade_to_v2()
            if version < 3:
                store._upgrade_to_v3()
        return store

    def _upgrade_to_v2(self) -> None:
        """Add the per-episode checksums of a v1 store (from its data as it is now)."""
        from connector_bc.data.integrity import committed_arrays, episode_checksum, missing_chunk_coords

        # v1 did not write all-zero chunks; from v2 on an absent chunk means damage, so write them
        for name, rows in committed_arrays(self._root, self.n_steps, self.n_episodes).items():
            arr = self._root[name].with_config({"write_empty_chunks": True})
            step = arr.chunks[0]
            for coords in missing_chunk_coords(self.path, arr, rows):
                rows_of_chunk = slice(coords[0] * step, min((coords[0] + 1) * step, arr.shape[0]))
                arr[rows_of_chunk] = arr[rows_of_chunk]  # reads the fill value, writes it as a real chunk
        episodes = self._root["meta/episodes"]
        if "checksum" not in episodes:
            _create(episodes, "checksum", schema.EPISODE_FIELDS["checksum"], (), schema.META_CHUNK)
            sums = [episode_checksum(self.episode(i)) for i in range(self.n_episodes)]
            if sums:
                _append(episodes["checksum"], np.asarray(sums, dtype=schema.EPISODE_FIELDS["checksum"].np_dtype()))
        self._root.attrs["format_version"] = 2

    def _upgrade_to_v3(self) -> None:
        """Add ``data/actor`` (every step of an episode: ``schema.default_actor`` of its source, what
        it reads as before) and its per-episode checksums. Rerun from the start if it was cut off:
        the version is written last."""
        from connector_bc.data.integrity import actor_checksum

        data, episodes = self._root["data"], self._root["meta/episodes"]
        for group, name in ((data, schema.ACTOR_COLUMN), (episodes, "actor_checksum")):
            if name in group:
                del group[name]
        _create(data, schema.ACTOR_COLUMN, schema.ACTOR, (), schema.STEP_CHUNK)
        _create(episodes, "actor_checksum", schema.EPISODE_FIELDS["actor_checksum"], (), schema.META_CHUNK)
        actors = self.actors()
        if len(actors):
            _append(data[schema.ACTOR_COLUMN], actors)
            sums = [actor_checksum(actors[self.episode_slice(i)]) for i in range(self.n_episodes)]
            _append(episodes["actor_checksum"], np.asarray(sums, dtype=schema.EPISODE_FIELDS["actor_checksum"].np_dtype()))
        self._root.attrs["format_version"] = 3

    @property
    def format_version(self) -> int:
        return int(self._root.attrs["format_version"])

    # -- properties ---------------------------------------------------------------------------
    @property
    def attrs(self) -> dict[str, Any]:
        return dict(self._root.attrs)

    @property
    def image_size(self) -> tuple[int, int]:
        h, w = self._root.attrs["image_size"]
        return int(h), int(w)

    @property
    def episode_ends(self) -> np.ndarray:
        return self._ends.copy()

    @property
    def n_episodes(self) -> int:
        return len(self._ends)

    @property
    def n_steps(self) -> int:
        return int(self._ends[-1]) if len(self._ends) else 0

    @property
    def episode_lengths(self) -> np.ndarray:
        return np.diff(self._ends, prepend=0)

    def array(self, name: str) -> zarr.Array:
        """The raw zarr array, e.g. ``"data/image"`` (may include an uncommitted tail)."""
        return self._root[name]

    # -- writing ------------------------------------------------------------------------------
    def add_episode(self, data: Mapping[str, np.ndarray], meta: EpisodeMeta) -> int:
        """Append one complete episode; returns its index. ``data`` holds every key of STEP_KEYS."""
        self._require_writable()
        missing = set(schema.STEP_KEYS) - set(data)
        if missing:
            raise ValueError(f"episode is missing keys {sorted(missing)}")
        steps = len(data["action"])
        if steps == 0:
            raise ValueError("cannot add an empty episode")
        if self.format_version < 3:
            raise StoreError(f"{self.path}: format v{self.format_version} is read-only here; open it with mode='a' "
                             "to upgrade it")
        actor = self._actor_column(data, meta, steps)
        arrays = {}
        for key, col in schema.STEP_KEYS.items():
            value = np.asarray(data[key], dtype=col.dtype)
            trailing = self.image_size if key == "image" else col.trailing
            if value.shape != (steps, *trailing):
                raise ValueError(f"data[{key!r}] has shape {value.shape}, expected {(steps, *trailing)}")
            arrays[key] = value
        from connector_bc.data.integrity import episode_checksum

        from connector_bc.data.integrity import actor_checksum

        optional = self._optional_columns(data, steps)
        for key, value in arrays.items():
            _append(self._root[f"data/{key}"], value)
        for key, value in optional.items():
            _append(self._root[f"data/{key}"], value)
        _append(self._root[f"data/{schema.ACTOR_COLUMN}"], actor)
        row = {**asdict(meta), "steps": steps, "checksum": episode_checksum(arrays),
               "actor_checksum": actor_checksum(actor)}
        self._append_row("meta/episodes", schema.episode_fields(self.format_version), row)
        end = self.n_steps + steps
        _append(self._root["meta/episode_ends"], np.array([end], dtype=np.int64))  # the commit
        self._ends = np.append(self._ends, end)
        return self.n_episodes - 1

    def has_column(self, key: str) -> bool:
        """Whether the store has the per-step array ``data/<key>`` (an optional key may be missing)."""
        return key in self._root["data"]

    def _optional_columns(self, data: Mapping[str, np.ndarray], steps: int) -> dict[str, np.ndarray]:
        """The OPTIONAL_STEP_KEYS this store has, from ``data`` or NaN where ``data`` lacks them."""
        out = {}
        for key, col in schema.OPTIONAL_STEP_KEYS.items():
            if not self.has_column(key):
                if key not in data:
                    continue
                # a store made before the column existed gains it, NaN for the steps it already holds
                _create(self._root["data"], key, col, col.trailing, schema.STEP_CHUNK)
                if self.n_steps:
                    _append(self._root[f"data/{key}"], np.full((self.n_steps, *col.trailing), np.nan, col.dtype))
            value = np.asarray(data[key], dtype=col.dtype) if key in data else np.full((steps, *col.trailing), np.nan, col.dtype)
            if value.shape != (steps, *col.trailing):
                raise ValueError(f"data[{key!r}] has shape {value.shape}, expected {(steps, *col.trailing)}")
            out[key] = value
        return out

    @staticmethod
    def _actor_column(data: Mapping[str, np.ndarray], meta: EpisodeMeta, steps: int) -> np.ndarray:
        """``data["actor"]`` as codes (names or codes accepted); without one, the source's default.
        An intervention episode must say who drove each step."""
        if schema.ACTOR_COLUMN not in data:
            if meta.source == "intervention":
                raise ValueError("an intervention episode needs data['actor'] (who drove each step)")
            return np.full(steps, schema.default_actor(meta.source), dtype=np.uint8)
        actor = np.asarray(data[schema.ACTOR_COLUMN])
        if actor.dtype.kind in ("U", "S", "O", "T"):
            unknown = sorted(set(actor.astype(str).tolist()) - set(schema.ACTORS))
            if unknown:
                raise ValueError(f"data['actor']: unknown actor {unknown[0]!r} (known: {', '.join(schema.ACTORS)})")
            actor = np.array([schema.ACTORS.index(a) for a in actor.astype(str)], dtype=np.uint8)
        if actor.shape != (steps,):
            raise ValueError(f"data['actor'] has shape {actor.shape}, expected {(steps,)}")
        if actor.size and int(actor.max()) >= len(schema.ACTORS):
            raise ValueError(f"data['actor']: code {int(actor.max())} is not one of 0..{len(schema.ACTORS) - 1}")
        return actor.astype(np.uint8)

    def add_failed_attempt(self, failed: FailedAttempt) -> None:
        """Record one failed attempt (the ``attempt`` column is written last, as the commit)."""
        self._require_writable()
        self._append_row("meta/failed_attempts", schema.FAILED_FIELDS, asdict(failed))

    def set_start_poses(self, poses: Mapping[str, np.ndarray], config: Mapping[str, Any]) -> None:
        """Save the planned start-pose sets (train/val/test) and the planner config that made them."""
        self._require_writable()
        meta = self._root["meta"]
        group = meta.require_group("start_poses")
        for name in schema.POSE_SETS:
            value = np.asarray(poses[name], dtype=np.float64).reshape(-1, 4)
            if name in group:
                del group[name]
            group.create_array(name, shape=value.shape, chunks=(max(1, len(value)), 4), dtype="float64")
            if len(value):
                group[name][:] = value
        group.attrs.update({"planner": dict(config)})

    def _append_row(self, group: str, fields: Mapping[str, schema.Column], row: Mapping[str, Any]) -> None:
        for name, col in fields.items():  # dict order; the last field is the table's commit
            value = np.asarray([row[name]], dtype=col.np_dtype())
            _append(self._root[f"{group}/{name}"], value.reshape(1, *col.trailing))

    def truncate_uncommitted(self) -> dict[str, int]:
        """Drop anything written after the last commit; returns {array: rows dropped}."""
        self._require_writable()
        dropped: dict[str, int] = {}

        def cut(name: str, length: int) -> None:
            arr = self._root[name]
            if arr.shape[0] > length:
                dropped[name] = arr.shape[0] - length
                arr.resize((length, *arr.shape[1:]))

        for key in [*schema.STEP_KEYS, *(k for k in schema.OPTIONAL_STEP_KEYS if self.has_column(k))]:
            cut(f"data/{key}", self.n_steps)
        if f"data/{schema.ACTOR_COLUMN}" in self._root:
            cut(f"data/{schema.ACTOR_COLUMN}", self.n_steps)
        for name in schema.episode_fields(self.format_version):
            cut(f"meta/episodes/{name}", self.n_episodes)
        n_failed = self._root[f"meta/failed_attempts/{schema.FAILED_COMMIT}"].shape[0]
        for name in schema.FAILED_FIELDS:
            cut(f"meta/failed_attempts/{name}", n_failed)
        return dropped

    def _require_writable(self) -> None:
        if not self.writable:
            raise StoreError(f"{self.path} is open read-only")

    # -- reading ------------------------------------------------------------------------------
    def episode_slice(self, index: int) -> slice:
        if not 0 <= index < self.n_episodes:
            raise IndexError(f"episode {index} out of range (store has {self.n_episodes})")
        start = int(self._ends[index - 1]) if index else 0
        return slice(start, int(self._ends[index]))

    def episode(self, index: int, keys: tuple[str, ...] = tuple(schema.STEP_KEYS)) -> dict[str, np.ndarray]:
        """All per-step arrays of one committed episode."""
        sl = self.episode_slice(index)
        return {key: np.asarray(self._root[f"data/{key}"][sl]) for key in keys}

    def step_data(self, key: str) -> np.ndarray:
        """One per-step key over all committed episodes, as a numpy array (T_total, ...)."""
        return np.asarray(self._root[f"data/{key}"][: self.n_steps])

    def actors(self) -> np.ndarray:
        """(T_total,) uint8 actor codes (``schema.ACTORS``) of all committed steps; a store without
        the column (format < 3) reads as ``schema.default_actor`` of each episode's source."""
        if f"data/{schema.ACTOR_COLUMN}" in self._root and self.format_version >= 3:
            return np.asarray(self._root[f"data/{schema.ACTOR_COLUMN}"][: self.n_steps], dtype=np.uint8)
        sources = read_column(self._root["meta/episodes/source"], self.n_episodes)
        return np.repeat(np.array([schema.default_actor(s) for s in sources], dtype=np.uint8),
                         self.episode_lengths).astype(np.uint8)

    def episode_actors(self, index: int) -> np.ndarray:
        """The actor names of one episode's steps, e.g. ``["policy", "policy", "operator", ...]``."""
        return np.asarray(schema.ACTORS)[self.actors()[self.episode_slice(index)]]

    def episodes_table(self) -> dict[str, np.ndarray]:
        """meta/episodes/<field> for the committed episodes."""
        n = self.n_episodes
        return {name: read_column(self._root[f"meta/episodes/{name}"], n)
                for name in schema.episode_fields(self.format_version)}

    def failed_table(self) -> dict[str, np.ndarray]:
        n = self._root[f"meta/failed_attempts/{schema.FAILED_COMMIT}"].shape[0]
        return {name: read_column(self._root[f"meta/failed_attempts/{name}"], n) for name in schema.FAILED_FIELDS}

    def start_poses(self) -> dict[str, np.ndarray]:
        """The planned start poses per set; empty (0, 4) arrays when none were saved."""
        group = self._root["meta"].get("start_poses")
        out = {name: np.zeros((0, 4)) for name in schema.POSE_SETS}
        if group is not None:
            out.update({name: np.asarray(group[name][:]) for name in schema.POSE_SETS if name in group})
        return out

    def planner_config(self) -> dict[str, Any] | None:
        group = self._root["meta"].get("start_poses")
        return None if group is None else dict(group.attrs.get("planner", {})) or None

    def split_indices(self, split: str) -> np.ndarray:
        """Indices of the committed episodes of one split, in store order."""
        if split not in schema.SPLITS:
            raise ValueError(f"split must be one of {schema.SPLITS}, got {split!r}")
        splits = read_column(self._root["meta/episodes/split"], self.n_episodes)
        return np.flatnonzero(splits == split)
