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
from connector_bc.sim.frames import socket_to_tool_action


def _push_turned(env, yaw_error: float, release: bool) -> bool:
    """Privileged lateral alignment with the yaw servo aimed ``yaw_error`` beside the true yaw, then
    a 8 N push with the yaw held on that aim or released."""
    obs, info = env.reset(seed=7, options={"start_pose": [1.0e-3, -0.5e-3, 0.0, 0.0]})
    contact = False
    for _ in range(300):
        dx, dy, dz, dyaw = (float(v) for v in info["privileged"]["relative_pose"])
        fx, fy = -np.clip(dx / 1.5e-3, -1, 1), -np.clip(dy / 1.5e-3, -1, 1)
        yaw_t = -float(np.clip((dyaw - yaw_error) / math.radians(1.5), -1, 1))
        contact = contact or (math.hypot(dx, dy) < 0.2e-3 and abs(dyaw - yaw_error) < math.radians(0.3))
        if contact:
            push, fx, fy = 0.8, 0.5 * fx, 0.5 * fy
            yaw_t = 0.0 if release else yaw_t
        else:
            push = float(np.clip((dz - 1e-3) / 2e-3, -1, 1))
        obs, _, terminated, truncated, info = env.step(np.clip(socket_to_tool_action((fx, fy), push, yaw_t, dyaw), -1, 1))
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
