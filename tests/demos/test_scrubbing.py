"""human-like-4 (demos/scrubbing.py): a coarse-sighted operator who slides the plug over the face."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from connector_bc.connectors import load_connector
from connector_bc.demos.expert import COARSE_SIGHT, PUSH, HumanLikeExpertConfig
from connector_bc.demos.scrubbing import SCRUB, ScrubConfig, ScrubbingExpert
from connector_bc.rollout import run_episode
from connector_bc.sim.env import ConnectorInsertionEnv
from connector_bc.sim.robot import SimRobot


def test_a_plug_that_stops_on_the_face_is_slid_until_it_drops_then_pushed_home():
    spec = load_connector("D")
    # the aim is off by 1.2 mm, 1.5 x D's capture zone (clearance + chamfer 0.8 mm): the plug lands on the face;
    # the slide reaches 3 sigma of the 1-mm sight, so it covers the mouth
    config = dataclasses.replace(HumanLikeExpertConfig(), yaw_from_corners=False, overshoot_probability=0.0,
                                 **{**COARSE_SIGHT, "jitter_lateral": 0.0, "bias_yaw": 0.0,
                                    "jitter_yaw": 0.0})
    expert = ScrubbingExpert(spec, config, seed=0)
    phases: list[str] = []
    env = ConnectorInsertionEnv(spec, "positioning", image_size=16)
    robot = SimRobot(env, seed=0)
    try:
        expert.reset()
        expert._bias = np.array([1.2e-3, 0.0, 0.0, 0.0])  # what the person believes is the centre
        expert.reset = lambda: None  # keep that belief for the episode run_episode starts
        result = run_episode(robot, expert, np.zeros(4), max_steps=300,
                             on_step=lambda t, obs, a, info: phases.append(expert.phase))
    finally:
        env.close()
    assert expert.scrubs >= 1 and expert.drops >= 1
    first_scrub = phases.index(SCRUB)
    assert PUSH in phases[:first_scrub] and PUSH in phases[first_scrub:]  # pushed, slid, pushed home
    assert result.success


def test_scrub_config_refuses_values_outside_their_range():
    for field, value, match in (("scrub_speed", 0.0, "scrub_speed"), ("scrub_speed", 1.0, "full-deflection"),
                                ("face_depth", 1.5, "face_depth"), ("judge_smoothing", 0.0, "judge_smoothing")):
        with pytest.raises(ValueError, match=match):
            ScrubConfig(**{field: value})


def test_hardware_2_is_hardware_with_a_coarse_sighted_operator_and_human_like_4():
    from connector_bc.demos.demonstrators import default_demonstrator, make_demonstrator
    from connector_bc.sim.realism import HARDWARE_2_OPERATOR, PROFILES, resolve_realism

    frozen, second = PROFILES["hardware"], PROFILES["hardware-2"]
    assert frozen.values_id == "hardware@eb918148b757"  # the frozen profile's cells keep their keys
    assert second.values_id == "hardware-2@6290f6e6429f"  # a results key: change it only with a new name
    for factor in ("ft", "camera", "controller", "parts"):
        assert getattr(second, factor) == getattr(frozen, factor)
    assert dataclasses.replace(second.operator, **{k: getattr(frozen.operator, k) for k in HARDWARE_2_OPERATOR}) \
        == frozen.operator
    assert second.operator.bias_lateral == 1.0e-3 and second.operator.lag_steps == frozen.operator.lag_steps
    assert resolve_realism("hardware-2").spec == "hardware-2"
    assert default_demonstrator(second) == "human-like-4"
    assert default_demonstrator(frozen) == "human-like-2"
    assert default_demonstrator(resolve_realism("hardware-2:operator=off")) == "human-like-1"

    class Env:
        unwrapped = type("U", (), {"spec_connector": load_connector("D"), "realism": second})()

    expert = make_demonstrator("human-like-4", Env())
    assert isinstance(expert, ScrubbingExpert) and expert.config.bias_lateral == 1.0e-3
