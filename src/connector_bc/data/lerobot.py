"""A demonstration store as a LeRobot v3.0 dataset, and back.

LeRobot's v3.0 layout (``lerobot/datasets/utils.py`` in lerobot 0.7.1, the version
``scripts/check_lerobot.sh`` loads it with):

```
OUT/meta/info.json                        codebase_version "v3.0", fps, features, totals, paths
OUT/meta/stats.json                       per feature: min, max, mean, std, count, q01..q99
OUT/meta/tasks.parquet                    index "task" (the text), column task_index
OUT/meta/episodes/chunk-000/file-000.parquet   one row per episode: length, tasks, where its rows
                                          and frames are, its stats/<feature>/<stat>, and ours
OUT/data/chunk-000/file-000.parquet       one row per frame, one row group per episode
OUT/videos/observation.images.camera/chunk-000/file-000.mp4   the frames, episodes back to back
OUT/meta/connector_bc.json                what LeRobot has no place for (below); LeRobot ignores it
```

What maps to what (FEATURES):

| store | LeRobot feature | note |
|---|---|---|
| data/image (H, W) uint8 | observation.images.camera, video (H, W, 3) | grey in all three channels, H.264 lossless |
| data/wrench (6,) | observation.wrench and observation.state | the same values (see STATE) |
| data/action (6,) | action | normalised target wrench in [-1, 1] |
| data/privileged_pose (4,) | privileged_pose | no ``observation.`` prefix: never a policy input |
| data/time | time (float64) | sim or robot time; ``timestamp`` is frame_index / fps |
| meta/episodes/<field> | episodes parquet column connector_bc/<field> | split, success, seed, checksum ... |
| root attrs, start poses, failed attempts | meta/connector_bc.json | |

The video is lossless (H.264 at qp 0, 4:4:4, full range), so an export read back by
:func:`import_lerobot` gives the same bytes, and the same per-episode checksums, as the store.
"""

from __future__ import annotations

import json
import math
import shutil
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from connector_bc.data import schema
from connector_bc.data.store import DemoStore, EpisodeMeta, FailedAttempt

CODEBASE_VERSION = "v3.0"
CHUNKS_SIZE = 1000  # files per chunk folder (LeRobot's DEFAULT_CHUNK_SIZE)
DATA_FILE_MB = 100  # LeRobot's DEFAULT_DATA_FILE_SIZE_IN_MB
VIDEO_FILE_MB = 200  # LeRobot's DEFAULT_VIDEO_FILE_SIZE_IN_MB
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EXTRA_FILE = "meta/connector_bc.json"
EPISODE_PREFIX = "connector_bc/"
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)  # LeRobot's DEFAULT_QUANTILES

CAMERA = "observation.images.camera"  # the one fixed camera ("cam" in the MJCF)
WRENCH = "observation.wrench"
# LeRobot's policies (ACT, Diffusion Policy) read their low-dimensional input from
# observation.state; the wrench is the only one our policy has, so it is both.
STATE = "observation.state"
ACTION = "action"
WRENCH_NAMES = ["Fx", "Fy", "Fz", "Tx", "Ty", "Tz"]
POSE_NAMES = ["dx", "dy", "dz", "dyaw"]
# LeRobot's DEFAULT_FEATURES: every frame row has them.
INDEX_FEATURES: dict[str, dict[str, Any]] = {
    "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    "frame_index": {"dtype": "int64", "shape": [1], "names": None},
    "episode_index": {"dtype": "int64", "shape": [1], "names": None},
    "index": {"dtype": "int64", "shape": [1], "names": None},
    "task_index": {"dtype": "int64", "shape": [1], "names": None},
}
# LeRobot feature -> store key, for the per-step columns that are not the image
COLUMNS: dict[str, tuple[str, dict[str, Any]]] = {
    WRENCH: ("wrench", {"dtype": "float32", "shape": [6], "names": WRENCH_NAMES}),
    STATE: ("wrench", {"dtype": "float32", "shape": [6], "names": WRENCH_NAMES}),
    ACTION: ("action", {"dtype": "float32", "shape": [6], "names": WRENCH_NAMES}),
    "privileged_pose": ("privileged_pose", {"dtype": "float32", "shape": [4], "names": POSE_NAMES}),
    "time": ("time", {"dtype": "float64", "shape": [1], "names": None}),
}


