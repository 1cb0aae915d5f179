import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import connector_bc.sim
from connector_bc.connectors import load_connector
from connector_bc.sim.env import ConnectorInsertionEnv
from connector_bc.sim.scene import build_scene
from connector_bc.sim.scripted import BlindController, ExpertController


def rollout(env, controller, pose, seed=0):
    obs, info = env.reset(seed=seed, options={"start_pose": pose})
    controller.reset()
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(controller.select_action(obs, info))
        done = terminated or truncated
    return info


def test_registered_and_passes_check_env():
    env = gym.make(connector_bc.sim.ENV_ID, connector="D", setup="positioning", image_size=32, seed=3)
    assert env.spec.max_episode_steps == 300
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset()
    assert obs["image"].shape == (32, 32) and obs["image"].dtype == np.uint8
    assert obs["wrench"].shape == (6,) and obs["wrench"].dtype == np.float32
    for key in ("is_success", "insertion_depth", "failure", "steps", "privileged"):
        assert key in info
    assert "relative_pose" in info["privileged"]
    env.close()


def test_same_seed_same_episode():
    def episode(seed):
        env = ConnectorInsertionEnv("A", "positioning", image_size=32)
        obs, info = env.reset(seed=seed)
        rng = np.random.default_rng(0)
        images, wrenches = [obs["image"]], [obs["wrench"]]
        for _ in range(15):
            obs, *_ = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
            images.append(obs["image"])
            wrenches.append(obs["wrench"])
        return np.array(images), np.array(wrenches), info["start_pose"]

    a, b, c = episode(7), episode(7), episode(8)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.allclose(a[2], c[2])


def test_nan_action_raises_and_out_of_range_is_clipped():
    env = ConnectorInsertionEnv("D", "positioning", image_size=32)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([0, 0, np.nan, 0, 0, 0], dtype=np.float32))
    env.reset(seed=1, options={"start_pose": [0, 0, 0.004, 0]})
    _, _, _, _, info_big = env.step(np.array([50.0, 0, 0, 0, 0, 0], np.float32))
    env.reset(seed=1, options={"start_pose": [0, 0, 0.004, 0]})
    _, _, _, _, info_one = env.step(np.array([1.0, 0, 0, 0, 0, 0], np.float32))
    np.testing.assert_allclose(info_big["privileged"]["relative_pose"], info_one["privileged"]["relative_pose"])


def test_render_returns_rgb_frames():
    env = ConnectorInsertionEnv("D", "positioning", image_size=32, render_mode="rgb_array", render_size=64)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (64, 64, 3) and frame.dtype == np.uint8 and frame.std() > 5


def test_free_space_speed_is_proportional_to_the_target_force():
    env = ConnectorInsertionEnv("car_door", "car_door", image_size=32, sensor_noise=False)
    speeds = []
    for push in (0.25, 0.5):
        env.reset(seed=0, options={"start_pose": [0, 0, 0.012, 0]})
        for _ in range(4):  # let the virtual mass reach its steady speed
            *_, info = env.step(np.array([0, 0, push, 0, 0, 0], np.float32))
        z0 = info["tcp_pose"][2]
        *_, info = env.step(np.array([0, 0, push, 0, 0, 0], np.float32))
        speeds.append((z0 - info["tcp_pose"][2]) / 0.05)
    assert speeds[0] == pytest.approx(0.25 * 0.020, rel=0.05)  # 20 mm/s at 10 N, +1 pushes in
    assert speeds[1] == pytest.approx(2 * speeds[0], rel=0.02)


def test_sensor_sign_and_magnitude_with_xfrc_applied():
    """A known external force on the plug reads as itself (the reaction convention), in the tool frame."""
    env = ConnectorInsertionEnv("car_door", "car_door", image_size=32, sensor_noise=False)
    env.reset(seed=0, options={"start_pose": [0, 0, 0.010, 0]})
    np.testing.assert_allclose(env._contact_wrench_tool(), 0, atol=1e-6)  # tared
    plug = env.model.body("plug").id
    env.data.xfrc_applied[plug, :3] = [0.0, 0.0, 3.0]  # 3 N pushing the plug up (world +z)
    # hold the wrist still, so the servos carry the load and the sensor sees it
    hold = env.data.qpos[:6].copy()
    for _ in range(300):
        env.data.ctrl[:6] = hold
        mujoco.mj_step(env.model, env.data)
    wrench = env._contact_wrench_tool()
    # world +z is tool -z: an external 3 N push up reads Fz = -3 N, as a floor would push back
    assert wrench[2] == pytest.approx(-3.0, abs=0.05)
    np.testing.assert_allclose(wrench[:2], 0, atol=0.05)


