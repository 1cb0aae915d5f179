"""The baselines' results table (docs/results/baselines.md).

``python -m connector_bc.experiments.baseline_results [--realism hardware] [--trials 50] [--tune-budget 8]``
evaluates, on every connector and both setups, the default stride search, the default spiral
search and the stride search tuned for that connector and setup, on the same
``random_start_poses(spec, trials, seed=0)`` (the test poses of ``connector-bc evaluate``), under
one realism profile. The tuned configs are read from
``baselines/tuned/stride_<connector>_<setup>[_<profile id>].json`` (``baselines.tuning.tuned_path``);
a missing one is tuned first (``evaluation.tuning.tune``), under the same profile, on the
validation poses (seed ``VALIDATION_SEED``). Prints a Markdown table; ``--json`` writes every
summary after each evaluation, and a rerun with the same ``--json`` skips the evaluations it
already holds (same policy, connector, setup, trials, seed and profile), so an interrupted table
resumes.

The table is here, in the experiments layer, because it rolls every baseline out in the twin and the
baselines package sits below evaluation (docs/ARCHITECTURE.md). It was ``python -m
connector_bc.baselines.results`` until that name, a module in the baselines package that ran this
one, made three import cycles between the packages (issue 40).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import tyro


@dataclass
class ResultsArgs:
    trials: int = 50
    """Test trials per connector, setup and policy."""
    seed: int = 0
    """Seed of the test poses (that of `connector-bc evaluate`)."""
    tune_budget: int = 8
    """Evaluations per tuning, where a tuned config is missing."""
    tune_trials: int = 20
    """Validation trials per tuning evaluation."""
    tuned_dir: Path | None = None
    """Where the tuned configs live; default: the package's baselines/tuned/."""
    realism: str = "hardware"
    """The realism profile of every episode, tuning included (sim/realism.py), as `evaluate`."""
    policies: tuple[str, ...] = ("stride", "spiral", "stride-tuned")
    """Any of stride, spiral, stride-tuned, blind (the scripted constant push, for reference)."""
    connectors: tuple[str, ...] = ("car_door", "A", "B", "C", "D")
    setups: tuple[str, ...] = ("car_door", "positioning")
    json: Path | None = None
    """Write every summary (without the episodes) here, after each evaluation; a rerun resumes from it."""


POLICIES = ("stride", "spiral", "stride-tuned", "blind")


def format_failures(failures: dict[str, int] | None, empty: str = "-") -> str:
    """"jammed 3, timeout 1": the failure modes that occurred, or ``empty`` when none did."""
    parts = [f"{mode} {n}" for mode, n in (failures or {}).items() if n]
    return ", ".join(parts) if parts else empty


def _same_evaluation(summary: dict, policy: str, connector: str, setup: str, trials: int, seed: int,
                     realism_id: str) -> bool:
    return (summary["policy"], summary["connector"], summary["setup"], summary["trials"], summary.get("seed"),
            summary.get("realism_id")) == (policy, connector, setup, trials, seed, realism_id)


def _row(r: dict) -> str:
    steps = r["mean_steps_success"]
    return (f"| {r['connector']} | {r['setup']} | {r['policy']} | {r['successes']}/{r['trials']} | "
            f"{100 * r['success_rate']:.0f} | {'-' if steps is None else f'{steps:.0f}'} | "
            f"{format_failures(r['failures'])} | {r.get('wall_s', float('nan')):.0f} |")


def main(argv: list[str] | None = None) -> int:
    args = tyro.cli(ResultsArgs, args=argv)
    from tqdm.auto import tqdm

    from connector_bc.baselines import SpiralSearch, StrideSearch
    from connector_bc.baselines.tuning import TUNED_DIR, VALIDATION_SEED, save_report, tuned_path
    from connector_bc.connectors import load_connector
    from connector_bc.evaluation.runner import evaluate_controller, random_start_poses
    from connector_bc.evaluation.tuning import tune
    from connector_bc.experiments.cells import write_json_atomic
    from connector_bc.sim.realism import resolve_realism
    from connector_bc.sim.scripted import BlindController

    try:
        profile = resolve_realism(args.realism)
    except ValueError as err:
        raise SystemExit(f"results: --realism {args.realism!r}: {err}") from err
    unknown = sorted(set(args.policies) - set(POLICIES))
    if unknown:
        raise SystemExit(f"results: --policies {unknown[0]!r}: unknown; known: {', '.join(POLICIES)}")
    tuned_dir = args.tuned_dir or TUNED_DIR
    done = json.loads(args.json.read_text()) if args.json and args.json.is_file() else []
    records = list(done)  # what --json holds: earlier evaluations, then this run's new ones
    summaries: list[dict] = []
    started = time.time()
    jobs = [(c, s, p) for c in args.connectors for s in args.setups for p in args.policies]
    bar = tqdm(jobs, desc=f"baselines ({profile.spec})", unit="evaluation")
    for name, setup, label in bar:
        spec = load_connector(name)
        bar.set_postfix_str(f"{spec.name} {setup} {label}")
        previous = [d for d in done if _same_evaluation(d, label, spec.name, setup, args.trials, args.seed,
                                                           profile.values_id)]
        if previous:
            summaries.append(previous[-1])
            continue
        path = tuned_path("stride", spec.name, setup, tuned_dir, realism=profile.spec)
        if label == "stride-tuned" and not path.exists():
            save_report(tune("stride", StrideSearch, spec, setup, args.tune_budget, trials=args.tune_trials,
                             seed=VALIDATION_SEED, realism=profile.spec), path)
        factories = {
            "stride": lambda s: StrideSearch(s),
            "spiral": lambda s: SpiralSearch(s),
            "stride-tuned": lambda s, p=path: StrideSearch.from_json(p, s),
            "blind": lambda s: BlindController(s),
        }
        t0 = time.time()
        r = evaluate_controller(factories[label], spec, setup, random_start_poses(spec, args.trials, args.seed),
                                image_size=16, seed=args.seed, progress=False, label=label, realism=profile)
        r.pop("episodes")
        summaries.append({"policy": label, "connector": spec.name, "setup": setup, "seed": args.seed,
                          "realism_id": profile.values_id, "wall_s": time.time() - t0, **r})
        records.append(summaries[-1])
        if args.json:  # after each evaluation: an interruption loses at most the one in flight
            write_json_atomic(args.json, records)
    bar.close()
    print(f"realism {profile.spec} ({profile.values_id})\n")
    print("| connector | setup | policy | success | SR % | mean steps (succ.) | failures | wall s |")
    print("|---|---|---|---|---|---|---|---|")
    print("\n".join(_row(r) for r in summaries))
    print(f"\n{len(summaries)} evaluations of {args.trials} trials, seed {args.seed}, in {time.time() - started:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
