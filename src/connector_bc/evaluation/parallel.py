"""``evaluate --workers N``: the trials of one evaluation in N spawned processes, with the same
per-trial results as one process.

Why the results can be the same: the serial loop (``runner.evaluate_controller``) seeds the env
once, at the first trial, and every later trial continues the env's ``np_random``. The env draws
exactly one number from ``np_random`` per reset (the episode's noise seed, from which its sensor
noise and every realism factor follow; ``sim/env.py``), and the start poses are given, so the
state of ``np_random`` before trial ``i`` is that of the seeded generator after ``i`` draws. The
driver computes these states without running anything and hands each trial its own, so trial
``i`` sees what it sees in the serial loop, whichever worker runs it and in whatever order. After
each trial the worker checks that the env consumed exactly that one draw, and fails loudly if a
change to the env ever breaks this (the results would silently depend on the split otherwise).

Everything else a trial depends on is reset per episode: MuJoCo's data (``mj_resetData``), the
force controller, the F/T and webcam models, and the controller (``Controller.reset``).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from connector_bc.connectors import ConnectorSpec
from connector_bc.rollout import Controller

_DRAW = 2**63
"""The env's one draw per reset: ``np_random.integers(2**63)`` (sim/env.py)."""


@dataclass(frozen=True)
class ControllerRecipe:
    """What a worker needs to build its own controller: a policy name or a run's path, since a
    loaded policy or a factory closure does not cross a spawn boundary. Calling it builds one."""

    policy: str
    """A name of ``evaluation.controllers`` or a training run's path."""
    setup: str = "positioning"
    """Picks a tuned baseline's config."""
    execution: Any = None
    """A trained run's ``policy.execution.ExecutionConfig`` (None: receding horizon)."""
    residual: str = "none"
    """A trained run's ``--residual`` (policy/residual.py): none, auto or a PATH."""
    realism: str | None = None
    """Picks a tuned baseline's config with ``setup`` (the profile the trials run under)."""

    def __call__(self, spec: ConnectorSpec) -> Controller:
        from connector_bc.evaluation.controllers import controller_factory, is_run_path

        if is_run_path(self.policy):
            from connector_bc.policy.residual import resolve_residual, run_controller
            from connector_bc.policy.runtime import load_policy

            run = Path(self.policy)
            return run_controller(load_policy(run), run, self.execution, resolve_residual(run, self.residual))
        return controller_factory(self.policy, self.setup, realism=self.realism)(spec)


def trial_rng_states(seed: int, trials: int) -> list[dict[str, Any]]:
    """The env's ``np_random`` state before each trial of the serial loop, and after the last one
    (``trials + 1`` states): the generator gymnasium seeds from ``seed``, advanced one draw per trial."""
    from gymnasium.utils import seeding

    rng, _ = seeding.np_random(seed)
    states = [rng.bit_generator.state]
    for _ in range(trials):
        rng.integers(_DRAW)
        states.append(rng.bit_generator.state)
    return states


# One env and one controller per worker process, built once by the pool's initializer.
_WORKER: dict[str, Any] = {}


def _init_worker(recipe: ControllerRecipe, spec: ConnectorSpec, setup: str, image_size: int, realism: Any,
                 threads: int) -> None:
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[var] = str(threads)
    os.environ.setdefault("MUJOCO_GL", "egl")
    import torch

    torch.set_num_threads(threads)
    from connector_bc.sim.env import ConnectorInsertionEnv
    from connector_bc.sim.robot import SimRobot

    env = ConnectorInsertionEnv(spec, setup, image_size=image_size, realism=realism)
    _WORKER.update(env=env, robot=SimRobot(env, seed=None), controller=recipe(spec))


def _run_trial(index: int, pose: np.ndarray, before: dict[str, Any], after: dict[str, Any]) -> dict[str, Any]:
    from connector_bc.evaluation.poses import pose_to_dict
    from connector_bc.rollout import run_episode

    env, robot = _WORKER["env"], _WORKER["robot"]
    rng = np.random.Generator(np.random.PCG64())
    rng.bit_generator.state = before
    env.np_random = rng  # as the serial loop leaves it after `index` trials
    result = run_episode(robot, _WORKER["controller"], pose, max_steps=env.max_steps)
    if env.np_random.bit_generator.state != after:
        raise RuntimeError(f"evaluate --workers: trial {index} drew other than one number from the env's np_random; "
                           "parallel results would differ from --workers 1 (see evaluation/parallel.py)")
    return {
        "episode": {"index": index, "start_pose": pose_to_dict(result.start_pose), "success": result.success,
                    "steps": result.steps, "failure": result.failure},
        "max_penetration": float(result.info["privileged"]["max_penetration"]),
    }


def run_trials(recipe: ControllerRecipe, spec: ConnectorSpec, setup: str, start_poses: Sequence[np.ndarray], *,
               workers: int, image_size: int, seed: int, realism: Any = None, threads: int = 1,
               progress: bool = True, label: str = "") -> tuple[list[dict[str, Any]], float]:
    """Run one episode per start pose on ``workers`` spawned processes (each with its own env and a
    ``threads``-thread controller). Returns the episodes in trial order and the deepest penetration (m)."""
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from tqdm.auto import tqdm

    if workers < 1:
        raise ValueError(f"--workers = {workers}: must be >= 1")
    states = trial_rng_states(seed, len(start_poses))
    episodes: list[dict[str, Any]] = []
    max_pen = 0.0
    # spawn, not fork: the driver may hold torch / EGL state that must not be forked
    with ProcessPoolExecutor(max_workers=min(workers, len(start_poses)), initializer=_init_worker,
                             initargs=(recipe, spec, setup, image_size, realism, threads),
                             mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = [pool.submit(_run_trial, i, np.asarray(pose), states[i], states[i + 1])
                   for i, pose in enumerate(start_poses)]
        bar = tqdm(as_completed(futures), total=len(futures), desc=label or "evaluate", unit="trial",
                   disable=not progress, leave=False)
        try:
            for future in bar:
                done = future.result()
                episodes.append(done["episode"])
                max_pen = max(max_pen, done["max_penetration"])
                bar.set_postfix(success=f"{sum(e['success'] for e in episodes)}/{len(episodes)}")
        except BaseException:
            for future in futures:
                future.cancel()
            raise
    episodes.sort(key=lambda e: e["index"])
    return episodes, max_pen
