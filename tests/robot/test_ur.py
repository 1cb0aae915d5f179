"""URRobot on the fake RTDE pair: clamping, the watchdog, the stop path, the safety limits."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

from connector_bc.robot.fakes import FakeUR, fake_rtde_pair
from connector_bc.robot.ur import RobotFault, URRobot
from connector_bc.rollout import RunLoopConfig, run_episode

START = np.array([0.0, 0.0, 0.005, 0.0])


class Scripted:
    """A controller: ``actions[t]`` (the last one repeats); ``hooks[t]()`` runs before step t."""

    def __init__(self, actions, hooks=None, delay=0.0):
        self.actions = [np.asarray(a, np.float32) for a in actions]
        self.hooks = hooks or {}
        self.delay = delay
        self.t = 0

    def reset(self):
        self.t = 0

    def select_action(self, obs, info):
        t, self.t = self.t, self.t + 1
        if t in self.hooks:
            self.hooks[t]()
        if self.delay:
            time.sleep(self.delay(t) if callable(self.delay) else self.delay)
        return self.actions[min(t, len(self.actions) - 1)]


@pytest.fixture
def rig(make_config, spec):
    def make(ur: FakeUR | None = None, **overrides):
        control, receive, ur = fake_rtde_pair(ur)
        config = make_config(**overrides)
        return URRobot(config, control, receive, spec=spec, image_size=32), ur, config

    return make


def _wrenches(ur: FakeUR) -> np.ndarray:
    return np.array([args[2] for args in ur.of("forceMode")])


def _assert_stopped(ur: FakeUR, robot: URRobot) -> None:
    names = ur.names()
    assert "forceModeStop" in names and "stopScript" in names
    assert names.index("stopScript") > names.index("forceModeStop")
    assert "forceMode" not in names[names.index("forceModeStop"):], "force mode after the stop"
    assert robot._loop is None


def test_reset_sets_payload_damping_gain_and_tares(rig):
    robot, ur, config = rig(tcp_offset=(0, 0, 0.15, 0, 0, 0))
    result = run_episode(robot, Scripted([np.zeros(6)]), START, max_steps=2, config=config.loop_config())
    assert result.steps == 2
    names = ur.names()
    assert ur.of("setPayload") == [(0.4, [0.0, 0.0, 0.05])]
    assert ur.of("forceModeSetDamping") == [(config.damping,)] and ur.of("forceModeSetGainScaling") == [(config.gain_scaling,)]
    assert ur.of("setTcp") == [([0, 0, 0.15, 0, 0, 0],)]
    first_force = names.index("forceMode")
    assert max(names.index(n) for n in ("setPayload", "forceModeSetDamping", "forceModeSetGainScaling",
                                        "zeroFtSensor", "moveL")) < first_force
    # forceMode(task_frame, selection, wrench, type 2, limits) at ~500 Hz between initPeriod/waitPeriod
    _, selection, _, kind, limits = ur.of("forceMode")[0]
    assert selection == [1] * 6 and kind == 2 and limits == list(config.speed_limits)
    assert len(ur.of("forceMode")) > 20
    assert names.count("initPeriod") >= names.count("forceMode") and names.count("waitPeriod") >= names.count("forceMode") - 1
    _assert_stopped(ur, robot)


def test_target_wrench_is_clamped(rig):
    robot, ur, config = rig(wrench_limit=(8.0, 8.0, 8.0, 0.5, 0.5, 0.5))
    action = [5.0, -5.0, 0.5, 2.0, -2.0, 0.1]
    loop = RunLoopConfig(action_limit=(1.0, 1.0, 1.0, 1.0, 1.0, 0.05))
    result = run_episode(robot, Scripted([action]), START, max_steps=3, config=loop)
    assert result.steps == 3
    sent = _wrenches(ur)
    expected = [8.0, -8.0, 5.0, 0.5, -0.5, 0.05]  # clip to ±1 (±0.05 on tz), x max wrench, clip to wrench_limit
    nonzero = sent[np.abs(sent).sum(axis=1) > 0]
    assert len(nonzero) > 0
    np.testing.assert_allclose(nonzero, np.tile(expected, (len(nonzero), 1)), atol=1e-6)
    assert np.all(np.abs(sent) <= np.array([8, 8, 8, 0.5, 0.5, 0.5]) + 1e-9)


def test_selection_vector_and_limits(rig):
    robot, ur, config = rig(selection_vector=(0, 0, 1, 0, 0, 1))
    run_episode(robot, Scripted([np.zeros(6)]), START, max_steps=1)
    _, selection, _, _, limits = ur.of("forceMode")[0]
    assert selection == [0, 0, 1, 0, 0, 1]
    d, s = config.deviation_limits, config.speed_limits
    assert limits == [d[0], d[1], s[2], d[3], d[4], s[5]]


def test_task_frame_follows_the_tcp(rig):
    robot, ur, _ = rig()
    run_episode(robot, Scripted([np.zeros(6)]), START, max_steps=1)
    frame = ur.of("forceMode")[-1][0]
    np.testing.assert_allclose(frame, ur.tcp_pose, atol=1e-12)


def test_watchdog_stops_after_n_misses_and_never_repeats_the_target(rig):
    """80 ms per inference against a 50 ms deadline: each step is a miss, a zero wrench is sent
    instead of the late action, and the second miss in a row stops the loop."""
    robot, ur, config = rig(max_misses=2)
    loop = config.loop_config()
    assert loop.deadline_s == 0.05
    push = [0.0, 0.0, 0.5, 0.0, 0.0, 0.0]
    log = []
    t0 = time.monotonic()
    result = run_episode(robot, Scripted([push], delay=0.08), START, max_steps=50, config=loop, on_record=log.append)
    assert time.monotonic() - t0 < 2.0
    assert result.stop_reason == "deadline" and result.failure == "deadline" and not result.success
    assert result.misses == 2 and result.steps == 1
    assert [r.missed for r in log] == [True, True] and [r.consecutive_misses for r in log] == [1, 2]
    assert all(r.latency_s > 0.05 for r in log)
    assert all(np.all(r.target == 0) for r in log) and np.allclose(log[0].action, push)
    assert not np.any(_wrenches(ur)[:, 2] != 0), "the late push was sent"
    _assert_stopped(ur, robot)


def test_a_stalled_sensor_read_counts_as_a_miss(rig):
    """The robot's own observe time (an RTDE read that stalls 80 ms) counts toward the deadline."""
    ur = FakeUR()
    robot, ur, config = rig(ur, max_misses=1)
    ur.stall["getActualTCPForce"] = 0.08
    result = run_episode(robot, Scripted([np.zeros(6)]), START, max_steps=20, config=config.loop_config())
    assert result.stop_reason == "deadline" and result.steps == 0


