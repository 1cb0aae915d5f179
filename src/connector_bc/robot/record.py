"""Teleoperated demonstrations on the real robot (``connector-bc robot record``).

The SpaceMouse adapter of the twin (``demos.teleop.SpaceMouseController``) is the controller of the
one run loop (``rollout.run_episode``) on a :class:`~connector_bc.robot.ur.URRobot`, so its target
wrench drives force mode directly, with the same watchdog and limits as a policy. Start poses come
from the same planner (``demos.planner``) and are saved in the store; the work order, retries and
``--resume`` are those of ``collect`` (``demos.collection.pending_poses``). Episodes are written
in the twin's store format (``data.store.DemoStore``, source ``spacemouse``) with the recorder's
alignment (step t = the observation and the target chosen from it); ``privileged_pose`` holds the
robot's own tip pose relative to the taught socket pose.

After each attempt the operator confirms: ``y`` inserted (the episode is stored), ``n`` not
inserted (a failed attempt is counted, the pose is tried again), ``d`` discard (nothing stored,
try again), ``q`` quit. The robot's own depth reading is shown as a hint, never trusted alone.
The SpaceMouse's discard button drops the attempt in progress.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from connector_bc.data.store import DemoStore, EpisodeMeta, FailedAttempt
from connector_bc.demos.collection import pending_poses
from connector_bc.demos.recorder import EpisodeAborted
from connector_bc.robot.runlog import EpisodeBuffer
from connector_bc.rollout import Controller, EpisodeResult, Robot, RunLoopConfig, run_episode

KNOWN_FAILURES = ("jammed", "missed", "timeout", "force_limit")
Ask = Callable[[str], str]


@dataclass
class RecordResult:
    recorded: int = 0
    failed: int = 0
    discarded: int = 0
    given_up: list[tuple[str, int]] = field(default_factory=list)
    quit: bool = False


def _failure_label(result: EpisodeResult) -> str:
    label = "force_limit" if result.stop_reason == "damage_limit" else result.failure
    return label if label in KNOWN_FAILURES else "unknown"


def confirm(ask: Ask, result: EpisodeResult, where: str) -> str:
    """Ask until the operator answers y, n, d or q."""
    hint = (f"robot reads depth {result.info.get('insertion_depth', 0.0) * 1e3:.1f} mm"
            f"{', looks inserted' if result.success else ''}"
            f"{f', stopped: {result.stop_detail}' if result.stop_detail else ''}")
    while True:
        answer = ask(f"{where}: {hint}. Inserted? [y]es / [n]o / [d]iscard / [q]uit: ").strip().lower()[:1]
        if answer in ("y", "n", "d", "q"):
            return answer


def record_session(store: DemoStore, robot: Robot, teleop: Controller, *, connector: str, setup: str,
                   source: str, loop: RunLoopConfig, max_steps: int, max_attempts: int = 3,
                   ask: Ask = input, on_message: Callable[[str], None] = print) -> RecordResult:
    """Record every pending planned pose of ``store`` by teleoperation on ``robot``."""
    poses = store.start_poses()
    work, _, given_up = pending_poses(store, max_attempts)
    out = RecordResult(given_up=list(given_up))
    for split, index, first_attempt in work:
        pose = poses[split][index]
        attempt = first_attempt
        while attempt < max_attempts:
            where = f"{split} pose {index} attempt {attempt + 1}/{max_attempts}"
            on_message(f"{where}: moving to start pose {np.round(np.asarray(pose) * [1e3, 1e3, 1e3, 57.2958], 1).tolist()} "
                       "(mm, deg); teleoperate once it stops")
            buffer = EpisodeBuffer()
            try:
                result = run_episode(robot, teleop, pose, on_step=buffer.after_step, max_steps=max_steps,
                                     config=loop, on_record=buffer.add)
            except EpisodeAborted as exc:
                on_message(f"{where}: discarded ({exc})")
                out.discarded += 1
                continue
            if result.stop_reason == "interrupted":
                out.quit = True
                return out
            answer = confirm(ask, result, where) if len(buffer) else "d"
            if answer == "q":
                out.quit = True
                return out
            if answer == "d":
                out.discarded += 1
                continue
            if answer == "y":
                meta = EpisodeMeta(connector=connector, setup=setup, source=source, split=split, pose_index=index,
                                   start_pose=tuple(float(v) for v in pose), success=True, seed=0, attempt=attempt)
                store.add_episode(buffer.data(), meta)
                out.recorded += 1
                break
            store.add_failed_attempt(FailedAttempt(split=split, pose_index=index, start_pose=tuple(float(v) for v in pose),
                                                   failure=_failure_label(result), steps=len(buffer), seed=0,
                                                   source=source, attempt=attempt))
            out.failed += 1
            attempt += 1
        else:
            out.given_up.append((split, index))
    return out


def make_store(path: Any, spec: Any, setup: str, image_size: int, planner: Any, attrs: dict[str, Any]) -> DemoStore:
    """A new demo store with the planned start poses (the same planner as ``collect``)."""
    from connector_bc.demos.planner import plan_start_poses

    store = DemoStore.create(path, image_size=(image_size, image_size),
                             attrs={"connector": spec.name, "setup": setup, "control_hz": 20, **attrs})
    store.set_start_poses(plan_start_poses(spec, planner).as_dict(), planner.to_dict())
    return store
