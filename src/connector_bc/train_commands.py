"""``connector-bc train``: train each seed, then evaluate the runs (``--trials N``) and print
evaluate's run table. It trains and evaluates, so it sits above both layers, beside the other
command-line glue (pyproject.toml, the layers contract)."""

from __future__ import annotations

import json
from pathlib import Path

import tyro

from connector_bc.training.config import TrainConfig


def train(argv: list[str], prog: str) -> int:
    cfg = tyro.cli(TrainConfig, args=argv, prog=prog)
    from connector_bc.evaluation.report import console, print_run_table
    from connector_bc.evaluation.runs import evaluate_runs
    from connector_bc.evaluation.selection import validation_success
    from connector_bc.training.trainer import train_run

    seeds = cfg.seed_list()
    multi = cfg.seeds is not None
    summaries = []
    for seed in seeds:  # an interruption (TrainingInterrupted) ends the command in cli.main, exit 130
        out = cfg.out / f"seed{seed}" if multi else cfg.out
        summary = train_run(cfg, seed, out, sim_success=validation_success)
        summaries.append(summary)
        console().print(f"seed {seed}: best epoch {summary['best_epoch']}, val MSE {summary['val_mse']:.5f} "
                        f"-> {out / 'best'}  (curves: {out / 'loss_curve.png'})")
    if cfg.trials > 0:
        result = evaluate_runs(cfg.out, cfg.trials, progress=cfg.progress)
        result["training"] = summaries
        (cfg.out / "evaluation.json").write_text(json.dumps(result, indent=2))
        print_run_table(result, f"{cfg.out}: {cfg.trials} unseen test trials per seed ({result['poses']})")
        console().print(f"full result: {cfg.out / 'evaluation.json'}")
    return 0


__all__ = ["train", "Path"]
