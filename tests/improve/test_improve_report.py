"""improve/report.py: the pooled interval and the pairing checks, on hand-made tables."""

from __future__ import annotations

import json

import pytest

from connector_bc.improve.report import ImproveReportConfig, build_report, markdown, wilson


def _table(folder, rates, steps, baseline="none", policy="runs/base"):
    rounds = [{"round": r, "success_rate": v, "successes": round(30 * v), "trials": 30,
               "time_ratio_vs_demonstrations": 1.2, "mean_steps_success": 120.0, "operator_steps": s,
               "operator_steps_cumulative": sum(steps[: r + 1]), "rollouts": 0, "rollout_successes": 0,
               "episodes_with_takeover": 0, "takeovers": 0, "stored": 0, "reasons": {}}
              for r, (v, s) in enumerate(zip(rates, steps, strict=True))]
    table = {"policy": policy, "update": "finetune", "learn_from": "operator", "baseline": baseline,
             "realism": "hardware", "connector": "car_door", "gate": {}, "rounds": rounds,
             "fresh": {"0": {"success_rate": 0.5, "successes": 50, "trials": 100, "time_ratio_vs_demonstrations": 1.2,
                             "poses": "fresh"}}}
    folder.mkdir(parents=True)
    (folder / "improve.json").write_text(json.dumps(table))
    return folder


def test_wilson_interval_matches_the_textbook_values():
    low, high = wilson(300, 300)
    assert (low, high) == pytest.approx((0.98736, 1.0), abs=1e-4)
    low, high = wilson(15, 30)
    assert (low, high) == pytest.approx((0.3315, 0.6685), abs=1e-4)


def test_the_worth_of_a_step_is_the_ratio_of_gains_per_step(tmp_path):
    chains = [_table(tmp_path / f"c{s}", [0.4, 0.6, 0.8], [0, 500, 500]) for s in range(2)]
    bases = [_table(tmp_path / f"b{s}", [0.4, 0.45, 0.5], [0, 500, 500], baseline="more-demos") for s in range(2)]
    report = build_report(ImproveReportConfig(chains=chains, baselines=bases, out=tmp_path / "r"))
    assert report["corrections"]["gain_per_1000_steps"] == pytest.approx(0.4)  # +40 points per 1000 steps a seed
    assert report["more_demos"]["gain_per_1000_steps"] == pytest.approx(0.1)
    assert report["step_worth_ratio"] == pytest.approx(4.0)
    assert report["corrections"]["fresh"]["0"]["successes"] == 100  # pooled over the two seeds
    assert "**4.00×**" in markdown(report)


def test_a_baseline_of_another_policy_or_kind_is_refused(tmp_path):
    chain = _table(tmp_path / "c", [0.4, 0.6], [0, 500])
    other = _table(tmp_path / "b", [0.4, 0.5], [0, 500], baseline="more-demos", policy="runs/other")
    with pytest.raises(ValueError, match="policy"):
        build_report(ImproveReportConfig(chains=[chain], baselines=[other], out=tmp_path / "r"))
    with pytest.raises(ValueError, match="baseline"):
        build_report(ImproveReportConfig(chains=[chain], baselines=[chain], out=tmp_path / "r"))
    with pytest.raises(FileNotFoundError, match="improve.json"):
        build_report(ImproveReportConfig(chains=[tmp_path / "nothing"], out=tmp_path / "r"))
