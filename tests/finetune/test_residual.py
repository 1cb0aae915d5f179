"""The residual policy: its observation holds nothing privileged, its scale bounds the correction,
its save / load round trip, and BC + residual through the run loop with the loop's clamp."""

from __future__ import annotations

import json
import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch

from connector_bc.finetune.env import ResidualEnv, make_residual_env
from connector_bc.policy.residual import (ResidualConfig, ResidualController, ResidualPolicy, load_for_run,
                                            load_residual, observation_layout, run_controller)
from connector_bc.policy.checkpoint import CheckpointError
from connector_bc.policy.model import POLICY_KINDS
from connector_bc.policy.presets import get_preset
from connector_bc.policy.runtime import BCPolicy, load_policy


@pytest.mark.parametrize("kind", POLICY_KINDS)
def test_every_kind_gives_its_features_from_the_pass_that_gives_its_chunk(kind):
    torch.manual_seed(0)
    network = BCPolicy(get_preset("tiny", kind=kind)).network.eval()
    images, wrench = torch.randn(3, 2, 32, 32), torch.randn(3, 2, 6)
    network.reset_sampling()
    chunk, x = network.forward_with_features(images, wrench)
    network.reset_sampling()
    assert torch.equal(chunk, network(images, wrench))
    assert x.shape == (3, network.feature_dim)


class HiddenPoseEnv(gym.Env):
    """The twin's contract with a fixed image and wrench, whatever the hidden socket pose: only
    ``info`` (the true relative pose, contact, the robot's tcp pose) changes with ``pose``."""

    def __init__(self, inner, pose: float) -> None:
        self.inner, self.pose = inner, pose
        self.observation_space, self.action_space = inner.observation_space, inner.action_space
        self.np_random = np.random.default_rng(0)
        rng = np.random.default_rng(1)
        self.frames = [{"image": rng.integers(0, 256, (32, 32), dtype=np.uint8),
                        "wrench": rng.normal(0, 2, 6).astype(np.float32)} for _ in range(4)]
        self.t = 0

    @property
    def unwrapped(self):
        return self.inner  # the connector spec (success depth) of the shaping term

    def _info(self) -> dict:
        rel = np.full(4, self.pose)
        return {"insertion_depth": 0.001 * self.t, "is_success": False, "steps": self.t, "failure": None,
                "tcp_pose": rel.copy(), "privileged": {"relative_pose": rel, "in_contact": self.pose > 0,
                                                       "max_penetration": self.pose}}

    def reset(self, *, seed=None, options=None):
        self.t = 0
        return self.frames[0], self._info()

    def step(self, action):
        self.t += 1
        return self.frames[self.t], 0.0, False, False, self._info()

    def close(self) -> None:
        pass


def _expected_observation(bc: BCPolicy, frames: list[dict]) -> np.ndarray:
    """The policy inputs alone, through the network directly: (features, action, wrench)."""
    k = bc.config.history
    images = torch.zeros(1, k, 32, 32)
    wrench = torch.zeros(1, k, 6)
    for i, frame in enumerate(frames[-k:]):
        images[0, k - len(frames[-k:]) + i] = bc.normalize_images(frame["image"])
        wrench[0, k - len(frames[-k:]) + i] = bc.normalize_wrench(frame["wrench"])
    with torch.no_grad():
        chunk, x = bc.network.eval().forward_with_features(images, wrench)
    current = bc.normalize_wrench(frames[-1]["wrench"]).numpy()
    return np.concatenate([x[0].numpy(), chunk[0, 0].clamp(-1, 1).numpy(), current])


