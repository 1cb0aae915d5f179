"""Per-step logs of robot runs, in the demonstration store's format (zarr v3, ReplayBuffer layout).

:class:`EpisodeBuffer` collects the :class:`~connector_bc.rollout.StepRecord` s of one episode
(``run_episode(..., on_record=buffer.add)``). :meth:`EpisodeBuffer.data` gives the store's
``STEP_KEYS`` with the recorder's alignment (step t: the observation and the target chosen from
it) and ``actor`` (who chose each step). In the twin ``privileged_pose`` is the true relative pose;
on hardware it holds the robot's own tip pose relative to the taught socket pose
(``info["tcp_pose"]``), the best estimate there is, NaN where a robot reports none.

:class:`RunLog` writes a run (``connector-bc robot run``) to a store created by
``DemoStore.create``, so ``DemoStore.open(path).episode(i)`` replays it in analysis:

```
data/<STEP_KEYS>                 wrench, image, action (= the target sent), time, privileged_pose
data/actor            (T,) uint8 who acted (format >= 3): policy, or operator under a gate
log/action_raw        (T, 6)     what the controller returned, before clamping / miss handling
log/target_wrench     (T, 6)     the commanded wrench, N and N·m (hardware; NaN in the twin)
log/latency           (T,)       observe -> command, s
log/missed            (T,)  bool deadline missed (a zero wrench was sent)
log/consecutive_misses, log/misses (T,) int64
log/dropped_frames    (T,) int64 camera frames dropped so far; log/peak_force (T,) N
meta/episodes/<fields>           as a demo store, with source = "policy", split = "test"
meta/runs/{policy,failure,stop_reason,stop_detail} (E,) str; meta/runs/misses (E,) int64
meta/episode_ends                written last: the commit
```

Root attributes: ``kind = "run_log"`` plus what the command passes (connector, policy, robot).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import zarr

from connector_bc.data import schema
from connector_bc.data.store import DemoStore, _append
from connector_bc.rollout import EpisodeResult, StepRecord

LOG_KEYS: dict[str, tuple[str, tuple[int, ...]]] = {
    "action_raw": ("float32", (6,)),
    "target_wrench": ("float32", (6,)),
    "latency": ("float64", ()),
    "missed": ("bool", ()),
    "consecutive_misses": ("int64", ()),
    "misses": ("int64", ()),
    "dropped_frames": ("int64", ()),
    "peak_force": ("float32", ()),
}
RUN_FIELDS = ("policy", "failure", "stop_reason", "stop_detail")


def _pose(info: Mapping[str, Any]) -> np.ndarray:
    """The twin's true relative pose where it has one (``info["privileged"]``), else the robot's
    own tip pose relative to the taught socket pose (``info["tcp_pose"]``), else NaN."""
    privileged = (info.get("privileged") or {}).get("relative_pose")
    pose = privileged if privileged is not None else info.get("tcp_pose", np.full(4, np.nan))
    return np.asarray(pose, np.float32).reshape(-1)[:4]


class EpisodeBuffer:
    """The StepRecords of one episode, as arrays."""

    def __init__(self) -> None:
        self.records: list[StepRecord] = []
        self.sent: list[np.ndarray] = []  # info["target_wrench"] after each step, N and N·m

    def add(self, record: StepRecord) -> None:
        """``run_episode(on_record=...)``."""
        self.records.append(record)

    def after_step(self, t: int, obs: dict, target: np.ndarray, info: dict) -> None:
        """``run_episode(on_step=...)``: the robot reports the wrench it commanded."""
        self.sent.append(np.asarray(info.get("target_wrench", np.full(6, np.nan)), np.float32).reshape(6))

    def __len__(self) -> int:
        return len(self.records)

    def data(self) -> dict[str, np.ndarray]:
        """The store's per-step keys (STEP_KEYS) and ``actor`` (who chose each step, format >= 3)."""
        r = self.records
        pose = [_pose(x.info) for x in r]
        return {
            "wrench": np.stack([np.asarray(x.obs["wrench"], np.float32) for x in r]),
            "image": np.stack([np.asarray(x.obs["image"], np.uint8) for x in r]),
            "action": np.stack([x.target for x in r]).astype(np.float32),
            "time": np.asarray([float(x.info.get("time", np.nan)) for x in r], np.float64),
            "privileged_pose": np.stack(pose),
            # the robot's own forward kinematics, as the own-motion input reads it (policy/inputs.py)
            "tcp_pose": np.stack([np.asarray(x.info.get("tcp_pose", np.full(4, np.nan)), np.float32).reshape(-1)[:4]
                                  for x in r]),
            "actor": np.asarray([schema.ACTORS.index(x.actor) for x in r], np.uint8),
        }

    def log(self) -> dict[str, np.ndarray]:
        """The extra per-step columns (LOG_KEYS) of a run log."""
        r = self.records
        nan6 = np.full(6, np.nan)
        return {
            "action_raw": np.stack([x.action for x in r]).astype(np.float32),
            "target_wrench": np.stack([self.sent[i] if i < len(self.sent) else nan6 for i in range(len(r))]
                                      ).astype(np.float32),
            "latency": np.asarray([x.latency_s for x in r], np.float64),
            "missed": np.asarray([x.missed for x in r], bool),
            "consecutive_misses": np.asarray([x.consecutive_misses for x in r], np.int64),
            "misses": np.asarray([x.misses for x in r], np.int64),
            "dropped_frames": np.asarray([int(x.info.get("dropped_frames", 0)) for x in r], np.int64),
            "peak_force": np.asarray([float(x.info.get("peak_force", np.nan)) for x in r], np.float32),
        }