def test_a_miss_then_on_time_resets_the_count(rig):
    robot, ur, config = rig(max_misses=2)
    slow_every_other = lambda t: 0.08 if t % 2 == 0 else 0.0  # noqa: E731
    log = []
    result = run_episode(robot, Scripted([np.zeros(6)], delay=slow_every_other), START, max_steps=4,
                         config=config.loop_config(), on_record=log.append)
    assert result.stop_reason is None and result.steps == 4 and result.misses == 2
    assert [r.consecutive_misses for r in log] == [1, 0, 1, 0]


def test_force_loop_sends_zero_when_the_target_goes_stale(rig):
    """With the run loop's watchdog off, a 150 ms stall still never repeats the last target for
    more than target_timeout: the 500 Hz loop falls back to a zero wrench."""
    robot, ur, config = rig()
    push = [0.0, 0.0, 0.5, 0.0, 0.0, 0.0]
    delay = lambda t: 0.15 if t == 2 else 0.0  # noqa: E731
    run_episode(robot, Scripted([push], delay=delay), START, max_steps=4, config=RunLoopConfig())
    z = _wrenches(ur)[:, 2]
    pushing = np.flatnonzero(z == 5.0)
    assert len(pushing) and np.any(z[pushing[0]:] == 0.0), "no zero wrench after the target went stale"
    assert z[-1] == 5.0  # ... and the next fresh target is sent again


def test_stop_runs_after_an_exception(rig):
    robot, ur, _ = rig()

    def boom():
        raise RuntimeError("policy crashed")

    with pytest.raises(RuntimeError, match="policy crashed"):
        run_episode(robot, Scripted([np.zeros(6)], hooks={2: boom}), START, max_steps=10)
    _assert_stopped(ur, robot)
    robot.stop()  # idempotent
    assert ur.names().count("stopScript") == 1


def test_stop_runs_when_the_force_loop_fails(rig):
    ur = FakeUR()
    robot, ur, _ = rig(ur)
    ur.fail["forceMode"] = ConnectionError("RTDE connection lost")
    with pytest.raises(RobotFault, match="force-mode loop failed"):
        run_episode(robot, Scripted([np.zeros(6)]), START, max_steps=10)
    names = ur.names()
    assert names.count("forceModeStop") == 2 and names[-1] == "stopScript"  # the loop's own + stop()


