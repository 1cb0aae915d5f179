"""Episodes in Rerun: ``connector-bc view RUN_OR_STORE [--episode N]`` and ``evaluate --rerun``.

What one episode shows, under ``<prefix>/`` (ENTITIES):

| entity | what | from |
|---|---|---|
| camera | the grey camera image | data/image, obs["image"] |
| wrench/<axis>/measured | measured wrench, N or N·m (it is the reaction: pushing in reads Fz < 0) | data/wrench |
| wrench/<axis>/target | target wrench = action x max_wrench (10 N, 1 N·m at 1) | data/action |
| tcp_pose/{dx_mm,dy_mm,dz_mm,dyaw_deg} | tip pose relative to the socket, where known | data/privileged_pose, info["tcp_pose"] |
| depth_mm | insertion depth, max(0, -dz) | the same pose |
| actor | who acted: the episode's source (policy, expert, spacemouse ...); per step, policy or operator, in an intervention episode | meta/episodes/source, data/actor |
| outcome | success, or the failure mode, and the final depth, at the last step | meta, evaluate's result |
| episode | the episode's metadata, as text (static) | meta/episodes |

Timelines: ``step`` (control step) and ``time`` (the stored time, s).
"""

from __future__ import annotations

import math
import os
import shutil
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

APP_ID = "connector_bc"
AXES = ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")
POSE = (("dx_mm", 1e3), ("dy_mm", 1e3), ("dz_mm", 1e3), ("dyaw_deg", 180 / math.pi))
ENTITIES = ("camera", *(f"wrench/{a}/{k}" for a in AXES for k in ("measured", "target")),
            *(f"tcp_pose/{n}" for n, _ in POSE), "depth_mm", "actor", "outcome", "episode")


def max_wrench() -> np.ndarray:
    """(6,) N and N·m at action 1: the twin's force controller scale (sim/env.py's action table)."""
    from connector_bc.sim.force_controller import ForceControllerConfig

    return ForceControllerConfig().max_wrench


def new_recording(name: str):
    import rerun as rr

    return rr.RecordingStream(APP_ID, recording_id=name)


