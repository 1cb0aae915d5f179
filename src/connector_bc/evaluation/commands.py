"""``connector-bc evaluate`` and ``connector-bc tune-baseline`` (which scores its candidates with
``evaluate``'s runner: evaluation/tuning.py)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import tyro


@dataclass
class EvaluateArgs:
    """Roll a policy out in the twin from uniformly random, unseen start poses."""

    policy: str = "expert"
    """expert | blind | stride | spiral | stride-tuned | PATH to a training run (or a `train --seeds` folder)."""
    connector: str | None = None
    """A shipped connector name (see `connector-bc connectors`) or a path to a .toml spec. Default:
    car_door; for a trained run, the spec embedded in the run."""
    execute: Annotated[str, tyro.conf.arg(aliases=("--execution",))] = "first"
    """How a trained policy's chunk becomes actions (policy/execution.py): first (the paper: the
    first action of every chunk), n:N (N actions per plan, then re-plan) or ensemble[:m] (ACT's
    temporal ensembling, weight exp(-m i), m = 0.01 by default). --execution, receding and chunk:N
    are the older spellings. The result JSON records the mode."""
    realism: str | None = None
    """Realism profile of the twin (sim/realism.py): ideal | hardware, with --realism.FACTOR on|off
    for one factor. Default: a trained run's own profile (the one its dataset was collected under),
    else hardware."""
    other_realism: bool = False
    """Evaluate a trained run under another --realism than its own (a domain shift; the result
    records it)."""
    other_connector: bool = False
    """Evaluate a trained run on a --connector whose spec differs from the one it was trained on."""
    setup: Literal["car_door", "positioning"] | None = None
    """Default: car_door for the car-door connector, positioning for A-D."""
    trials: int = 30
    """J, the number of test trials."""
    seed: int | None = None
    """Draws fresh start poses from this seed. Without it: the run's stored test poses (for a trained
    run), else seed 0."""
    image_size: int | None = None
    """Camera size; default: the policy's input size, or 64 for policies that do not look."""
    json: Path | None = None
    """Write the full result (summary and every episode) here."""
    video_dir: Path | None = None
    """Write an MP4 of every failed trial and of one success here."""
    rerun: Path | None = None
    """Log every trial (camera, wrench and target wrench, TCP pose, outcome) to this .rrd file;
    open it with `rerun PATH` (viz/rerun_view.py)."""
    threads: int = 1
    """torch CPU threads for the policy. 1 by default: the simulator shares the cores, and beside
    one training job on 2 cores, 100 trials took 9 min 15 s on torch's default (2 threads) and 34 s
    on 1 thread."""
    residual: str = "auto"
    """A trained run's residual RL correction (`connector-bc finetune-rl`, docs/finetune.md): auto
    (RUN/residual when the run has one: the run is evaluated as it was last trained), none (the BC
    policy alone), or a PATH to a residual directory. BC + residual go through the same run loop and
    limits; the result JSON names the residual it used."""
    workers: int = 1
    """Run the trials in this many processes (spawned), each with its own env and a --threads
    policy; the per-trial results equal those of 1 worker (evaluation/parallel.py). Not with
    --video-dir or --rerun, which write the trials in order."""


