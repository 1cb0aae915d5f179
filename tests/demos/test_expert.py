"""The human-like demonstrator in the real twin: damped, settles before it pushes, and after a
jam looks again and re-aligns, with memory of its jams."""

from __future__ import annotations

import math

import numpy as np
import pytest

from connector_bc.connectors import load_connector
from connector_bc.demos.expert import (ALIGN_HEIGHT, APPROACH, BACKOFF, PUSH, TWIST, CleanLabelExpert,
                                      DescendFirstExpert, HumanLikeExpert, HumanLikeExpertConfig, operator_config)
from connector_bc.evaluation.runner import random_start_poses
from connector_bc.rollout import run_episode
from connector_bc.sim.env import ConnectorInsertionEnv
from connector_bc.sim.robot import SimRobot


def _swings(poses: np.ndarray) -> int:
    """Sign changes of dx, dy beyond 0.1 mm before the tip enters the mouth."""
    entered = np.flatnonzero(poses[:, 2] < 0)
    poses = poses[: entered[0]] if len(entered) else poses
    return sum(int((np.diff(np.sign(p[np.abs(p) > 1e-4])) != 0).sum()) for p in poses[:, :2].T)


def _rollout(connector: str, expert: HumanLikeExpert, poses, on_step=None):
    spec = load_connector(connector)
    env = ConnectorInsertionEnv(spec, "positioning", image_size=16)
    robot = SimRobot(env, seed=0)
    try:
        return [run_episode(robot, expert, p, max_steps=300, on_step=on_step) for p in poses]
    finally:
        env.close()


@pytest.mark.parametrize("connector", ["D", "A"])
def test_inserts_with_a_damped_approach(connector):
    spec = load_connector(connector)
    expert = HumanLikeExpert(spec, seed=3)
    traces: list[list[np.ndarray]] = []
    results = []
    for pose in random_start_poses(spec, 4, seed=11):
        traces.append([])
        results += _rollout(connector, expert, [pose], on_step=lambda t, obs, a, info: traces[-1].append(
            np.asarray(info["privileged"]["relative_pose"])))
    assert all(r.success for r in results)
    # The first version swung through the target 9.9 times per D demo on average (issue 13); this
    # one about once per axis (the wiggle adds a crossing now and then).
    assert np.mean([_swings(np.stack(t)) for t in traces]) <= 3


def test_descend_first_goes_straight_down_above_its_height_then_aligns_and_inserts():
    spec = load_connector("car_door")
    expert = DescendFirstExpert(spec, seed=3)
    traces: list[list[np.ndarray]] = []
    poses = [np.array([6e-3, -5e-3, 12e-3, 0.05]), np.array([-8e-3, 7e-3, 9e-3, -0.06])]
    results = []
    for pose in poses:
        traces.append([])
        results += _rollout("car_door", expert, [pose], on_step=lambda t, obs, a, info: traces[-1].append(
            np.asarray(info["privileged"]["relative_pose"])))
    assert all(r.success for r in results)
    for pose, trace in zip(poses, traces):
        trace = np.stack(trace)
        above = trace[trace[:, 2] > ALIGN_HEIGHT + 1e-3]
        assert len(above) > 5 and np.abs(above[:, :2] - pose[:2]).max() < 1.0e-3  # down, hardly sideways
        assert np.abs(trace[-1, :2]).max() < 0.5e-3  # then aligned and in


def test_a_jam_makes_it_back_off_look_again_and_realign():
    spec = load_connector("D")
    # A person who misjudges the lateral position by ~1 mm pushes beside the cavity and jams.
    config = HumanLikeExpertConfig(bias_lateral=1.2e-3, overshoot_probability=0.0)
    expert = HumanLikeExpert(spec, config, seed=0)
    phases: list[str] = []
    bias_norms: list[float] = []

    def record(t, obs, action, info):
        phases.append(expert.phase)
        bias_norms.append(float(np.hypot(*expert._bias[:2])))

    results = _rollout("D", expert, [np.array([0.0, 0.0, 0.0, 0.0])], on_step=record)
    assert expert.jams >= 1
    first_backoff = phases.index(BACKOFF)
    assert PUSH in phases[:first_backoff] and TWIST in phases[:first_backoff]  # it twisted before it gave up
    after = phases[first_backoff:]
    back_to_approach = after.index(APPROACH)
    assert back_to_approach > 0  # re-aligns before the next push
    # it looked again: the perception error shrinks after a jam (refocus 0.5 per jam)
    assert bias_norms[-1] < bias_norms[0]
    assert results[0].success