def open_viewer_or_save(rec, default_path: Path, save: Path | None) -> Path | None:
    """Spawn a viewer where a display is; else (or with ``save``) write an .rrd. Returns the file
    written, None when a viewer was spawned. Rerun buffers what is logged before the sink is set."""
    if save is None and (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) and shutil.which("rerun"):
        rec.spawn()
        return None
    path = Path(save or default_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec.save(path)
    return path


def how_to_open(path: Path) -> str:
    return (f"no viewer here; saved {path}. Open it where there is a display with `rerun {path}` "
            f"(pip install rerun-sdk==0.46.1 gives the `rerun` viewer; the version must match)")


@dataclass
class EpisodeLogger:
    """Logs one episode step by step under ``prefix`` (evaluate --rerun logs while the trial runs)."""

    rec: Any
    prefix: str
    actor: str | None = None

    def __post_init__(self) -> None:
        import rerun as rr

        self._scale = max_wrench()
        for axis in AXES:
            self.rec.log(f"{self.prefix}/wrench/{axis}/measured", rr.SeriesLines(names=f"{axis} measured"), static=True)
            self.rec.log(f"{self.prefix}/wrench/{axis}/target", rr.SeriesLines(names=f"{axis} target"), static=True)
        self._last_actor: str | None = None
        self.steps = 0
        self.last_depth: float | None = None

    def step(self, t: int, *, image: np.ndarray, wrench: np.ndarray, action: np.ndarray, time: float | None = None,
             tcp_pose: np.ndarray | None = None, actor: str | None = None) -> None:
        import rerun as rr

        p = self.prefix
        self.rec.set_time("step", sequence=int(t))
        if time is not None and np.isfinite(time):
            self.rec.set_time("time", duration=float(time))
        self.rec.log(f"{p}/camera", rr.Image(np.asarray(image, dtype=np.uint8)))
        target = np.asarray(action, dtype=np.float64) * self._scale
        for i, axis in enumerate(AXES):
            self.rec.log(f"{p}/wrench/{axis}/measured", rr.Scalars(float(wrench[i])))
            self.rec.log(f"{p}/wrench/{axis}/target", rr.Scalars(float(target[i])))
        if tcp_pose is not None and np.all(np.isfinite(tcp_pose)):  # NaN: a robot that reports none
            for (name, scale), value in zip(POSE, tcp_pose, strict=True):
                self.rec.log(f"{p}/tcp_pose/{name}", rr.Scalars(float(value) * scale))
            self.last_depth = max(0.0, -float(tcp_pose[2]))
            self.rec.log(f"{p}/depth_mm", rr.Scalars(self.last_depth * 1e3))
        actor = actor or self.actor
        if actor is not None and actor != self._last_actor:  # logged when it changes (interventions)
            self.rec.log(f"{p}/actor", rr.TextLog(actor, level="INFO"))
            self._last_actor = actor
        self.steps = t + 1

    def outcome(self, success: bool, failure: str | None, depth_m: float | None = None) -> None:
        import rerun as rr

        depth = self.last_depth if depth_m is None else depth_m
        text = "success" if success else f"failure: {failure or 'unknown'}"
        if depth is not None:
            text += f", depth {depth * 1e3:.2f} mm"
        self.rec.set_time("step", sequence=max(0, self.steps - 1))
        self.rec.log(f"{self.prefix}/outcome", rr.TextLog(text, level="INFO" if success else "WARN"))

    def describe(self, meta: Mapping[str, Any]) -> None:
        import rerun as rr

        lines = "\n".join(f"- **{k}**: {v}" for k, v in meta.items())
        self.rec.log(f"{self.prefix}/episode", rr.TextDocument(lines, media_type="text/markdown"), static=True)


# -- connector-bc view ---------------------------------------------------------------------------
def resolve_store(path: Path) -> Path:
    """A store, or a `robot run --out` folder holding runlog.zarr."""
    if (path / "zarr.json").exists():
        return path
    if (path / "runlog.zarr" / "zarr.json").exists():
        return path / "runlog.zarr"
    raise FileNotFoundError(f"{path}: neither a store (no zarr.json) nor a `robot run` folder (no runlog.zarr)")


def log_store_episode(rec, store_path: Path, episode: int, prefix: str = "episode") -> dict[str, Any]:
    """Log one episode of a store or run log; returns its metadata."""
    import zarr

    from connector_bc.data.store import DemoStore, read_column

    store = DemoStore.open(store_path, mode="r")
    if not 0 <= episode < store.n_episodes:
        raise ValueError(f"{store_path}: --episode = {episode}: the store has episodes 0..{store.n_episodes - 1}")
    data = store.episode(episode)
    table = store.episodes_table()
    meta: dict[str, Any] = {k: (v[episode].tolist() if hasattr(v[episode], "tolist") else v[episode])
                            for k, v in table.items()}
    failure = None
    root = zarr.open_group(store_path, mode="r")
    runs = root["meta"].get("runs")  # a run log (robot/runlog.py) says why an episode failed
    if runs is not None and "failure" in runs:
        failure = str(read_column(runs["failure"], store.n_episodes)[episode]) or None
        meta["policy"] = str(read_column(runs["policy"], store.n_episodes)[episode])
    log = EpisodeLogger(rec, prefix, actor=str(meta["source"]))
    log.describe({"store": str(store_path), "episode": episode, **meta, **({"failure": failure} if failure else {})})
    # per step, who acted (policy or operator): an intervention episode switches between them
    actors = store.episode_actors(episode) if meta["source"] == "intervention" else None
    for t in range(len(data["action"])):
        log.step(t, image=data["image"][t], wrench=data["wrench"][t], action=data["action"][t],
                 time=float(data["time"][t]), tcp_pose=data["privileged_pose"][t],
                 actor=None if actors is None else str(actors[t]))
    log.outcome(bool(meta["success"]), failure if failure else (None if meta["success"] else "unknown"))
    return meta


# -- evaluate --rerun ----------------------------------------------------------------------------
class _LoggingController:
    """Wraps a controller: each reset starts a trial, each select_action logs the step it sees."""

    def __init__(self, inner, recorder: EvaluationRecorder, label: str) -> None:
        self.inner, self.recorder, self.label = inner, recorder, label
        self.trial = -1
        self.t = 0
        self.log: EpisodeLogger | None = None

    def __getattr__(self, name: str):  # image_size, config ... of the wrapped controller
        return getattr(self.inner, name)

    def reset(self) -> None:
        self.inner.reset()
        self.trial += 1
        self.t = 0
        self.log = self.recorder.trial_logger(self.label, self.trial)

    def select_action(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        action = self.inner.select_action(obs, info)
        self.log.step(self.t, image=obs["image"], wrench=obs["wrench"], action=np.asarray(action).reshape(6),
                      time=info.get("time"), tcp_pose=info.get("tcp_pose"))
        self.t += 1
        return action


class EvaluationRecorder:
    """``evaluate --rerun PATH``: every trial under ``<label>/trial_<i>``, in one .rrd file."""

    def __init__(self, path: Path) -> None:
        self.rec = new_recording(Path(path).stem)
        self.path = open_viewer_or_save(self.rec, Path(path), Path(path))
        self._loggers: dict[tuple[str, int], EpisodeLogger] = {}

    def wrap(self, controller, label: str):
        return _LoggingController(controller, self, _entity(label))

    def wrap_factory(self, factory, label: str):
        """evaluate_controller's make_controller(spec), with the controller wrapped."""
        wrapped = lambda spec: self.wrap(factory(spec), label)  # noqa: E731
        for name in ("image_size",):
            if hasattr(factory, name):
                setattr(wrapped, name, getattr(factory, name))
        return wrapped

    def trial_logger(self, label: str, trial: int) -> EpisodeLogger:
        log = EpisodeLogger(self.rec, f"{label}/trial_{trial:03d}", actor="policy")
        self._loggers[(label, trial)] = log
        return log

    def outcomes(self, label: str, episodes: list[dict[str, Any]]) -> None:
        """The success, failure mode and depth of every trial (from evaluate's result)."""
        for e in episodes:
            log = self._loggers.get((_entity(label), int(e["index"])))
            if log is not None:
                log.describe({"trial": e["index"], "start_pose": e["start_pose"], "steps": e["steps"]})
                log.outcome(bool(e["success"]), e.get("failure"))

    def close(self) -> str:
        self.rec.disconnect()  # flushes and closes the file, footer included
        return f"rerun: every trial in {self.path}; open it with `rerun {self.path}` (rerun-sdk==0.46.1)"


def _entity(label: str) -> str:
    import rerun as rr

    return rr.escape_entity_path_part(Path(label).name or label)
