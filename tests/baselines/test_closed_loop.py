"""Closed-loop smoke runs in the twin, config validation and the tuned-config round trip."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from connector_bc.baselines import BASELINES, SpiralConfig, SpiralSearch, StrideConfig, StrideSearch
from connector_bc.connectors import load_connector


def _run(controller, spec, setup, pose, max_steps=300):
    """One episode in which the controller sees only the wrench and the tcp pose."""
    from connector_bc.sim.env import ConnectorInsertionEnv

    env = ConnectorInsertionEnv(spec, setup, image_size=16, seed=0)
    try:
        obs, info = env.reset(options={"start_pose": pose})
        controller.reset()
        for _ in range(max_steps):
            visible_obs = {"wrench": obs["wrench"]}
            visible_info = {"tcp_pose": info["tcp_pose"]}  # no "privileged"
            obs, _, terminated, truncated, info = env.step(controller.select_action(visible_obs, visible_info))
            if terminated or truncated:
                break
        return info
    finally:
        env.close()


@pytest.mark.slow
@pytest.mark.parametrize("name", ["stride", "spiral"])
def test_baseline_finds_an_offset_socket_in_the_positioning_setup(name):
    spec = load_connector("D")
    # the socket is 1.3 mm and 1° away from the nominal pose: beyond a blind push's capture
    info = _run(BASELINES[name](spec), spec, "positioning", np.array([1.3e-3, -1.0e-3, 0.0, math.radians(1.0)]))
    assert info["is_success"], info["failure"]
    assert info["steps"] < 300


@pytest.mark.slow
def test_the_nominal_pose_is_below_the_start_so_both_setups_pose_the_same_search():
    """The baseline only knows where it starts: in the car_door setup (fixed socket, varied start)
    it must search exactly as in the positioning setup (fixed start, moved socket)."""
    spec = load_connector("D")
    pose = np.array([0.8e-3, -0.6e-3, 3.5e-3, math.radians(2.0)])  # dz: the positioning start height
    door = _run(StrideSearch(spec), spec, "car_door", pose)
    stage = _run(StrideSearch(spec), spec, "positioning", pose)
    assert door["is_success"] == stage["is_success"]
    assert abs(door["steps"] - stage["steps"]) <= 3  # the same search; only the sensor noise differs


def test_controller_needs_the_tcp_pose():
    spec = load_connector("D")
    with pytest.raises(KeyError, match="tcp_pose"):
        StrideSearch(spec).select_action({"wrench": np.zeros(6, np.float32)}, {})


def test_actions_are_in_range_and_follow_the_phase_machine():
    spec = load_connector("D")
    ctl = SpiralSearch(spec)
    ctl.reset()
    a = ctl.select_action({"wrench": np.zeros(6, np.float32)}, {"tcp_pose": np.array([0.0, 0.0, 5e-3, 0.0])})
    assert a.shape == (6,) and np.all(np.abs(a) <= 1)
    assert a[2] > 0  # moving down toward the hover height (tool z = insertion)
    assert ctl.phase == "approach"


def test_defaults_are_resolved_from_the_spec():
    spec = load_connector("A")
    stride = StrideSearch(spec).config
    s = spec.socket
    assert stride.pitch == pytest.approx(s.clearance + 0.75 * 2 * s.chamfer)
    assert stride.region_half_width == pytest.approx(spec.tolerance.lateral_range / 2)
    assert stride.drop_depth == pytest.approx(s.chamfer + 0.5e-3)
    spiral = SpiralSearch(spec).config
    assert spiral.pitch == pytest.approx(s.clearance + s.chamfer)
    assert spiral.r_max == pytest.approx(spec.tolerance.lateral_range / 2 * math.sqrt(2))


@pytest.mark.parametrize("cls, field, value", [
    (StrideConfig, "pitch", -1e-3), (StrideConfig, "push_force", 20.0), (StrideConfig, "dwell_steps", 0),
    (SpiralConfig, "speed", 0.05), (SpiralConfig, "lateral_force_limit", 0.0),
])
def test_configs_reject_bad_values(cls, field, value):
    with pytest.raises(ValueError, match=field):
        cls(**{field: value})


def test_wrong_config_type_is_rejected():
    with pytest.raises(TypeError, match="StrideConfig"):
        StrideSearch(load_connector("D"), SpiralConfig())


def test_json_round_trip(tmp_path):
    spec = load_connector("C")
    ctl = StrideSearch(spec, StrideConfig(pitch=1.2e-3, lift=0.3e-3))
    path = tmp_path / "tuned.json"
    ctl.to_json(path, policy="stride")
    loaded = StrideSearch.from_json(path, spec)
    assert loaded.config == ctl.config
    raw = json.loads(path.read_text())
    raw["config"]["bogus"] = 1
    path.write_text(json.dumps(raw))
    with pytest.raises(ValueError, match="bogus"):
        StrideSearch.from_json(path, spec)


@pytest.mark.slow
def test_tune_baseline_command_writes_a_loadable_config(tmp_path, capsys):
    from connector_bc.evaluation.commands import tune_baseline

    out = tmp_path / "stride_D.json"
    assert tune_baseline(["stride", "--connector", "D", "--budget", "2", "--trials", "2", "--out", str(out)],
                         prog="connector-bc tune-baseline") == 0
    report = json.loads(out.read_text())
    assert report["validation_seed"] != 0 and len(report["candidates"]) == 2
    assert report["realism"] == "hardware"  # tuned on the cell it runs on: the commands' default profile
    StrideSearch.from_json(out, load_connector("D"))
    assert "best:" in capsys.readouterr().out


def test_tuning_refuses_the_test_seed():
    from connector_bc.evaluation.tuning import tune

    with pytest.raises(ValueError, match="test seed"):
        tune("stride", StrideSearch, load_connector("D"), "positioning", budget=1, trials=1, seed=0)


def test_tuned_configs_are_kept_per_realism_profile(tmp_path):
    from connector_bc.baselines.tuning import tuned_path
    from connector_bc.sim.realism import resolve_realism

    assert tuned_path("stride", "D", "positioning", tmp_path).name == "stride_D_positioning.json"
    assert tuned_path("stride", "D", "positioning", tmp_path, realism="ideal") == tuned_path("stride", "D", "positioning", tmp_path)
    hardware = tuned_path("stride", "D", "positioning", tmp_path, realism="hardware")
    assert hardware.name == f"stride_D_positioning_{resolve_realism('hardware').values_id.replace('@', '-')}.json"
    assert tuned_path("stride", "D", "positioning", tmp_path, realism="hardware:ft=off") != hardware


def test_stride_tuned_under_a_profile_without_a_config_names_the_command():
    from connector_bc.evaluation.controllers import controller_factory

    factory = controller_factory("stride-tuned", "positioning", realism="hardware:ft=off")
    with pytest.raises(FileNotFoundError, match="--realism hardware:ft=off"):
        factory(load_connector("D"))


def test_baselines_table_runs_under_a_profile_and_resumes_from_its_json(tmp_path, monkeypatch, capsys):
    from connector_bc.experiments import baseline_results as results
    from connector_bc.evaluation import runner
    from connector_bc.sim.realism import resolve_realism

    out = tmp_path / "results.json"
    argv = ["--realism", "hardware", "--connectors", "D", "--setups", "positioning", "--policies", "blind", "stride",
            "--trials", "2", "--json", str(out)]
    assert results.main(argv) == 0
    records = json.loads(out.read_text())
    assert [r["policy"] for r in records] == ["blind", "stride"]
    assert {r["realism_id"] for r in records} == {resolve_realism("hardware").values_id}
    assert "realism hardware" in capsys.readouterr().out
    calls = []
    monkeypatch.setattr(runner, "evaluate_controller", lambda *a, **k: calls.append(a))
    assert results.main(argv) == 0  # both evaluations are in the JSON: nothing runs again
    assert calls == [] and json.loads(out.read_text()) == records
    assert "| D | positioning | stride |" in capsys.readouterr().out


def test_baselines_table_names_a_bad_flag():
    from connector_bc.experiments import baseline_results as results

    with pytest.raises(SystemExit, match="--policies 'strid'"):
        results.main(["--policies", "strid"])
    with pytest.raises(SystemExit, match="--realism 'hardwar'"):
        results.main(["--realism", "hardwar"])
