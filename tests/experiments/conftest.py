"""Synthetic cell results and a fake backend: the runner and the report without any training."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from connector_bc.experiments.cells import BCCell, CellContext, write_json_atomic


def fake_result(cell, success_rate: float, mse: float = 0.03, steps: int = 150, demo_steps: float = 130.0) -> dict:
    """A cell result in the schema of run_cell, with ``success_rate`` over ``cell.trials`` trials."""
    trials = cell.trials
    successes = round(success_rate * trials)
    episodes = [{"start_pose": {}, "success": i < successes, "steps": steps if i < successes else 300,
                 "failure": None if i < successes else "jammed"} for i in range(trials)]
    result = {
        "key": cell.key, "kind": cell.kind, "config": cell.config(), "seed": cell.seed,
        "eval": {"success_rate": successes / trials, "successes": successes, "trials": trials,
                 "mean_steps_success": float(steps) if successes else None,
                 "mean_steps_demonstrations": demo_steps, "failures": {"jammed": trials - successes},
                 "episodes": episodes},
        "timing": {"total_s": 0.0, "seconds_per_epoch": 1.0},
    }  # fmt: skip
    if isinstance(cell, BCCell):
        result |= {"train": {"best_epoch": 1, "val_mse": mse, "min_val_mse": mse, "epochs": []},
                   "n_params": 1000, "latency_ms": {"median": 1.0, "p99": 1.5, "max": 2.0, "device": "cpu"}}
    return result


class FakeBackend:
    """Writes a synthetic result per cell, as a worker would, and counts the cells it ran."""

    name = "fake"
    threads = 1

    def __init__(self, score: Callable | None = None, fail: Callable | None = None) -> None:
        self.score = score or (lambda cell: (0.5, 0.03))
        self.fail = fail or (lambda cell: False)
        self.ran: list = []

    def describe(self) -> str:
        return "fake backend"

    def run(self, cells, ctx: CellContext, on_done) -> None:
        for cell in cells:
            if self.fail(cell):
                on_done(cell, None, RuntimeError("boom"))
                continue
            self.ran.append(cell)
            sr, mse = self.score(cell)
            result = fake_result(cell, sr, mse)
            write_json_atomic(ctx.paths.result(cell.key), result)
            on_done(cell, result, None)


@pytest.fixture(scope="session")
def fake_backend():
    return FakeBackend
