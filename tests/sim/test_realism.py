"""Realism profiles (issue 14): each factor is on when it should be and off when switched off, a
profile is reproducible from a seed, `ideal` is the twin as it was, and stores and runs record
their profile."""

import hashlib
import json

import numpy as np
import pytest

from connector_bc.sim.env import ConnectorInsertionEnv
from connector_bc.sim.realism import FACTORS, PROFILES, fold_factor_flags, resolve_realism
from connector_bc.sim.webcam import WebcamModel

ALL_OFF = "hardware:" + ",".join(f"{f}=off" for f in FACTORS)


def _rollout_hash(realism: str, connector: str = "car_door", steps: int = 15, seed: int = 4) -> str:
    from connector_bc.sim.scripted import ExpertController

    env = ConnectorInsertionEnv(connector, image_size=32, seed=seed, realism=realism)
    ctl = ExpertController(env.spec_connector)
    obs, info = env.reset(seed=seed)
    digest = hashlib.sha256()
    for _ in range(steps):
        obs, _, term, trunc, info = env.step(ctl.select_action(obs, info))
        digest.update(obs["image"].tobytes())
        digest.update(obs["wrench"].tobytes())
        digest.update(np.asarray(info["privileged"]["relative_pose"]).tobytes())
        if term or trunc:
            break
    env.close()
    return digest.hexdigest()


def test_spec_strings_are_canonical_and_errors_name_the_flag():
    assert resolve_realism("hardware").spec == "hardware"
    assert resolve_realism("hardware:parts=off,camera=off").spec == "hardware:camera=off,parts=off"
    assert resolve_realism("ideal:ft=on").enabled() == {"ft": True, "camera": False, "controller": False,
                                                        "parts": False, "operator": False}
    assert resolve_realism("ideal").to_dict() == PROFILES["ideal"].to_dict()
    with pytest.raises(ValueError, match="--realism 'hardware:lens=off'.*factor 'lens'"):
        resolve_realism("hardware:lens=off")
    with pytest.raises(ValueError, match="profile 'real'"):
        resolve_realism("real")
    assert fold_factor_flags(["--out", "x", "--realism", "hardware", "--realism.camera", "off"]) == \
        ["--out", "x", "--realism", "hardware:camera=off"]
    assert fold_factor_flags(["--realism.ft=off"]) == ["--realism", "hardware:ft=off"]
    assert fold_factor_flags(["--seed", "1"]) == ["--seed", "1"]
    with pytest.raises(ValueError, match="maybe"):
        fold_factor_flags(["--realism.ft", "maybe"])


def test_one_value_of_a_factor_can_be_set_for_calibration_and_is_part_of_the_spec():
    profile = resolve_realism("hardware:ft.noise_force=1.75,camera.distance=0.6")
    assert profile.ft.noise_force == 1.75 and profile.camera.distance == 0.6 and profile.ft.enabled
    assert profile.spec == "hardware:ft.noise_force=1.75,camera.distance=0.6"
    assert resolve_realism(profile.spec).to_dict() == profile.to_dict()
    assert resolve_realism("hardware:operator.lag_steps=5").operator.lag_steps == 5
    assert fold_factor_flags(["--realism", "hardware", "--realism.ft.noise_force", "1.5"]) == \
        ["--realism", "hardware:ft.noise_force=1.5"]
    with pytest.raises(ValueError, match="FIELD one of noise_force"):
        resolve_realism("hardware:ft.noise=1")
    with pytest.raises(ValueError, match="'abc' is not a float"):
        resolve_realism("hardware:ft.noise_force=abc")


def test_ideal_is_the_twin_as_it_was_and_all_factors_off_equals_ideal():
    """Every factor draws from its own stream: with all of them off nothing may change."""
    for connector in ("car_door", "D"):
        assert _rollout_hash("ideal", connector) == _rollout_hash(ALL_OFF, connector)


def test_a_profile_is_reproducible_from_its_seed():
    assert _rollout_hash("hardware") == _rollout_hash("hardware")
    assert _rollout_hash("hardware", seed=4) != _rollout_hash("hardware", seed=5)


def _rest_wrenches(realism: str, steps: int = 40) -> np.ndarray:
    env = ConnectorInsertionEnv("car_door", image_size=32, seed=1, realism=realism)
    obs, _ = env.reset(seed=1, options={"start_pose": [0.0, 0.0, 0.004, 0.0]})
    readings = [env.step(np.zeros(6))[0]["wrench"] for _ in range(steps)]
    env.close()
    return np.array(readings)


def test_ft_factor_adds_datasheet_noise_and_a_tare_error_only_when_on():
    hardware, off = _rest_wrenches("hardware"), _rest_wrenches("hardware:ft=off")
    assert 0.8 < hardware[:, :3].std(axis=0).mean() < 1.7  # σ 1.2 N, in free space
    assert off[:, :3].std(axis=0).mean() < 0.35  # the ideal floor, σ 0.2 N
    assert 0.04 < hardware[:, 3:].std(axis=0).mean() < 0.11


def test_ft_hysteresis_keeps_a_mark_of_the_episodes_peak():
    from connector_bc.sim.ft_sensor import FTSensorModel
    from connector_bc.sim.realism import FTFactor

    model = FTSensorModel(FTFactor(enabled=True, tare_force=0, tare_torque=0, drift_force=0, drift_torque=0),
                          noise=False)
    model.reset(np.random.default_rng(0), np.random.default_rng(1))
    model.track(np.array([0, 0, -30.0, 0, 0, 0]))
    after = model.read(np.zeros(6), 1.0)
    assert after[2] == pytest.approx(-0.9)  # 3 % of the 30 N push stays in the reading