def test_the_observation_is_the_policy_features_action_and_wrench_and_nothing_privileged(tiny_run):
    env = make_residual_env(tiny_run)
    bc = env.inputs.bc
    config = env.config
    layout = observation_layout(config.feature_dim)
    assert list(layout) == ["features", "bc_action", "wrench"]
    assert layout["wrench"].stop == config.obs_dim == bc.network.feature_dim + 12 == env.observation_space.shape[0]
    seen = []
    for pose in (0.0, 0.004, -0.003):  # the true socket pose, which the policy cannot see
        wrapped = ResidualEnv(HiddenPoseEnv(env.unwrapped, pose), bc, config)
        obs, _ = wrapped.reset()
        steps = [obs] + [wrapped.step(np.ones(6, np.float32))[0] for _ in range(3)]
        seen.append(np.stack(steps))
        frames = wrapped.env.frames
        for t, o in enumerate(steps):
            np.testing.assert_allclose(o, _expected_observation(bc, frames[:t + 1]), rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(seen[0], seen[1])
    np.testing.assert_array_equal(seen[0], seen[2])
    env.close()


def test_the_wrapper_passes_gymnasiums_checker_and_is_seeded(tiny_run):
    from gymnasium.utils.env_checker import check_env

    env = make_residual_env(tiny_run)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the unbounded Box and the wrapper itself are meant
        check_env(env, skip_render_check=True)
    a, _ = env.reset(seed=3)
    b, _ = env.reset(seed=3)
    np.testing.assert_array_equal(a, b)
    env.close()


@pytest.mark.parametrize("scale", [0.05, 0.3])
def test_the_scale_bounds_the_correction_and_the_clamp_applies_to_the_sum(tiny_run, scale):
    env = make_residual_env(tiny_run, scale=scale)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for action in [np.full(6, 1e6), np.full(6, -1e6), *rng.normal(0, 50, (6, 6))]:
        bc_action = env._bc_action.copy()
        _, reward, _, _, info = env.step(action.astype(np.float32))
        assert np.all(np.abs(info["correction"]) <= scale + 1e-7)
        np.testing.assert_allclose(info["target"], np.clip(bc_action + info["correction"], -1, 1))
        assert reward == pytest.approx(info["reward_success"] + info["reward_progress"])
    env.close()


def _perturbed(config: ResidualConfig, bias: float = 0.0) -> ResidualPolicy:
    torch.manual_seed(1)
    policy = ResidualPolicy(config, meta={"base": {"weights_sha256": "x"}})
    with torch.no_grad():
        for p in policy.network.parameters():
            p.add_(0.3 * torch.randn_like(p))
        policy.network.action_net.bias.fill_(bias)
    return policy


def test_save_load_round_trip_gives_identical_actions(tmp_path):
    config = ResidualConfig(feature_dim=5, scale=0.2, hidden=(16, 8))
    policy = _perturbed(config)
    policy.save(tmp_path / "r")
    loaded = load_residual(tmp_path / "r")
    obs = np.random.default_rng(0).normal(0, 3, (20, config.obs_dim)).astype(np.float32)
    np.testing.assert_array_equal(loaded.correction(obs), policy.correction(obs))
    assert loaded.config == config and loaded.meta == policy.meta
    doc = json.loads((tmp_path / "r" / "config.json").read_text())
    assert doc["kind"] == "residual" and doc["config"]["hidden"] == [16, 8]

    (tmp_path / "r" / "config.json").write_text(json.dumps({**doc, "config": {**doc["config"], "scale": 2.0}}))
    with pytest.raises(CheckpointError, match=r"r/config.json: .*scale = 2.0: must be in \(0, 1\]"):
        load_residual(tmp_path / "r")
    (tmp_path / "r" / "config.json").write_text(json.dumps(doc))
    weights = tmp_path / "r" / "model.safetensors"
    weights.write_bytes(weights.read_bytes()[:-1] + b"\0")
    with pytest.raises(CheckpointError, match="corrupted"):
        load_residual(tmp_path / "r")


def test_bc_plus_residual_runs_through_the_run_loop_with_its_clamp(tiny_run, tmp_path):
    """A residual that always pushes +scale: the loop's action_limit clamps the sum, and a residual
    of another BC policy is refused."""
    from connector_bc.evaluation.controllers import controller_factory
    from connector_bc.policy.residual import bc_weights_sha256
    from connector_bc.rollout import RunLoopConfig, run_episode
    from connector_bc.sim.robot import SimRobot

    bc = load_policy(tiny_run)
    config = ResidualConfig(feature_dim=bc.network.feature_dim, scale=0.25, hidden=(8,))
    policy = _perturbed(config, bias=100.0)
    with torch.no_grad():
        policy.network.action_net.weight.zero_()
    path = tmp_path / "residual"
    policy.save(path)
    with pytest.raises(CheckpointError, match="trained on another BC policy"):
        load_for_run(tiny_run, path)
    policy.meta = {"base": {"weights_sha256": bc_weights_sha256(tiny_run)[1]}}
    policy.save(path)

    controller = run_controller(bc, tiny_run, None, path)
    assert isinstance(controller, ResidualController)
    env = make_residual_env(tiny_run, max_steps=5).unwrapped
    records = []
    run_episode(SimRobot(env, seed=0), controller, None, max_steps=5, config=RunLoopConfig(action_limit=0.3),
                on_record=records.append)
    assert len(records) == 5
    for r in records:
        assert np.all(np.abs(r.target) <= 0.3 + 1e-7)
        np.testing.assert_allclose(r.target, np.clip(r.action, -0.3, 0.3))
    reference = BCPolicy.load(bc_weights_sha256(tiny_run)[0])  # the same BC alone, on the same observations
    reference.reset()
    for r in records:
        np.testing.assert_allclose(r.action, reference.select_action(r.obs) + 0.25, rtol=1e-5, atol=1e-6)

    factory = controller_factory(str(tiny_run), residual=str(path))  # robot run's path
    assert factory.residual == path and isinstance(factory(None), ResidualController)
    assert controller_factory(str(tiny_run), residual="none").residual is None
    from connector_bc.policy.execution import ExecutionConfig

    with pytest.raises(ValueError, match="--execute n:2: the residual"):
        run_controller(bc, tiny_run, ExecutionConfig.parse("n:2"), path)
    env.close()
