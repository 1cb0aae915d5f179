"""Roll a controller out over a set of start poses and summarise, in the JSON schema that every
policy shares (scripted, baselines and trained runs)."""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from connector_bc.connectors import ConnectorSpec
from connector_bc.evaluation.poses import pose_to_dict, random_start_poses  # re-exported: callers read them here
from connector_bc.rollout import STOP_REASONS, Controller, run_episode

ENV_FAILURES = ("jammed", "missed", "timeout", "force_limit")
FAILURE_MODES = (*ENV_FAILURES, *STOP_REASONS, "other")
"""Every unsuccessful trial falls in exactly one: the env's failure, else the run loop's stop
reason, else ``other`` (a failure this table does not know)."""


def summarise(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    successes = [e for e in episodes if e["success"]]
    failures = Counter(e["failure"] if e["failure"] in FAILURE_MODES else "other" for e in episodes if not e["success"])
    return {
        "success_rate": len(successes) / len(episodes) if episodes else 0.0,
        "trials": len(episodes),
        "successes": len(successes),
        "mean_steps_success": float(np.mean([e["steps"] for e in successes])) if successes else None,
        "failures": {mode: failures.get(mode, 0) for mode in FAILURE_MODES},
    }


def evaluate_controller(
    make_controller: Callable[[ConnectorSpec], Controller],
    spec: ConnectorSpec,
    setup: str,
    start_poses: np.ndarray,
    *,
    image_size: int = 64,
    seed: int = 0,
    video_dir: Path | None = None,
    progress: bool = True,
    label: str = "",
    realism=None,
    workers: int = 1,
    threads: int = 1,
) -> dict[str, Any]:
    """Run one episode per start pose. With ``video_dir``, every failure and the first success are
    written as MP4 videos with the wrench plot beside the frames. ``realism``: a profile or spec
    string (sim/realism.py; default ideal); the result records its spec.

    ``workers`` > 1 runs the trials in that many spawned processes (evaluation/parallel.py), each
    with its own env and a ``threads``-thread controller; ``make_controller`` must then be a
    ``ControllerRecipe``. Every trial gets the env state it has here, so the per-trial results equal
    those of one worker, and one worker is this loop, unchanged."""
    if workers > 1:
        return _evaluate_parallel(make_controller, spec, setup, start_poses, image_size=image_size, seed=seed,
                                  video_dir=video_dir, progress=progress, label=label, realism=realism,
                                  workers=workers, threads=threads)
    from tqdm.auto import tqdm

    from connector_bc.evaluation.video import EpisodeVideo
    from connector_bc.sim.env import ConnectorInsertionEnv
    from connector_bc.sim.robot import SimRobot

    env = ConnectorInsertionEnv(spec, setup, image_size=image_size, realism=realism,
                                render_mode="rgb_array" if video_dir else None, render_size=320)
    robot = SimRobot(env, seed=seed)
    controller = make_controller(spec)
    episodes: list[dict[str, Any]] = []
    wrote_success = False
    max_pen = 0.0
    bar = tqdm(start_poses, desc=label or "evaluate", unit="trial", disable=not progress, leave=False)
    try:
        for i, pose in enumerate(bar):
            video = EpisodeVideo() if video_dir else None
            on_step = (lambda t, obs, action, info: video.add(env.render(), obs["wrench"])) if video else None
            result = run_episode(robot, controller, pose, on_step=on_step, max_steps=env.max_steps)
            max_pen = max(max_pen, result.info["privileged"]["max_penetration"])
            episodes.append({
                "index": i,
                "start_pose": pose_to_dict(result.start_pose),
                "success": result.success,
                "steps": result.steps,
                "failure": result.failure,
            })
            if video is not None and (not result.success or not wrote_success):
                outcome = "success" if result.success else result.failure
                path = Path(video_dir) / f"trial{i:03d}_{outcome}.mp4"
                video.write(path, title=f"{label} trial {i}: {outcome}")
                episodes[-1]["video"] = str(path)
                wrote_success |= result.success
            done = sum(e["success"] for e in episodes)
            bar.set_postfix(success=f"{done}/{len(episodes)}")
    finally:
        env.close()
    summary = summarise(episodes)
    summary["max_penetration_mm"] = max_pen * 1e3
    summary["realism"] = env.realism.spec
    summary["episodes"] = episodes
    return summary


def _evaluate_parallel(make_controller, spec: ConnectorSpec, setup: str, start_poses: np.ndarray, *,
                       image_size: int, seed: int, video_dir: Path | None, progress: bool, label: str, realism,
                       workers: int, threads: int) -> dict[str, Any]:
    from connector_bc.evaluation.parallel import ControllerRecipe, run_trials
    from connector_bc.sim.realism import resolve_realism

    if video_dir is not None:
        # "every failure and the first success" needs the trials in order, in one process
        raise ValueError(f"--workers {workers}: --video-dir needs --workers 1")
    if not isinstance(make_controller, ControllerRecipe):
        raise TypeError(f"evaluate_controller(workers={workers}): make_controller must be a ControllerRecipe "
                        f"(a worker builds its own controller), got {type(make_controller).__name__}")
    episodes, max_pen = run_trials(make_controller, spec, setup, start_poses, workers=workers, image_size=image_size,
                                   seed=seed, realism=realism, threads=threads, progress=progress, label=label)
    summary = summarise(episodes)
    summary["max_penetration_mm"] = max_pen * 1e3
    summary["realism"] = resolve_realism(realism).spec
    summary["episodes"] = episodes
    return summary
