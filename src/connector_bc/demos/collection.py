"""The collection loop behind ``connector-bc collect``: planned poses -> recorded episodes in a store.

- Work order: the training poses, then the validation poses, each in planned order. A pose that
  already has a committed episode is skipped (that is what ``--resume`` continues from).
- Retry policy: a failed attempt is recorded in ``meta/failed_attempts`` (start pose, failure mode,
  seed) and the same pose is tried again with a new controller seed, up to ``max_attempts``
  attempts in total (counted across resumed runs). A pose that fails every attempt is given up and
  reported; its failures stay in the store.
- An episode the operator discards (teleop discard key/button) is not an attempt: the same
  attempt starts again.
- Stopping: :class:`GracefulStop` turns the first SIGINT/SIGTERM into a flag. The episode in
  progress is discarded, every committed episode stays. A second signal raises KeyboardInterrupt.
"""

from __future__ import annotations

import signal
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from connector_bc.data.store import DemoStore, EpisodeMeta, FailedAttempt
from connector_bc.demos.recorder import Controller, Episode, RecorderConfig, record_episode

SPLIT_IDS = {"train": 0, "val": 1}


class GracefulStop:
    """Context manager: SIGINT/SIGTERM set ``self.requested`` instead of killing the process."""

    def __init__(self, signals: tuple[int, ...] = (signal.SIGINT, signal.SIGTERM)) -> None:
        self.signals = signals
        self.requested: int | None = None
        self._previous: dict[int, Any] = {}

    def _handle(self, signum: int, frame: Any) -> None:
        if self.requested is not None:
            raise KeyboardInterrupt
        self.requested = signum

    def __call__(self) -> bool:
        return self.requested is not None

    def __enter__(self) -> GracefulStop:
        for s in self.signals:
            self._previous[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc: Any) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)


def attempt_seed(base_seed: int, split: str, pose_index: int, attempt: int) -> int:
    """A controller seed per (split, pose, attempt): retries and resumed runs get new seeds."""
    state = np.random.SeedSequence([base_seed, SPLIT_IDS[split], pose_index, attempt]).generate_state(1)
    return int(state[0] & 0x7FFFFFFF)


@dataclass
class CollectResult:
    recorded: int = 0
    failed: int = 0
    skipped: int = 0
    given_up: list[tuple[str, int]] = field(default_factory=list)
    stopped: bool = False


@dataclass(frozen=True)
class CollectJob:
    connector: str
    setup: str
    source: str
    max_attempts: int = 3
    seed: int = 0
    recorder: RecorderConfig = RecorderConfig()

    def __post_init__(self) -> None:
        if self.max_attempts < 1:
            raise ValueError(f"max_attempts must be >= 1, got {self.max_attempts}")


def pending_poses(store: DemoStore, max_attempts: int) -> tuple[list[tuple[str, int, int]], int, list]:
    """([(split, pose_index, first attempt number)], n done, [(split, index) given up before])."""
    table = store.episodes_table()
    done = set(zip(table["split"].tolist(), table["pose_index"].tolist()))
    failed = store.failed_table()
    failures: dict[tuple[str, int], int] = {}
    for s, i in zip(failed["split"].tolist(), failed["pose_index"].tolist()):
        failures[(s, int(i))] = failures.get((s, int(i)), 0) + 1
    work, given_up = [], []
    poses = store.start_poses()
    for split in ("train", "val"):
        for index in range(len(poses[split])):
            if (split, index) in done:
                continue
            tried = failures.get((split, index), 0)
            if tried >= max_attempts:
                given_up.append((split, index))
            else:
                work.append((split, index, tried))
    return work, len(done), given_up


def collect_demos(
    store: DemoStore,
    env: Any,
    make_controller: Callable[[int], Controller],
    job: CollectJob,
    *,
    should_stop: Callable[[], bool] = lambda: False,
    on_step: Callable[[dict, dict], None] | None = None,
    on_attempt: Callable[[Episode, bool], None] | None = None,
) -> CollectResult:
    """Record every pending planned pose into ``store``. ``on_attempt(episode, recorded)`` after
    each finished attempt (for a progress bar)."""
    poses = store.start_poses()
    work, done, given_up = pending_poses(store, job.max_attempts)
    result = CollectResult(skipped=done, given_up=list(given_up))
    for split, index, first_attempt in work:
        pose = poses[split][index]
        attempt = first_attempt
        while attempt < job.max_attempts:
            seed = attempt_seed(job.seed, split, index, attempt)
            episode = record_episode(
                env, make_controller(seed), pose, config=job.recorder, should_stop=should_stop, on_step=on_step
            )
            if episode is None:
                if should_stop():  # stopped mid-episode: it is discarded, committed ones stay
                    result.stopped = True
                    return result
                continue  # discarded by the operator: the same attempt starts again
            if episode.success:
                meta = EpisodeMeta(
                    connector=job.connector, setup=job.setup, source=job.source, split=split,
                    pose_index=index, start_pose=tuple(pose), success=True, seed=seed, attempt=attempt,
                )  # fmt: skip
                store.add_episode(episode.data, meta)
                result.recorded += 1
            else:
                store.add_failed_attempt(
                    FailedAttempt(
                        split=split, pose_index=index, start_pose=tuple(pose), failure=str(episode.failure),
                        steps=episode.steps, seed=seed, source=job.source, attempt=attempt,
                    )  # fmt: skip
                )
                result.failed += 1
            if on_attempt is not None:
                on_attempt(episode, episode.success)
            if should_stop():
                result.stopped = True
                return result
            if episode.success:
                break
            attempt += 1
        else:
            result.given_up.append((split, index))
    return result