def test_stop_runs_when_reset_fails(rig):
    ur = FakeUR()
    robot, ur, _ = rig(ur)
    ur.fail["moveL"] = RuntimeError("moveL rejected")
    with pytest.raises(RuntimeError, match="moveL rejected"):
        run_episode(robot, Scripted([np.zeros(6)]), START)
    assert ur.names()[-2:] == ["forceModeStop", "stopScript"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_stops_the_loop_cleanly(rig, sig):
    robot, ur, config = rig()
    previous = signal.getsignal(sig)
    send = lambda: os.kill(os.getpid(), sig)  # noqa: E731
    result = run_episode(robot, Scripted([np.zeros(6)], hooks={2: send}), START, max_steps=50,
                         config=config.loop_config())
    assert result.stop_reason == "interrupted" and result.stop_detail == sig.name and result.steps == 3
    _assert_stopped(ur, robot)
    assert signal.getsignal(sig) is previous, "the handler was not restored"


def test_second_sigint_raises_at_once_and_still_stops(rig):
    robot, ur, config = rig()

    def twice():
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(KeyboardInterrupt):
        run_episode(robot, Scripted([np.zeros(6)], hooks={1: twice}), START, max_steps=50, config=config.loop_config())
    _assert_stopped(ur, robot)


def test_damage_limit_stops_and_the_force_loop_latches_zero(rig):
    ur = FakeUR(force=[0.0, 0.0, 60.0, 0.0, 0.0, 0.0])
    robot, ur, config = rig(ur)
    result = run_episode(robot, Scripted([[0, 0, 1.0, 0, 0, 0]]), START, max_steps=10, config=config.loop_config())
    assert result.stop_reason == "damage_limit" and "60.0 N > 50 N" in result.stop_detail
    assert result.steps == 0 and np.all(_wrenches(ur) == 0)
    _assert_stopped(ur, robot)


def test_force_peak_between_steps_is_caught(rig):
    """A 2 ms spike the 20 Hz observation misses is seen by the 500 Hz loop (info['peak_force'])."""
    calls = {"n": 0}

    def spike(state):
        calls["n"] += 1
        return [0, 0, 70.0 if calls["n"] == 40 else 0.0, 0, 0, 0]

    robot, ur, config = rig(FakeUR(force=spike))
    result = run_episode(robot, Scripted([np.zeros(6)]), START, max_steps=20, config=config.loop_config())
    assert result.stop_reason == "damage_limit"


def test_workspace_limit(rig, spec):
    ur = FakeUR()
    robot, ur, config = rig(ur)
    from connector_bc.robot.frames import tcp_pose_from_relative

    def drift():
        ur.tcp_pose = tcp_pose_from_relative((0.02, 0.0, 0.005, 0.0), config.socket_tcp_pose).tolist()

    result = run_episode(robot, Scripted([np.zeros(6)], hooks={2: drift}), START, max_steps=10,
                         config=config.loop_config(spec))
    assert result.stop_reason == "workspace" and "tcp x = 20.0 mm" in result.stop_detail
    _assert_stopped(ur, robot)


def test_push_inserts_and_reports_success(rig):
    """The fake moves along the commanded force: a push reaches the success depth, read from the TCP."""
    robot, ur, config = rig(FakeUR(admittance=0.002))
    result = run_episode(robot, Scripted([[0, 0, 1.0, 0, 0, 0]]), START, max_steps=40, config=config.loop_config())
    assert result.success and result.failure is None and result.info["insertion_depth"] >= 0.0096
    _assert_stopped(ur, robot)


def test_timeout_is_classified(rig):
    robot, ur, config = rig(max_steps=3)
    result = run_episode(robot, Scripted([np.zeros(6)]), START, max_steps=10, config=config.loop_config())
    assert result.steps == 3 and result.failure == "timeout"


def test_reset_reuploads_the_script_and_retracts(rig):
    robot, ur, config = rig(FakeUR(admittance=0.002))
    run_episode(robot, Scripted([[0, 0, 1.0, 0, 0, 0]]), START, max_steps=40)
    assert robot.receive.getActualTCPPose()[2] < config.socket_tcp_pose[2]  # inside the socket
    n_moves = len(ur.of("moveL"))
    run_episode(robot, Scripted([np.zeros(6)]), START, max_steps=1)
    assert "reuploadScript" in ur.names()
    moves = ur.of("moveL")[n_moves:]
    assert len(moves) == 3
    assert moves[0][0][2] == pytest.approx(config.socket_tcp_pose[2] + config.approach_height)  # straight up first
    assert all(m[1] == config.move_speed for m in moves)


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_non_finite_force_reading_stops_at_once_and_latches_zero(rig, bad):
    """Issue 19 #2: NaN > force_limit is False, so a NaN reading used to disable the damage limit
    (a fake UR reading NaN had `blind` push 6 N for 187 commands)."""
    robot, ur, config = rig(FakeUR(force=[0.0, 0.0, bad, 0.0, 0.0, 0.0]))
    result = run_episode(robot, Scripted([[0, 0, 0.6, 0, 0, 0]]), START, max_steps=50, config=config.loop_config())
    assert result.stop_reason == "invalid_sensor" and not result.success
    assert result.steps == 0
    assert np.all(_wrenches(ur) == 0)  # the 500 Hz loop latched zero: nothing was pushed
    _assert_stopped(ur, robot)


@pytest.mark.parametrize("bad", [float("inf"), float("-inf"), float("nan")])
def test_non_finite_action_is_refused_not_mapped_to_a_number(make_config, bad):
    """Issue 19 #3: URConfig.scale mapped ±inf to 0; now nothing below the run loop hides it."""
    config = make_config()
    with pytest.raises(ValueError, match="non-finite"):
        config.scale(np.array([0, 0, bad, 0, 0, 0]))
