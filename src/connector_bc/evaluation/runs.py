"""Evaluate trained runs: one seed, or every seed of a ``train --seeds`` folder, on the dataset's
stored test poses (or fresh ones from an explicit seed), with the paper's mu_SR and sigma_SR."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from connector_bc.training.trainer import DATASET_FILE


def seed_runs(path: Path) -> list[Path]:
    """``path`` itself if it is a run, else its ``seed*/`` runs."""
    path = Path(path)
    if (path / DATASET_FILE).is_file():
        return [path]
    runs = sorted(p.parent for p in path.glob(f"seed*/{DATASET_FILE}"))
    if not runs:
        raise FileNotFoundError(f"{path}: not a training run (no {DATASET_FILE}) and no seed*/ runs inside")
    return runs


def run_dataset(run: Path):
    from connector_bc.data.store import DemoStore

    record = json.loads((Path(run) / DATASET_FILE).read_text())
    path = Path(record["path"])
    if not path.exists():
        raise FileNotFoundError(f"{run}/{DATASET_FILE}: the run's dataset {path} is gone; pass --seed to evaluate "
                                "on fresh start poses and --connector/--setup")
    return DemoStore.open(path, mode="r"), record


def run_twin(run: Path, record: dict[str, Any] | None = None):
    """(connector spec, setup, realism profile) of the twin a run was trained for: those of its
    dataset, from ``RUN/dataset.json`` (``record``: that file's content, when read already)."""
    from connector_bc.connectors import spec_from_attrs
    from connector_bc.sim.realism import realism_from_attrs

    path = Path(run) / DATASET_FILE
    if record is None:
        if not path.is_file():
            raise FileNotFoundError(f"{run}: not a training run (no {DATASET_FILE})")
        record = json.loads(path.read_text())
    attrs = record["attrs"]
    if "realism_profile" not in attrs and attrs.get("realism", "ideal") != "ideal":
        attrs = {**attrs, **_store_profile(record)}
    return spec_from_attrs(attrs, str(path)), attrs.get("setup", "car_door"), realism_from_attrs(attrs)


def _store_profile(record: dict[str, Any]) -> dict[str, Any]:
    """The full profile values from the run's store: runs recorded before their dataset.json kept
    them hold only the profile's name, which means other values once its defaults move."""
    from connector_bc.data.store import DemoStore, StoreError

    try:
        attrs = DemoStore.open(record["path"], mode="r").attrs
    except (StoreError, KeyError):
        return {}
    return {"realism_profile": attrs["realism_profile"]} if "realism_profile" in attrs else {}


def evaluate_run(run: Path, trials: int, seed: int | None = None, video_dir: Path | None = None,
                 progress: bool = True, spec=None, execution=None, realism=None,
                 other_realism: bool = False, wrap=None, workers: int = 1, threads: int = 1,
                 residual: str | None = None) -> dict[str, Any]:
    """``spec``: evaluate on this connector instead of the one embedded in the run (the caller
    checked that it is meant). ``execution``: an ExecutionConfig (None: the paper's receding horizon).
    ``realism``: a profile or spec (None: the one the run's dataset was collected under); another
    one than the run's needs ``other_realism`` and is recorded as a domain shift.
    ``wrap(controller, run_name)``: wraps the controller (evaluate --rerun logs every step).
    ``workers`` > 1: the trials in that many processes, each loading the run itself with ``threads``
    torch threads (runner.evaluate_controller); the per-trial results are those of one worker.
    ``residual``: ``auto`` (RUN/residual when the run has one), ``none`` / None (BC alone) or a PATH
    (policy/residual.py); BC + residual run through the same loop, and the result names it."""
    from connector_bc.evaluation.runner import evaluate_controller, random_start_poses
    from connector_bc.policy.runtime import load_policy
    from connector_bc.sim.realism import check_same_realism, resolve_realism

    store, record = run_dataset(run)
    trained_spec, setup, trained_realism = run_twin(run, record)
    asked = trained_realism if realism is None else resolve_realism(realism)
    shifted = check_same_realism(asked, trained_realism, str(run), other_realism)
    spec = spec or trained_spec
    if seed is None:
        poses = store.start_poses()["test"]
        if len(poses) < trials:
            raise ValueError(f"{record['path']}: only {len(poses)} stored test poses, --trials {trials}; "
                             "pass --seed S to draw fresh ones")
        poses, pose_source = poses[:trials], "dataset test poses"
    else:
        poses, pose_source = random_start_poses(spec, trials, seed), f"fresh poses, seed {seed}"
    from connector_bc.policy.residual import resolve_residual, run_controller

    policy = load_policy(run)
    residual_path = resolve_residual(run, residual)
    controller = run_controller(policy, run, execution, residual_path)
    if wrap is not None:
        controller = wrap(controller, Path(run).name)
    make_controller = lambda s: controller  # noqa: E731
    if workers > 1:
        if wrap is not None:
            raise ValueError(f"--workers {workers}: --rerun needs --workers 1")
        from connector_bc.evaluation.parallel import ControllerRecipe

        make_controller = ControllerRecipe(str(run), setup, execution,
                                           residual="none" if residual_path is None else str(residual_path))
    result = evaluate_controller(make_controller, spec, setup, poses, image_size=policy.config.image_size,
                                 seed=0 if seed is None else seed, video_dir=video_dir, progress=progress,
                                 label=Path(run).name, realism=asked, workers=workers, threads=threads)
    result["trained_realism"] = trained_realism.spec
    result["realism_shift"] = shifted
    train = store.split_indices("train")
    # the demonstrations' own pace: not the interventions' or the policy's rollouts an improve store adds
    demos = train[~np.isin(store.episodes_table()["source"].astype(str)[train], ("intervention", "policy"))]
    demo_steps = store.episode_lengths[demos if len(demos) else train]
    result["mean_steps_demonstrations"] = float(np.mean(demo_steps))
    mean_bc = result["mean_steps_success"]
    result["time_ratio_vs_demonstrations"] = None if mean_bc is None else mean_bc / float(np.mean(demo_steps))
    return {"run": str(run), "connector": spec.name, "setup": setup, "poses": pose_source,
            "execution": "first" if execution is None else execution.label(),
            "residual": None if residual_path is None else str(residual_path), **result}


def aggregate(per_seed: list[dict[str, Any]]) -> dict[str, Any]:
    """The paper's mu_SR and sigma_SR: mean and (sample) std of the per-seed success rates, plus the
    pooled trials."""
    rates = np.array([r["success_rate"] for r in per_seed])
    successes = sum(r["successes"] for r in per_seed)
    trials = sum(r["trials"] for r in per_seed)
    steps = [e["steps"] for r in per_seed for e in r["episodes"] if e["success"]]
    demo = float(np.mean([r["mean_steps_demonstrations"] for r in per_seed]))
    failures: dict[str, int] = {}
    for r in per_seed:
        for mode, count in r["failures"].items():
            failures[mode] = failures.get(mode, 0) + count
    return {
        "mu_sr": float(rates.mean()),
        "sigma_sr": float(rates.std(ddof=1)) if len(rates) > 1 else 0.0,
        "seeds": len(per_seed),
        "success_rate": successes / trials,
        "successes": successes,
        "trials": trials,
        "mean_steps_success": float(np.mean(steps)) if steps else None,
        "mean_steps_demonstrations": demo,
        "time_ratio_vs_demonstrations": float(np.mean(steps)) / demo if steps else None,
        "failures": failures,
    }


def evaluate_runs(path: Path, trials: int, seed: int | None = None, video_dir: Path | None = None,
                  progress: bool = True, spec=None, execution=None, realism=None,
                  other_realism: bool = False, wrap=None, workers: int = 1, threads: int = 1,
                  residual: str | None = None) -> dict[str, Any]:
    """Every seed run of ``path`` (:func:`evaluate_run` each); ``residual`` auto picks each seed's own."""
    runs = seed_runs(path)
    if len(runs) > 1 and residual not in (None, "auto", "none"):
        raise ValueError(f"--residual {residual}: {path} holds {len(runs)} seed runs, each with its own residual "
                         "(RUN/seedS/residual); pass --residual auto or none")
    per_seed = []
    for run in runs:
        vdir = None if video_dir is None else Path(video_dir) / (run.name if len(runs) > 1 else "")
        per_seed.append(evaluate_run(run, trials, seed, vdir, progress, spec=spec, execution=execution,
                                     realism=realism, other_realism=other_realism, wrap=wrap,
                                     workers=workers, threads=threads, residual=residual))
    return {"policy": str(path), "connector": per_seed[0]["connector"], "setup": per_seed[0]["setup"],
            "poses": per_seed[0]["poses"], "realism": per_seed[0]["realism"], "execution": per_seed[0]["execution"],
            "realism_shift": any(r["realism_shift"] for r in per_seed), "residuals": [r["residual"] for r in per_seed],
            **aggregate(per_seed), "per_seed": per_seed}