def test_never_reads_the_wrench_and_rejects_bad_config():
    spec = load_connector("D")
    expert = HumanLikeExpert(spec, seed=0)
    info = {"privileged": {"relative_pose": np.array([1e-3, 0.0, 2e-3, math.radians(2)])}}
    action = expert.select_action({"image": None}, info)  # no "wrench": a SpaceMouse has no force feedback
    assert action.shape == (6,) and np.all(np.isfinite(action))
    for field, value in (("smoothing", 0.0), ("lead_s", -1.0), ("refocus", 0.0), ("settle_steps", 0)):
        with pytest.raises(ValueError, match=field):
            HumanLikeExpertConfig(**{field: value})


def test_the_registry_makes_both_demonstrators_and_names_the_known_ones():
    from connector_bc.demos.demonstrators import DEFAULT_DEMONSTRATOR, DEMONSTRATORS, make_demonstrator
    from connector_bc.demos.expert_v1 import HumanLikeExpertV1

    class Env:
        unwrapped = type("U", (), {"spec_connector": load_connector("D")})()

    assert DEFAULT_DEMONSTRATOR == "human-like-1" and set(DEMONSTRATORS) == {
        "human-like-1", "human-like-2", "human-like-3", "human-like-1-dart", "human-like-2-coarse-sight",
        "human-like-2-clean-labels", "human-like-2-descend-first", "human-like-4", "spiral"}
    assert isinstance(make_demonstrator("human-like-1", Env()), HumanLikeExpertV1)
    assert isinstance(make_demonstrator("human-like-2", Env()), HumanLikeExpert)
    coarse = make_demonstrator("human-like-2-coarse-sight", Env())
    assert coarse.config.bias_lateral == 1.0e-3 and not coarse.config.yaw_from_corners
    assert isinstance(make_demonstrator("human-like-2-clean-labels", Env()), CleanLabelExpert)
    assert isinstance(make_demonstrator("human-like-2-descend-first", Env()), DescendFirstExpert)
    assert type(make_demonstrator("spiral", Env())).__name__ == "SpiralSearch"
    with pytest.raises(ValueError, match="human-like-1, human-like-2, human-like-3, human-like-1-dart"):
        make_demonstrator("robot-like", Env())


def test_clean_labels_execute_as_human_like_2_and_store_the_action_before_tremor_and_jitter():
    """Issue 36's label-noise row: the same executed demo, a label without tremor and jitter."""
    from connector_bc.demos.recorder import record_episode

    episodes = []
    for cls in (HumanLikeExpert, CleanLabelExpert):
        env = ConnectorInsertionEnv("D", image_size=32, seed=0, realism="hardware")
        expert = cls(env.spec_connector, config=operator_config(env.realism.operator), seed=3)
        env.reset(seed=11)
        episodes.append(record_episode(env, expert, random_start_poses(env.spec_connector, 1, 4)[0]))
    plain, clean = episodes
    assert plain.steps == clean.steps and np.array_equal(plain.data["wrench"], clean.data["wrench"])
    gap = np.abs(plain.data["action"] - clean.data["action"])
    # the 7 Hz tremor (0.03 of full scale) is on fx, fy only; the push and the tilts carry no noise
    assert 0.005 < gap[:, :2].mean() < 0.05 and gap[:, 2:5].max() < 1e-6


def test_the_spiral_demonstrator_records_the_spirals_own_episodes(tmp_path, capsys):
    """Issue 36: `collect --demonstrator spiral` records the spiral search itself, so its demos insert
    at the spiral's rate: on the same poses of the tiny D, the same successes and the same lengths."""
    import re

    import connector_bc.demos.commands as cmd
    from connector_bc.baselines import SpiralSearch
    from connector_bc.connectors import load_connector
    from connector_bc.data.store import DemoStore
    from connector_bc.evaluation.runner import evaluate_controller

    out = tmp_path / "spiral"
    args = ["--connector", "D", "--demonstrator", "spiral", "--realism", "ideal", "--grid", "1,2,2", "--val", "1",
            "--test", "1", "--image-size", "16", "--out", str(out)]
    assert cmd.collect(args, prog="collect") == 0
    attempts = int(re.search(r"\((\d+) attempts\)", capsys.readouterr().out).group(1))
    store = DemoStore.open(out)
    assert store.attrs["demonstrator"] == "spiral"
    poses = store.start_poses()
    planned = np.concatenate([poses["train"], poses["val"]])
    summary = evaluate_controller(lambda spec: SpiralSearch(spec), load_connector("D"), "positioning", planned,
                                  image_size=16, realism="ideal", progress=False)
    spiral = summary["episodes"]
    assert store.n_episodes == sum(e["success"] for e in spiral) >= 4  # the spiral inserts D nearly always
    assert attempts == store.n_episodes + 3 * sum(not e["success"] for e in spiral)  # a miss is retried, in vain
    assert sorted(store.episode_lengths) == sorted(e["steps"] for e in spiral if e["success"])