class LeRobotFormatError(ValueError):
    """A LeRobot dataset this module cannot read, or whose features do not map onto the store's."""


@dataclass(frozen=True)
class ExportSummary:
    out: Path
    episodes: int
    frames: int
    fps: int
    data_files: int
    video_files: int


@dataclass(frozen=True)
class ImportSummary:
    out: Path
    episodes: int
    frames: int
    checksums_matched: int
    """Episodes whose recomputed checksum equals the connector_bc/checksum column (0 when the
    dataset has none, e.g. one recorded by LeRobot)."""
    checksums_known: int


# -- helpers -------------------------------------------------------------------------------------
def _next_file(chunk: int, file: int) -> tuple[int, int]:
    """LeRobot's update_chunk_file_indices."""
    return (chunk + 1, 0) if file + 1 == CHUNKS_SIZE else (chunk, file + 1)


def _task(connector: str) -> str:
    return f"insert the {connector} connector"


def _stats(values: np.ndarray) -> dict[str, list]:
    """LeRobot's get_feature_stats over axis 0: (T, D) -> (D,) each, (T,) -> (1,) each."""
    v = np.asarray(values, dtype=np.float64)
    v = v.reshape(len(v), -1)
    out = {"min": v.min(0), "max": v.max(0), "mean": v.mean(0), "std": v.std(0)}
    out.update({f"q{round(q * 100):02d}": np.quantile(v, q, axis=0) for q in QUANTILES})
    stats = {k: x.tolist() for k, x in out.items()}
    stats["count"] = [len(v)]
    return stats


def _image_stats(frames: np.ndarray) -> dict[str, list]:
    """Per-channel stats in [0, 1], shape (3, 1, 1), as LeRobot keeps them for images."""
    flat = _stats(frames.reshape(len(frames), -1).reshape(-1, 1) / 255.0)
    return {k: (v if k == "count" else [[[v[0]]]] * 3) for k, v in {**flat, "count": [len(frames)]}.items()}


def _merge_stats(parts: list[dict[str, list]]) -> dict[str, list]:
    """LeRobot's aggregate_feature_stats: exact min/max/mean/std; quantiles count-weighted."""
    counts = np.array([p["count"][0] for p in parts], dtype=np.float64)
    w = counts / counts.sum()
    arr = {k: np.array([p[k] for p in parts], dtype=np.float64) for k in parts[0] if k != "count"}
    shape = (-1,) + (1,) * (arr["mean"].ndim - 1)
    mean = (arr["mean"] * w.reshape(shape)).sum(0)
    var = ((arr["std"] ** 2 + (arr["mean"] - mean) ** 2) * w.reshape(shape)).sum(0)
    out = {"min": arr["min"].min(0), "max": arr["max"].max(0), "mean": mean, "std": np.sqrt(var)}
    out.update({k: (v * w.reshape(shape)).sum(0) for k, v in arr.items() if k.startswith("q")})
    merged = {k: v.tolist() for k, v in out.items()}
    merged["count"] = [int(counts.sum())]
    return merged


def _features(height: int, width: int, fps: int) -> dict[str, dict[str, Any]]:
    camera = {
        "dtype": "video",
        "shape": [height, width, 3],
        "names": ["height", "width", "channels"],
        "info": {"video.height": height, "video.width": width, "video.codec": "h264", "video.pix_fmt": "yuvj444p",
                 "video.is_depth_map": False, "video.fps": fps, "video.channels": 3, "has_audio": False},
    }
    return {CAMERA: camera, **{name: dict(ft) for name, (_, ft) in COLUMNS.items()}, **INDEX_FEATURES}


