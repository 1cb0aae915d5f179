"""Issue 13's cause on the small housings: a plug that reaches the mouth laterally aligned but
turned beyond the yaw tolerance stalls while the yaw is held, and goes in when the twist is let go
(the compliant wrist lets the chamfer turn it). ``human-like-3`` demonstrates the letting go."""

from __future__ import annotations

import math

import numpy as np
import pytest

from connector_bc.demos.demonstrators import make_demonstrator
from connector_bc.demos.expert_v1 import HumanLikeExpertV1Config
from connector_bc.sim.env import ConnectorInsertionEnv
from connector_bc.sim.scripted import TurnedPushController


def _push_turned(env, yaw_error: float, release: bool) -> bool:
    controller = TurnedPushController(yaw_error, release=release, push=0.8)
    obs, info = env.reset(seed=7, options={"start_pose": [1.0e-3, -0.5e-3, 0.0, 0.0]})
    for _ in range(300):
        obs, _, terminated, truncated, info = env.step(controller.select_action(obs, info))
        if terminated or truncated:
            break
    return bool(info["is_success"])


def test_a_turned_plug_stalls_while_the_yaw_is_held_and_goes_in_when_it_is_let_go():
    env = ConnectorInsertionEnv("D", "positioning", image_size=16, realism="ideal")
    try:
        turned = math.radians(2.5)  # D's yaw tolerance is about 1.4 degrees
        assert not _push_turned(env, turned, release=False)
        assert _push_turned(env, turned, release=True)
    finally:
        env.close()


def test_human_like_3_lets_go_of_the_twist_only_in_contact_and_inserts():
    env = ConnectorInsertionEnv("D", "positioning", image_size=16, realism="ideal")
    try:
        hold, release = make_demonstrator("human-like-1", env, seed=2), make_demonstrator("human-like-3", env, seed=2)
        assert release.config.contact_yaw == "release" and hold.config.contact_yaw == "hold"
        yaw_actions = {"hold": [], "release": []}
        for name, expert in (("hold", hold), ("release", release)):
            obs, info = env.reset(seed=3, options={"start_pose": [2.0e-3, 1.0e-3, 0.0, math.radians(3.0)]})
            expert.reset()
            for _ in range(300):
                action = expert.select_action(obs, info)
                yaw_actions[name].append((expert._inserting, float(action[5])))
                obs, _, terminated, truncated, info = env.step(action)
                if terminated or truncated:
                    break
            assert info["is_success"], name
        # the same start, the same seeds: until the first push the two act alike
        first_push = next(i for i, (inserting, _) in enumerate(yaw_actions["release"]) if inserting)
        np.testing.assert_allclose([a for _, a in yaw_actions["hold"][:first_push]],
                                   [a for _, a in yaw_actions["release"][:first_push]])
    finally:
        env.close()


def test_contact_yaw_rejects_an_unknown_mode():
    with pytest.raises(ValueError, match="contact_yaw"):
        HumanLikeExpertV1Config(contact_yaw="loose")