def evaluate(argv: list[str], prog: str) -> int:
    args = tyro.cli(EvaluateArgs, args=argv, prog=prog)
    # ValueError: cli.main prints it in one line and exits 2, as every user error (a SystemExit with
    # a message exits 1); checked before the imports, which take seconds
    if args.trials < 1:
        raise ValueError(f"--trials {args.trials}: must be >= 1")
    if args.threads < 1:
        raise ValueError(f"--threads {args.threads}: must be >= 1")
    from connector_bc.connectors import default_setup, load_connector
    from connector_bc.evaluation.controllers import controller_factory
    from connector_bc.evaluation.report import print_table
    from connector_bc.evaluation.runner import evaluate_controller, random_start_poses
    from connector_bc.sim.realism import COMMAND_REALISM

    if args.workers < 1:
        raise ValueError(f"--workers {args.workers}: must be >= 1")
    for flag, value in (("--video-dir", args.video_dir), ("--rerun", args.rerun)):
        if args.workers > 1 and value is not None:
            raise ValueError(f"--workers {args.workers}: {flag} needs --workers 1 (it writes the trials in order)")
    import torch

    torch.set_num_threads(args.threads)
    from connector_bc.evaluation.controllers import is_run_path

    if is_run_path(args.policy):
        return _evaluate_runs(args, prog)
    spec = load_connector(args.connector or "car_door")
    setup = args.setup or default_setup(spec.name)
    factory = controller_factory(args.policy, setup, args.residual, realism=args.realism or COMMAND_REALISM)
    image_size = args.image_size or getattr(factory, "image_size", None) or 64
    if args.workers > 1:
        from connector_bc.evaluation.parallel import ControllerRecipe

        factory = ControllerRecipe(args.policy, setup, realism=args.realism or COMMAND_REALISM)  # one per worker
    seed = 0 if args.seed is None else args.seed
    poses = random_start_poses(spec, args.trials, seed)
    recorder = _recorder(args)
    if recorder is not None:
        factory = recorder.wrap_factory(factory, args.policy)
    result = evaluate_controller(factory, spec, setup, poses, image_size=image_size, seed=seed,
                                 video_dir=args.video_dir, label=args.policy,
                                 realism=args.realism or COMMAND_REALISM, workers=args.workers, threads=args.threads)
    if recorder is not None:
        recorder.outcomes(args.policy, result["episodes"])
        print(recorder.close())
    result = {"policy": args.policy, "connector": spec.name, "setup": setup, "seed": seed,
              "image_size": image_size, **result}
    print_table([result], f"evaluate: {args.trials} trials, seed {seed}, realism {result['realism']}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))
    return 0


def _recorder(args: EvaluateArgs):
    if args.rerun is None:
        return None
    from connector_bc.viz.rerun_view import EvaluationRecorder

    return EvaluationRecorder(args.rerun)


def _checked_connector(policy: Path, connector: str, allow_other: bool):
    """--connector for a trained run: the same spec it embeds, or --other-connector."""
    from connector_bc.connectors import load_connector, spec_from_attrs
    from connector_bc.evaluation.runs import seed_runs
    from connector_bc.training.trainer import DATASET_FILE

    spec = load_connector(connector)
    record_path = seed_runs(policy)[0] / DATASET_FILE
    trained = spec_from_attrs(json.loads(record_path.read_text())["attrs"], str(record_path))
    if trained.sha256 != spec.sha256 and not allow_other:
        raise ValueError(f"--connector {connector}: spec {spec.source} (sha256 {spec.sha256[:12]}) differs from the one "
                         f"{policy} was trained on ({trained.name}, sha256 {trained.sha256[:12]}, embedded in "
                         f"{record_path}); pass --other-connector to evaluate it there anyway")
    return spec


def _evaluate_runs(args: EvaluateArgs, prog: str) -> int:
    """A trained run (or a `train --seeds` folder): the run's connector and setup, its dataset's
    stored test poses unless --seed is given, and mu_SR / sigma_SR over seeds."""
    from connector_bc.evaluation.report import console, print_run_table
    from connector_bc.evaluation.runs import evaluate_runs

    spec = None
    if args.connector is not None:
        spec = _checked_connector(Path(args.policy), args.connector, args.other_connector)
    from connector_bc.policy.execution import ExecutionConfig

    recorder = _recorder(args)
    result = evaluate_runs(Path(args.policy), args.trials, args.seed, args.video_dir, spec=spec,
                           execution=ExecutionConfig.parse(args.execute), realism=args.realism,
                           other_realism=args.other_realism, wrap=None if recorder is None else recorder.wrap,
                           workers=args.workers, threads=args.threads, residual=args.residual)
    if recorder is not None:
        for run in result["per_seed"]:
            recorder.outcomes(Path(run["run"]).name, run["episodes"])
        print(recorder.close())
    shift = " (domain shift: another profile than the run's)" if result["realism_shift"] else ""
    residual = " + residual" if any(result["residuals"]) else ""
    print_run_table(result, f"evaluate {args.policy}{residual}: {args.trials} trials per seed ({result['poses']}), "
                            f"realism {result['realism']}{shift}")
    if args.video_dir:
        console().print(f"videos: {args.video_dir}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))
    return 0


@dataclass
class TuneBaselineArgs:
    """Tune a rule-based search on validation start poses (never the test poses) and save the best
    config as JSON (load it with ``StrideSearch.from_json(path, spec)``)."""

    policy: tyro.conf.Positional[Literal["stride", "spiral"]]
    """Which baseline to tune."""
    connector: str = "car_door"
    """A shipped connector name or a path to a .toml spec."""
    setup: Literal["car_door", "positioning"] | None = None
    """Default: car_door for the car-door connector, positioning for A-D."""
    budget: int = 8
    """Evaluations: the defaults, then one parameter at a time over its grid, until spent."""
    trials: int = 20
    """Validation trials per candidate."""
    seed: int = 20250
    """Seed of the validation poses; must differ from the test seed 0."""
    realism: str = "hardware"
    """The realism profile the validation episodes run under (sim/realism.py), as `evaluate`."""
    out: Path | None = None
    """Where to write the JSON; default: src/connector_bc/baselines/tuned/<policy>_<connector>_<setup>[_<profile id>].json."""


def tune_baseline(argv: list[str], prog: str) -> int:
    args = tyro.cli(TuneBaselineArgs, args=argv, prog=prog)
    from connector_bc.baselines import BASELINES
    from connector_bc.baselines.tuning import save_report, tuned_path
    from connector_bc.connectors import default_setup, load_connector
    from connector_bc.evaluation.tuning import tune

    spec = load_connector(args.connector)
    setup = args.setup or default_setup(spec.name)
    try:
        report = tune(args.policy, BASELINES[args.policy], spec, setup, args.budget, trials=args.trials,
                      seed=args.seed, progress=True, realism=args.realism)
    except ValueError as err:
        raise SystemExit(f"{prog}: {err}") from err
    out = args.out or tuned_path(args.policy, spec.name, setup, realism=args.realism)
    save_report(report, out)
    for i, row in enumerate(report["candidates"]):
        steps = row["mean_steps_success"]
        mark = "*" if i == report["best"] else " "
        print(f"{mark} #{i:2d} success {row['success_rate']:6.1%}  steps {steps if steps is None else round(steps)}  "
              f"{row['overrides'] or 'defaults'}")
    print(f"best: #{report['best']} ({report['best_success_rate']:.1%} on {args.trials} validation poses, "
          f"seed {args.seed}) -> {out}")
    return 0