def test_camera_factor_renders_a_noisy_webcam_frame_with_latency():
    env = ConnectorInsertionEnv("D", image_size=32, seed=0, realism="hardware")
    assert env.webcam is not None and env.realism.camera.mm_per_px(224) == pytest.approx(1.14, abs=0.03)  # 0.5 m; notes: 1.1-1.4
    assert env.realism.camera.mm_per_px(32) == pytest.approx(env.realism.camera.mm_per_px(224), rel=0.05)
    obs, _ = env.reset(seed=0)
    assert obs["image"].shape == (32, 32)
    env.close()
    off = ConnectorInsertionEnv("D", image_size=32, seed=0, realism="hardware:camera=off")
    assert off.webcam is None
    off.close()

    from connector_bc.sim.realism import CameraFactor

    cam = WebcamModel(CameraFactor(enabled=True, read_noise=0, shot_noise=0, exposure_spread=0, offset_spread=0,
                                   flicker=0, render="vga"), image_size=16)
    cam.reset(np.random.default_rng(0))
    seen = [int(cam.frame(np.full((480, 640, 3), v, np.uint8))[0, 0]) for v in (10, 20, 30, 40)]
    assert seen == [10, 10, 10, 20]  # two steps (100 ms) late once the pipeline is full


def test_controller_and_parts_factors_draw_per_episode_and_stay_off_when_switched_off():
    env = ConnectorInsertionEnv("car_door", image_size=32, seed=2, realism="hardware")
    env.reset(seed=2)
    assert np.all((env._tracking >= 0.895) & (env._tracking <= 1.326)) and not np.allclose(env._tracking, 1)
    friction = env.model.geom_friction[env._socket_geoms, 0].copy()
    assert not np.allclose(friction, env._geom_friction0[env._socket_geoms, 0])
    assert np.linalg.norm(env.data.mocap_pos[0][:2]) > 0  # the panel's placement error
    env.reset(seed=3)
    assert not np.allclose(env.model.geom_friction[env._socket_geoms, 0], friction)
    env.close()
    off = ConnectorInsertionEnv("car_door", image_size=32, seed=2, realism="hardware:controller=off,parts=off")
    off.reset(seed=2)
    assert np.all(off._tracking == 1) and off._deadband is None
    assert np.array_equal(off.model.geom_friction, off._geom_friction0)
    assert np.array_equal(off.model.geom_pos, off._geom_pos0) and not off.data.mocap_pos[0].any()
    off.close()


def test_operator_factor_sets_the_persons_perception_and_refuses_a_wrench_reading_demonstrator():
    from connector_bc.demos.demonstrators import default_demonstrator, make_demonstrator

    env = ConnectorInsertionEnv("D", image_size=32, realism="hardware")
    assert default_demonstrator(env.realism) == "human-like-2"
    person = make_demonstrator("human-like-2", env)
    assert person.config.lag_steps == 4 and person.config.bias_lateral == pytest.approx(env.realism.operator.bias_lateral)
    assert person.config.tremor > 0 and not person.config.yaw_from_corners
    with pytest.raises(ValueError, match="reads the F/T wrench"):
        make_demonstrator("human-like-1", env)
    off = ConnectorInsertionEnv("D", image_size=32, realism="hardware:operator=off")
    assert make_demonstrator("human-like-2", off).config.lag_steps == 3
    assert default_demonstrator(off.realism) == "human-like-1"


@pytest.mark.slow
def test_a_store_and_a_run_record_their_profile_and_evaluate_refuses_another(tmp_path):
    from connector_bc.cli import main
    from connector_bc.data.store import DemoStore

    store, run = tmp_path / "hw.zarr", tmp_path / "run"
    assert main(["collect", "--connector", "D", "--demos", "1", "--val", "1", "--test", "2", "--preset", "tiny",
                 "--realism", "hardware", "--realism.parts", "off", "--out", str(store)]) == 0
    attrs = DemoStore.open(store, mode="r").attrs
    assert attrs["realism"] == "hardware:parts=off" and attrs["demonstrator"] == "human-like-2"
    assert attrs["realism_profile"]["camera"]["enabled"] is True
    assert main(["collect", "--connector", "D", "--demos", "1", "--preset", "tiny", "--realism", "hardware",
                 "--demonstrator", "human-like-1", "--out", str(tmp_path / "no.zarr")]) == 2
    assert not (tmp_path / "no.zarr").exists()
    assert main(["train", "--data", str(store), "--out", str(run), "--preset", "tiny", "--trials", "0",
                 "--no-progress"]) == 0
    recorded = json.loads((run / "dataset.json").read_text())["attrs"]
    assert recorded["realism"] == "hardware:parts=off"
    assert recorded["realism_profile"]["parts"]["enabled"] is False  # every value, not only the name
    out = tmp_path / "eval.json"
    assert main(["evaluate", "--policy", str(run), "--trials", "1", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["realism"] == "hardware:parts=off" and result["realism_shift"] is False
    assert main(["evaluate", "--policy", str(run), "--trials", "1", "--realism", "ideal"]) == 2
    assert main(["evaluate", "--policy", str(run), "--trials", "1", "--realism", "ideal", "--other-realism",
                 "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["realism"] == "ideal" and result["realism_shift"] is True
    assert result["per_seed"][0]["trained_realism"] == "hardware:parts=off"