class RunLog:
    """Append-only writer of a run log at ``path`` (created; must not exist)."""

    def __init__(self, path: str | Path, image_size: int, attrs: Mapping[str, Any] | None = None) -> None:
        self.path = Path(path)
        DemoStore.create(self.path, image_size=(image_size, image_size), attrs={"kind": "run_log", **dict(attrs or {})})
        self._root = zarr.open_group(self.path, mode="r+")
        log = self._root.create_group("log")
        for key, (dtype, trailing) in LOG_KEYS.items():
            log.create_array(key, shape=(0, *trailing), chunks=(schema.STEP_CHUNK, *trailing), dtype=dtype)
        runs = self._root["meta"].create_group("runs")
        for name in RUN_FIELDS:
            runs.create_array(name, shape=(0,), chunks=(schema.META_CHUNK,), dtype=str)
        runs.create_array("misses", shape=(0,), chunks=(schema.META_CHUNK,), dtype="int64")
        self.episodes = 0

    def add(self, buffer: EpisodeBuffer, result: EpisodeResult | None, *, connector: str, setup: str,
            policy: str, pose_index: int, start_pose: np.ndarray, failure: str | None = None) -> None:
        """Append one episode (``result`` None: it ended in an exception, give ``failure``)."""
        if not len(buffer):
            return
        from connector_bc.data.integrity import actor_checksum, episode_checksum

        root = self._root
        data = buffer.data()
        for key, value in data.items():
            _append(root[f"data/{key}"], value)
        for key, value in buffer.log().items():
            _append(root[f"log/{key}"], value)
        failure = result.failure if result is not None else failure
        row = {
            "connector": connector, "setup": setup, "source": "policy", "split": "test", "pose_index": pose_index,
            "start_pose": np.asarray(start_pose, np.float64).reshape(4), "success": bool(result and result.success),
            "steps": len(buffer), "seed": 0, "attempt": 0, "checksum": episode_checksum(data),
            "actor_checksum": actor_checksum(data["actor"]),
        }  # fmt: skip
        for name, col in schema.EPISODE_FIELDS.items():
            _append(root[f"meta/episodes/{name}"], np.asarray([row[name]], dtype=col.np_dtype()).reshape(1, *col.trailing))
        runs = {"policy": policy, "failure": failure or "", "stop_reason": (result.stop_reason if result else None) or "",
                "stop_detail": (result.stop_detail if result else None) or ""}
        for name, value in runs.items():
            _append(root[f"meta/runs/{name}"], np.asarray([value], dtype=np.dtypes.StringDType()))
        _append(root["meta/runs/misses"], np.asarray([result.misses if result else buffer.records[-1].misses]))
        end = (int(root["meta/episode_ends"][-1]) if root["meta/episode_ends"].shape[0] else 0) + len(buffer)
        _append(root["meta/episode_ends"], np.asarray([end], np.int64))  # the commit
        self.episodes += 1