def test_pushing_into_the_floor_settles_where_the_sensor_reads_minus_target():
    """FZI's convention: equilibrium when measured = -target. A blind 5 N push on a centred plug
    goes down to the floor; the settled sensor reading is -5 N along the insertion axis."""
    spec = load_connector("car_door")
    env = ConnectorInsertionEnv(spec, "car_door", image_size=32, sensor_noise=False,
                                max_steps=400)
    env.reset(seed=0, options={"start_pose": [0, 0, 0.002, 0]})
    # success would end the episode at d~; run the controller by hand past it
    action = np.array([0, 0, 0.5, 0, 0, 0], np.float32)
    for _ in range(60):
        obs, _, terminated, *_ = env.step(action)
        if terminated:
            env._steps = 0  # keep pushing: we want the floor, not the success threshold
    readings = []
    for _ in range(10):
        obs, *_ = env.step(action)
        readings.append(obs["wrench"])
    mean = np.mean(readings, axis=0)
    assert mean[2] == pytest.approx(-5.0, abs=0.1)
    # and the contact forces MuJoCo computed agree with the sensor
    total = np.zeros(3)
    for i in range(env.data.ncon):
        f6 = np.zeros(6)
        mujoco.mj_contactForce(env.model, env.data, i, f6)
        frame = env.data.contact[i].frame.reshape(3, 3)
        total += frame.T @ f6[:3] * (1 if env.model.geom_bodyid[env.data.contact[i].geom2] == env.model.body("plug").id else -1)
    assert abs(total[2]) == pytest.approx(5.0, abs=0.15)
    assert env.relative_pose()[2] == pytest.approx(-spec.socket.depth, abs=0.2e-3)


@pytest.mark.parametrize("name", ["car_door", "D"])
def test_chamfer_profile_is_45_degrees(name):
    spec = load_connector(name)
    model = mujoco.MjModel.from_xml_string(build_scene(spec, "car_door").xml)
    data = mujoco.MjData(model)
    data.qpos[2] = 0.1  # plug out of the way
    mujoco.mj_forward(model, data)
    cx, ch = spec.cavity[0] / 2, spec.socket.chamfer
    geom = np.array([-1], dtype=np.int32)
    for frac in (0.25, 0.5, 0.75):
        start = np.array([cx + frac * ch, 0.0, 0.05])
        dist = mujoco.mj_ray(model, data, start, np.array([0, 0, -1.0]), None, 1, -1, geom)
        assert 0.05 - dist == pytest.approx(-(1 - frac) * ch, abs=1e-5)
    dist = mujoco.mj_ray(model, data, np.array([0.0, 0.0, 0.05]), np.array([0, 0, -1.0]), None, 1, -1, geom)
    assert 0.05 - dist == pytest.approx(-spec.socket.depth, abs=1e-6)


def test_the_key_lets_only_one_orientation_in():
    spec = load_connector("A")
    env = ConnectorInsertionEnv(spec, "car_door", image_size=32)
    expert = ExpertController(spec)
    assert rollout(env, expert, [0, 0, 0.004, 0.0])["is_success"]
    # turned by 180°: the expert aligns to the wrong orientation and the rib meets the wall
    class Flipped(ExpertController):
        def select_action(self, obs, info):
            pose = np.array(info["privileged"]["relative_pose"], float)
            pose[3] = (pose[3] + math.pi + math.pi) % (2 * math.pi) - math.pi
            return super().select_action(obs, {"privileged": {"relative_pose": pose}})

    info = rollout(env, Flipped(spec), [0, 0, 0.004, math.pi])
    assert not info["is_success"]
    assert info["insertion_depth"] < spec.key.setback + 0.5e-3


@pytest.mark.parametrize("name,setup", [("car_door", "car_door"), ("C", "positioning")])
def test_expert_inserts_and_blind_misaligned_fails(name, setup):
    spec = load_connector(name)
    env = ConnectorInsertionEnv(spec, setup, image_size=32)
    half = spec.tolerance.lateral_range / 2
    pose = [0.8 * half, -0.6 * half, spec.tolerance.axial_min, math.radians(3)]
    info = rollout(env, ExpertController(spec), pose)
    assert info["is_success"] and info["failure"] is None
    assert info["privileged"]["max_penetration"] < 0.25 * spec.socket.clearance
    info = rollout(env, BlindController(spec), pose)
    assert not info["is_success"]
    assert info["failure"] in ("jammed", "missed")


def test_lateral_offset_beyond_the_clearance_blocks_at_the_mouth():
    spec = load_connector("car_door")
    env = ConnectorInsertionEnv(spec, "car_door", image_size=32)
    for offset, inserts in ((0.1e-3, True), (3.0e-3, False)):
        info = rollout(env, BlindController(spec), [offset, 0, 0.003, 0])
        assert info["is_success"] == inserts, offset
    assert info["failure"] == "jammed"


def test_readme_env_snippet_runs_after_import_connector_bc_alone():
    """Issue 19 #7: `import connector_bc` must register the env (only `connector_bc.sim` did).
    Runs the README's snippet verbatim in a fresh interpreter, where nothing else is imported."""
    import re
    import subprocess
    import sys
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    snippet = re.search(r"<!-- env-snippet -->\s*```python\n(.*?)```", readme, re.S).group(1)
    code = "\n".join(line[2:] if line.startswith("  ") else line for line in snippet.splitlines())
    assert "import connector_bc" in code and "connector_bc.sim" not in code
    done = subprocess.run([sys.executable, "-c", code + "\nprint('ok', obs['image'].shape)"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "ok (96, 96)" in done.stdout
