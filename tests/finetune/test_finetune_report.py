"""`finetune-rl report`: the grouping of evaluate results, the pooled and per-seed rates, the
compute and the extrapolation, on hand-made files whose answers are known."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from connector_bc.cli import main
from connector_bc.finetune.report import FinetuneReportConfig, build_report


def _eval(path: Path, residual: str | None, poses: str, successes: int, trials: int, ratio: float) -> Path:
    path.write_text(json.dumps({"connector": "car_door", "poses": poses, "residuals": [residual],
                                "per_seed": [{}], "success_rate": successes / trials, "successes": successes,
                                "trials": trials, "time_ratio_vs_demonstrations": ratio}))
    return path


def _residual(folder: Path, seed: int, rising: bool) -> Path:
    train = folder / "train"
    train.mkdir(parents=True)
    (train / "summary.json").write_text(json.dumps({"env_steps": 40_000, "seconds": 200.0}))
    (train / "finetune_config.json").write_text(json.dumps({"finetune": {"seed": str(seed)},
                                                            "twin": {"connector": "car_door"}}))
    # 400 episodes of 100 steps; success every other episode, or at a rate rising from 0 to 1 (a fixed scramble)
    lines = [{"env_steps": 100 * (i + 1), "success": (i % 2 == 0) if not rising else (i * 7919) % 400 < i} for i in range(400)]
    (train / "episodes.jsonl").write_text("".join(json.dumps(e) + "\n" for e in lines))
    return folder


def test_the_report_groups_pools_and_extrapolates(tmp_path):
    evals = [_eval(tmp_path / "bc0.json", None, "dataset test poses", 10, 30, 1.2),
             _eval(tmp_path / "bc1.json", None, "dataset test poses", 20, 30, 1.4),
             _eval(tmp_path / "bcf.json", None, "fresh poses, seed 1000", 40, 100, 1.3),
             _eval(tmp_path / "r0.json", "res0", "dataset test poses", 15, 30, 1.1)]
    flat = build_report(FinetuneReportConfig(evals=evals, out=tmp_path / "out", residuals=[_residual(tmp_path / "a", 0, False)]))
    entry = flat["connectors"]["car_door"]
    stored = entry["rows"]["BC"]["stored"]
    assert stored["successes"] == 30 and stored["trials"] == 60 and stored["mu_sr"] == pytest.approx(0.5)
    assert stored["sigma_sr"] == pytest.approx(0.2357, abs=1e-4) and stored["time_ratio_vs_demonstrations"] == pytest.approx(1.3)
    assert entry["rows"]["BC"]["fresh"]["pooled_sr"] == 0.4 and entry["rows"]["BC + residual"]["stored"]["seeds"] == 1
    assert entry["training"]["env_steps"] == [40_000] and entry["training"]["seconds"] == [200.0]
    flat_line = entry["training"]["extrapolation"]
    assert not flat_line["rises"] and flat_line["steps_to_aim"] is None  # a flat curve: no extrapolation

    rising = build_report(FinetuneReportConfig(evals=evals, out=tmp_path / "out2", residuals=[_residual(tmp_path / "b", 1, True)]))
    e = rising["connectors"]["car_door"]["training"]["extrapolation"]
    assert e["rises"] and e["slope_per_100k"] > 2 * e["slope_se_per_100k"] and e["env_steps_per_s"] == pytest.approx(200.0)
    assert e["hours_to_aim"] == pytest.approx(e["steps_to_aim"] / 200.0 / 3600)


def test_the_command_writes_the_table_and_figure_and_names_a_missing_file(tmp_path, capsys):
    ev = _eval(tmp_path / "bc.json", None, "dataset test poses", 3, 30, 1.0)
    out = tmp_path / "out"
    assert main(["finetune-rl", "report", "--evals", str(ev), "--residuals", str(_residual(tmp_path / "r", 0, False)),
                 "--out", str(out)]) == 0
    assert "| car_door | BC | 10.0 ± 0.0 (3/30)" in (out / "finetune_report.md").read_text()
    assert (out / "finetune_report.png").stat().st_size > 0
    with pytest.raises(FileNotFoundError, match=r"nope.json: missing"):
        build_report(FinetuneReportConfig(evals=[tmp_path / "nope.json"], out=out))