class _VideoFile:
    """One mp4 of back-to-back episodes: H.264 lossless, so the grey values come back exactly."""

    def __init__(self, path: Path, fps: int, height: int, width: int) -> None:
        import av
        from av.video.reformatter import ColorRange

        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.frames = 0
        self._range = ColorRange.JPEG  # full range: limited range would map 0..255 onto 16..235
        self._container = av.open(str(path), "w")
        # qp 0 is lossless in x264; 4:4:4 keeps full resolution in every plane
        self._stream = self._container.add_stream("libx264", rate=fps, options={"qp": "0", "preset": "veryfast"})
        self._stream.width, self._stream.height, self._stream.pix_fmt = width, height, "yuv444p"
        self._stream.codec_context.color_range = self._range

    def add(self, frames: np.ndarray) -> None:  # (T, H, W) uint8
        import av

        for img in frames:
            frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="gray")
            frame = frame.reformat(format="yuv444p", dst_color_range=self._range)
            frame.pts = self.frames
            for packet in self._stream.encode(frame):
                self._container.mux(packet)
            self.frames += 1

    def close(self) -> None:
        for packet in self._stream.encode():
            self._container.mux(packet)
        self._container.close()


# -- export --------------------------------------------------------------------------------------
def export_lerobot(store_path: str | Path, out: str | Path) -> ExportSummary:
    """Write the committed episodes of the store at ``store_path`` as a LeRobot v3.0 dataset at ``out``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    store = DemoStore.open(store_path, mode="r")
    out = Path(out)
    if out.exists():
        raise FileExistsError(f"{out}: already exists; give a new --out")
    if store.n_episodes == 0:
        raise ValueError(f"{store.path}: meta/episode_ends = []: the store has no committed episode to export")
    fps_value = float(store.attrs.get("control_hz", 20))
    if fps_value != int(fps_value):
        raise ValueError(f"{store.path}/zarr.json: attrs.control_hz = {fps_value}: LeRobot needs an integer fps")
    fps = int(fps_value)
    height, width = store.image_size
    features = _features(height, width, fps)
    table = store.episodes_table()
    tasks = sorted({_task(c) for c in table["connector"].tolist()})
    task_index = {t: i for i, t in enumerate(tasks)}

    # written into OUT.partial and renamed at the end: an interrupted export leaves no OUT that
    # LeRobot would half-read
    tmp = out.with_name(out.name + ".partial")
    if tmp.exists():
        shutil.rmtree(tmp)
    (tmp / "meta").mkdir(parents=True)

    data_schema = pa.schema(
        [(name, _arrow_type(pa, ft)) for name, (_, ft) in COLUMNS.items()]
        + [(name, _arrow_type(pa, ft)) for name, ft in INDEX_FEATURES.items()]
    )
    data_loc, video_loc = (0, 0), (0, 0)
    writer = _parquet_writer(pq, tmp / DATA_PATH.format(chunk_index=0, file_index=0), data_schema)
    video = _VideoFile(tmp / VIDEO_PATH.format(video_key=CAMERA, chunk_index=0, file_index=0), fps, height, width)
    episodes: list[dict[str, Any]] = []
    all_stats: list[dict[str, dict[str, list]]] = []
    n_data_files = n_video_files = 1
    first = 0
    try:
        for e in range(store.n_episodes):
            ep = store.episode(e)
            steps = len(ep["action"])
            frame_index = np.arange(steps, dtype=np.int64)
            task = _task(str(table["connector"][e]))
            columns: dict[str, np.ndarray] = {name: ep[key] for name, (key, _) in COLUMNS.items()}
            columns.update({
                "timestamp": (frame_index / fps).astype(np.float32),
                "frame_index": frame_index,
                "episode_index": np.full(steps, e, dtype=np.int64),
                "index": first + frame_index,
                "task_index": np.full(steps, task_index[task], dtype=np.int64),
            })
            writer.write_table(pa.table({n: _arrow_column(pa, columns[n], data_schema.field(n).type)
                                         for n in data_schema.names}, schema=data_schema))  # one row group
            from_ts = video.frames / fps
            video.add(ep["image"])
            ep_stats = {name: _stats(columns[name]) for name in data_schema.names}
            ep_stats[CAMERA] = _image_stats(ep["image"])
            all_stats.append(ep_stats)
            row: dict[str, Any] = {
                "episode_index": e, "tasks": [task], "length": steps,
                "data/chunk_index": data_loc[0], "data/file_index": data_loc[1],
                "dataset_from_index": first, "dataset_to_index": first + steps,
                f"videos/{CAMERA}/chunk_index": video_loc[0], f"videos/{CAMERA}/file_index": video_loc[1],
                f"videos/{CAMERA}/from_timestamp": from_ts, f"videos/{CAMERA}/to_timestamp": video.frames / fps,
                "meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0,
            }  # fmt: skip
            row.update({f"{EPISODE_PREFIX}{k}": _plain(v[e]) for k, v in table.items()})
            row.update({f"stats/{f}/{k}": v for f, s in ep_stats.items() for k, v in s.items()})
            episodes.append(row)
            first += steps
            # a new file once this one is past LeRobot's size limit, as its writer does
            if e + 1 < store.n_episodes and video.path.stat().st_size >= VIDEO_FILE_MB << 20:
                video.close()
                video_loc = _next_file(*video_loc)
                video = _VideoFile(tmp / VIDEO_PATH.format(video_key=CAMERA, chunk_index=video_loc[0],
                                                           file_index=video_loc[1]), fps, height, width)
                n_video_files += 1
            data_path = tmp / DATA_PATH.format(chunk_index=data_loc[0], file_index=data_loc[1])
            if e + 1 < store.n_episodes and data_path.stat().st_size >= DATA_FILE_MB << 20:
                writer.close()
                data_loc = _next_file(*data_loc)
                writer = _parquet_writer(pq, tmp / DATA_PATH.format(chunk_index=data_loc[0], file_index=data_loc[1]),
                                         data_schema)
                n_data_files += 1
    finally:
        writer.close()
        video.close()

    ep_path = tmp / EPISODES_PATH.format(chunk_index=0, file_index=0)
    ep_path.parent.mkdir(parents=True)
    pq.write_table(pa.Table.from_pylist(episodes), ep_path)
    pq.write_table(_tasks_table(pa, tasks), tmp / "meta/tasks.parquet")
    stats = {f: _merge_stats([s[f] for s in all_stats]) for f in all_stats[0]}
    (tmp / "meta/stats.json").write_text(json.dumps(stats, indent=2))
    info = {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": store.attrs.get("robot_type"),
        "total_episodes": store.n_episodes,
        "total_frames": store.n_steps,
        "total_tasks": len(tasks),
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": DATA_FILE_MB,
        "video_files_size_in_mb": VIDEO_FILE_MB,
        "fps": fps,
        "splits": _splits(table["split"]),
        "data_path": DATA_PATH,
        "video_path": VIDEO_PATH,
        "features": features,
    }
    (tmp / "meta/info.json").write_text(json.dumps(info, indent=2))
    failed = store.failed_table()
    extra = {
        "format": schema.FORMAT,
        "format_version": store.format_version,
        "source": str(store.path),
        "attrs": store.attrs,
        "start_poses": {k: v.tolist() for k, v in store.start_poses().items()},
        "planner": store.planner_config(),
        "failed_attempts": {k: [_plain(x) for x in v] for k, v in failed.items()},
        "mapping": {name: key for name, (key, _) in COLUMNS.items()} | {CAMERA: "image"},
    }
    (tmp / EXTRA_FILE).write_text(json.dumps(extra, indent=2))
    tmp.rename(out)
    return ExportSummary(out, store.n_episodes, store.n_steps, fps, n_data_files, n_video_files)


def _tasks_table(pa, tasks: list[str]):
    """meta/tasks.parquet as LeRobot writes it with pandas: the task text is the DataFrame's index
    (LeRobot looks a frame's task up as ``tasks.iloc[task_index].name``). pandas is no dependency of
    ours, so the "pandas" schema note that makes "task" the index on reading is written here."""
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode", "numpy_type": "object",
                            "metadata": {"encoding": "UTF-8"}}],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64",
             "metadata": None},
            {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object", "metadata": None},
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.3",
    }
    table = pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()), "task": pa.array(tasks, pa.string())})
    return table.replace_schema_metadata({"pandas": json.dumps(pandas_meta)})


def _splits(splits: np.ndarray) -> dict[str, str]:
    """LeRobot's splits are episode ranges "a:b"; a split whose episodes are not one range is left
    out (the connector_bc/split column still has every episode's split)."""
    out = {}
    for name in dict.fromkeys(splits.tolist()):
        idx = np.flatnonzero(splits == name)
        if idx[-1] - idx[0] + 1 == len(idx):
            out[str(name)] = f"{idx[0]}:{idx[-1] + 1}"
    return out


def _parquet_writer(pq, path: Path, data_schema):
    path.parent.mkdir(parents=True, exist_ok=True)
    return pq.ParquetWriter(path, data_schema)


def _plain(value: Any) -> Any:
    """numpy scalar or array -> JSON / arrow friendly Python value."""
    value = np.asarray(value)
    return value.tolist() if value.ndim else value.item()


def _arrow_type(pa, ft: dict[str, Any]):
    scalar = pa.from_numpy_dtype(np.dtype(ft["dtype"]))
    return scalar if list(ft["shape"]) == [1] else pa.list_(scalar, int(ft["shape"][0]))  # fixed-size list


def _arrow_column(pa, values: np.ndarray, type_):
    if pa.types.is_fixed_size_list(type_):
        flat = np.ascontiguousarray(values, dtype=type_.value_type.to_pandas_dtype()).reshape(-1)
        return pa.FixedSizeListArray.from_arrays(pa.array(flat, type_.value_type), type_.list_size)
    return pa.array(np.asarray(values).reshape(-1), type_)


# -- import --------------------------------------------------------------------------------------
MAPPED = {CAMERA, *COLUMNS, *INDEX_FEATURES}


def _check_features(info_path: Path, features: dict[str, dict[str, Any]]) -> tuple[str, str]:
    """(the image feature, the wrench feature); a LeRobotFormatError names the first feature that
    does not map onto the store."""

    def fail(name: str, why: str) -> LeRobotFormatError:
        return LeRobotFormatError(f"{info_path}: features.{name} = {json.dumps(features.get(name))}: {why}")

    images = [k for k, ft in features.items() if ft.get("dtype") in ("video", "image")]
    if len(images) != 1:
        raise LeRobotFormatError(f"{info_path}: features = {sorted(features)}: connector-bc has one camera; "
                                 f"the dataset has {len(images)} image or video features ({images})")
    image = images[0]
    if len(features[image]["shape"]) != 3 or features[image]["shape"][2] not in (1, 3):
        raise fail(image, "expected shape (height, width, 1 or 3)")
    wrench = WRENCH if WRENCH in features else STATE
    for name in (wrench, ACTION):
        if name not in features:
            raise fail(name, f"missing: connector-bc needs {WRENCH} (or {STATE}) and {ACTION}, 6 values each")
        if list(features[name]["shape"]) != [6]:
            raise fail(name, "expected shape [6] (Fx, Fy, Fz, Tx, Ty, Tz)")
    if list(features.get("privileged_pose", {}).get("shape", [4])) != [4]:
        raise fail("privileged_pose", "expected shape [4] (dx, dy, dz, dyaw)")
    unmapped = [k for k in features if k not in MAPPED | {image}]
    if unmapped:
        raise fail(unmapped[0], f"no field of a connector-bc store maps to it (unmapped: {unmapped}; known: "
                                f"one camera, {WRENCH}, {STATE} (= the wrench), {ACTION}, privileged_pose, time)")
    return image, wrench


def _read_table(pq, paths: list[Path]):
    import pyarrow as pa

    return pa.concat_tables([pq.read_table(p) for p in paths]) if paths else None


def _decode_video(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(grey frames (N, H, W) uint8, their timestamps in s) of one video file."""
    import av

    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        frames, times = [], []
        for frame in container.decode(stream):
            frames.append(frame.to_ndarray(format="gray"))  # our export: Y is the grey value, exactly
            times.append(float(frame.pts * stream.time_base))
    return np.stack(frames), np.asarray(times)


def _column(table, name: str, width: int | None) -> np.ndarray:
    col = table.column(name).combine_chunks()
    if width is None:
        return col.to_numpy(zero_copy_only=False)
    return np.asarray(col.flatten().to_numpy(zero_copy_only=False)).reshape(-1, width)


def import_lerobot(src: str | Path, out: str | Path, *, connector: str = "unknown", setup: str = "unknown",
                   source: str = "spacemouse") -> ImportSummary:
    """A store at ``out`` from the LeRobot v3 dataset at ``src``. ``connector``, ``setup`` and
    ``source`` fill the episode metadata that only our own exports carry (connector_bc/* columns)."""
    import pyarrow.parquet as pq

    src, out = Path(src), Path(out)
    info_path = src / "meta/info.json"
    if not info_path.exists():
        raise FileNotFoundError(f"{info_path}: not found; {src} is not a LeRobot dataset")
    info = json.loads(info_path.read_text())
    version = str(info.get("codebase_version"))
    if not version.startswith("v3."):
        raise LeRobotFormatError(f"{info_path}: codebase_version = {version!r}: only v3.x is read "
                                 f"(LeRobot converts v2.1 with lerobot.scripts.convert_dataset_v21_to_v30)")
    if out.exists():
        raise FileExistsError(f"{out}: already exists; give a new --out")
    features = info["features"]
    image_key, wrench_key = _check_features(info_path, features)
    height, width = (int(v) for v in features[image_key]["shape"][:2])
    fps = int(info["fps"])
    episodes = _read_table(pq, sorted((src / "meta/episodes").glob("*/*.parquet")))
    data = _read_table(pq, sorted((src / "data").glob("*/*.parquet")))
    if episodes is None or data is None:
        raise LeRobotFormatError(f"{src}: no meta/episodes/*/*.parquet or data/*/*.parquet")
    ep_rows = sorted(episodes.select([c for c in episodes.column_names if not c.startswith("stats/")]).to_pylist(),
                     key=lambda r: r["episode_index"])
    order = np.argsort(_column(data, "index", None), kind="stable")
    data = data.take(order)
    extra_path = src / EXTRA_FILE
    extra = json.loads(extra_path.read_text()) if extra_path.exists() else {}
    attrs = {k: v for k, v in extra.get("attrs", {}).items() if k not in ("format", "format_version", "image_size")}
    attrs = attrs or {"connector": connector, "setup": setup, "control_hz": fps}
    attrs["imported_from"] = {"format": "lerobot", "path": str(src), "codebase_version": version}

    store = DemoStore.create(out, image_size=(height, width), attrs=attrs)
    if extra.get("start_poses"):
        store.set_start_poses({k: np.asarray(v, dtype=np.float64).reshape(-1, 4) for k, v in extra["start_poses"].items()},
                              extra.get("planner") or {})
    failed = extra.get("failed_attempts") or {}
    for i in range(len(failed.get(schema.FAILED_COMMIT, []))):
        store.add_failed_attempt(FailedAttempt(**{k: (tuple(v[i]) if k == "start_pose" else v[i])
                                                  for k, v in failed.items()}))
    videos: dict[Path, tuple[np.ndarray, np.ndarray]] = {}  # decoded once per file
    matched = known = 0
    for row in ep_rows:
        lo, hi = int(row["dataset_from_index"]), int(row["dataset_to_index"])
        rows = data.slice(lo, hi - lo)
        if not np.array_equal(_column(rows, "episode_index", None), np.full(hi - lo, row["episode_index"])):
            raise LeRobotFormatError(f"{src}: episode {row['episode_index']}: rows {lo}:{hi} of data/ are not "
                                     f"all this episode's (dataset_from_index / dataset_to_index)")
        wrench = _column(rows, wrench_key, 6).astype(np.float32)
        if wrench_key == WRENCH and STATE in features and not np.array_equal(_column(rows, STATE, 6), wrench):
            # the store has one low-dimensional input; a state that is not the wrench would be lost
            raise LeRobotFormatError(f"{info_path}: features.{STATE} = {json.dumps(features[STATE])}: differs from "
                                     f"{WRENCH} in episode {row['episode_index']}; connector-bc maps both to the wrench")
        step = {
            "wrench": wrench,
            "action": _column(rows, ACTION, 6).astype(np.float32),
            "time": (_column(rows, "time", None) if "time" in features
                     else _column(rows, "timestamp", None)).astype(np.float64),
            "privileged_pose": (_column(rows, "privileged_pose", 4) if "privileged_pose" in features
                                else np.full((hi - lo, 4), np.nan)).astype(np.float32),  # NaN: not known
            "image": _images(src, info, features, image_key, row, rows, videos, fps),
        }
        ours = {k[len(EPISODE_PREFIX):]: v for k, v in row.items() if k.startswith(EPISODE_PREFIX)}
        meta = EpisodeMeta(
            connector=ours.get("connector", connector), setup=ours.get("setup", setup),
            source=ours.get("source", source), split=ours.get("split", "train"),
            pose_index=int(ours.get("pose_index", row["episode_index"])),
            start_pose=tuple(ours.get("start_pose", [math.nan] * 4)), success=bool(ours.get("success", True)),
            seed=int(ours.get("seed", 0)), attempt=int(ours.get("attempt", 0)),
        )  # fmt: skip
        index = store.add_episode(step, meta)
        if ours.get("checksum"):
            known += 1
            matched += store.episodes_table()["checksum"][index] == ours["checksum"]
    return ImportSummary(out, store.n_episodes, store.n_steps, int(matched), known)


def _images(src: Path, info: dict, features: dict, key: str, row: dict, rows, videos: dict, fps: int) -> np.ndarray:
    """The episode's frames as grey (T, H, W) uint8: from its video span, or from embedded images."""
    steps = rows.num_rows
    if features[key]["dtype"] == "image":  # PNG bytes in the parquet rows
        import cv2

        cells = rows.column(key).to_pylist()
        return np.stack([cv2.imdecode(np.frombuffer(c["bytes"], np.uint8), cv2.IMREAD_GRAYSCALE) for c in cells])
    path = src / info["video_path"].format(video_key=key, chunk_index=row[f"videos/{key}/chunk_index"],
                                           file_index=row[f"videos/{key}/file_index"])
    if path not in videos:
        videos.clear()  # episodes come in file order: keep one file's frames in memory
        videos[path] = _decode_video(path)
    frames, times = videos[path]
    wanted = row[f"videos/{key}/from_timestamp"] + _column(rows, "timestamp", None).astype(np.float64)
    # the nearest frame by time (times are sorted: frames decode in presentation order)
    right = np.clip(np.searchsorted(times, wanted), 1, len(times) - 1)
    nearest = np.where(np.abs(times[right - 1] - wanted) <= np.abs(times[right] - wanted), right - 1, right)
    off = float(np.abs(times[nearest] - wanted).max()) if steps else 0.0
    # LeRobot's own tolerance (tolerance_s = 1e-4 by default): a frame further off is not this step's
    if off > 1e-4:
        raise LeRobotFormatError(f"{path}: episode {row['episode_index']}: a step's timestamp is {off:.4f} s "
                                 f"from the nearest frame (tolerance 1e-4 s)")
    return frames[nearest]
