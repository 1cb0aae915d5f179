"""The loop that drives the UR drives the twin: same outcomes as ``evaluate``, with the watchdog
and the safety limits switched on."""

from __future__ import annotations

import dataclasses

import numpy as np

from connector_bc import rollout
from connector_bc.evaluation.runner import evaluate_controller, random_start_poses
from connector_bc.robot.ur import URRobot
from connector_bc.rollout import RunLoopConfig, Workspace, run_episode
from connector_bc.sim.env import ConnectorInsertionEnv
from connector_bc.sim.robot import SimRobot
from connector_bc.sim.scripted import ExpertController

IMAGE = 16


def test_evaluate_and_robot_run_call_the_one_run_loop():
    import connector_bc.evaluation.runner as runner
    import connector_bc.robot_commands as commands

    assert runner.run_episode is rollout.run_episode and commands.run_episode is rollout.run_episode
    # both robots satisfy the one Robot protocol with the same signatures (issue 19 #11: this line
    # used to assert only that two methods were callable)
    import inspect

    for name in ("reset", "step", "stop"):
        ours = [list(inspect.signature(getattr(cls, name)).parameters) for cls in (URRobot, SimRobot)]
        assert ours[0] == ours[1] == list(inspect.signature(getattr(rollout.Robot, name)).parameters), name


def test_twin_through_the_robot_loop_matches_evaluate(spec, make_config):
    poses = random_start_poses(spec, 3, seed=7)
    summary = evaluate_controller(lambda s: ExpertController(s), spec, "car_door", poses, image_size=IMAGE,
                                  seed=7, progress=False)
    # The hardware loop config, with the watchdog on (a generous deadline: sim time is not wall time,
    # and the CI machine is shared) and the damage and workspace limits of the UR defaults.
    hardware = make_config().loop_config(spec)
    loop = dataclasses.replace(hardware, deadline_s=1.0, handle_signals=True)
    assert loop.force_limit == 50.0 and isinstance(loop.workspace, Workspace)
    env = ConnectorInsertionEnv(spec, "car_door", image_size=IMAGE)
    robot = SimRobot(env, seed=7)
    controller = ExpertController(spec)
    records = []
    try:
        results = [run_episode(robot, controller, pose, max_steps=env.max_steps, config=loop,
                               on_record=records.append) for pose in poses]
    finally:
        env.close()
    got = [(r.success, r.steps, r.failure) for r in results]
    want = [(e["success"], e["steps"], e["failure"]) for e in summary["episodes"]]
    assert got == want
    assert summary["successes"] >= 2
    assert all(r.stop_reason is None and r.misses == 0 for r in results)
    assert len(records) == sum(r.steps for r in results)
    assert all(np.all(np.abs(rec.target) <= 1) for rec in records)


def test_default_config_is_the_twins():
    assert RunLoopConfig() == RunLoopConfig(deadline_s=None, force_limit=None, workspace=None, handle_signals=False)
