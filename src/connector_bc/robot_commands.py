"""``connector-bc robot run | record | check`` (docs/real_robot.md).

- ``run``: roll a policy out on the UR, one episode per start pose (the same seeded poses as
  ``evaluate --seed``), every step logged to ``OUT/runlog.zarr`` and the summary, in
  ``evaluate``'s JSON schema, to ``OUT/result.json``. A safety stop ends the session.
- ``record``: teleoperated demonstrations with the SpaceMouse into a demo store
  (``robot/record.py``).
- ``improve``: ``run`` with the SpaceMouse as a gate (improve/gate.py): a deflection takes over,
  0.5 s of rest hands back; every corrected rollout the operator confirms goes into ``--data`` as
  an intervention episode with a per-step actor column (HG-DAgger).
- ``check``: no motion; print the tool-frame wrench and the tip pose relative to the socket at
  5 Hz, for the first-run checklist.

A module of its own above every layer, beside ``cli.py`` (docs/ARCHITECTURE.md), not in
``robot/``: ``run`` takes its controller from ``evaluation.controllers`` and ``improve`` its loop
from ``improve/``, both of which import the twin, and the robot package never imports the twin.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from collections.abc import Callable
from typing import Annotated, Any, Literal

import numpy as np
import tyro

from connector_bc.robot.config import CameraConfig, URConfig
from connector_bc.rollout import run_episode

Robot = Annotated[URConfig, tyro.conf.OmitArgPrefixes]


# kw_only: the shared fields come first, and a subclass may still add required ones (--policy)
@dataclass(kw_only=True)
class SessionArgs:
    """What every session on the UR names: the arm, the connector in its setup, and the camera."""

    robot: Robot
    connector: str = "car_door"
    setup: str = "car_door"
    camera: CameraConfig = field(default_factory=CameraConfig)


@dataclass(kw_only=True)
class RolloutArgs(SessionArgs):
    """What `run` and `improve` add, both rolling a policy out: a camera-less run, and what a
    safety stop ends."""

    no_camera: bool = False
    """Run without a camera (blind policies and baselines): the image is zeros."""
    continue_after_stop: bool = False
    """Go on to the next pose after a safety stop (deadline, damage, workspace) instead of ending."""


@dataclass(kw_only=True)
class RunArgs(RolloutArgs):
    """Run a policy on a real UR in force mode (Ctrl-C stops safely)."""

    policy: str
    """A trained run PATH, or blind, stride, spiral (the scripted expert needs the twin's privileged info)."""
    out: Path = Path("runs/robot")
    """Writes OUT/runlog.zarr (every step) and OUT/result.json; must not hold a run log yet."""
    trials: int = 10
    seed: int = 0
    """Start poses: uniformly random from this seed, the same poses as `evaluate --seed`."""
    runtime: Literal["torch", "onnx"] = "torch"
    """Run a trained policy's network in torch or in onnxruntime (steadier under load: the README
    measured a worst step of 334 ms in torch on a loaded machine, 8.7 ms in onnxruntime)."""
    warmup_steps: int = 50
    """Inferences timed before the first trial; a p99 above half the deadline prints a warning."""
    residual: str = "auto"
    """A trained run's residual RL correction (docs/finetune.md): auto (RUN/residual when the run has
    one), none (the BC policy alone) or a PATH. It runs in torch, in the same loop with the same limits;
    the clamp applies to BC + residual."""


@dataclass(kw_only=True)
class RecordArgs(SessionArgs):
    """Record teleoperated demonstrations on a real UR with the SpaceMouse."""

    out: Path
    """The demo store (created, or continued with --resume)."""
    grid: str | None = "3,6,6"
    """Training grid m_axial,m_x,m_y (paper: 3,6,6 = 108); or give --demos M."""
    demos: int | None = None
    n_val: int = 10
    seed: int = 0
    """Planner seed."""
    max_attempts: int = 3
    attempt_steps: int = 600
    """Steps per attempt (30 s): a human needs longer than a policy (the arm's --max-steps is a
    policy's episode; one name for both would clash on the command line)."""
    resume: bool = False


@dataclass(kw_only=True)
class ImproveArgs(RolloutArgs):
    """Roll a policy out on a real UR with the SpaceMouse as a gate (HG-DAgger) and record the
    corrections: a deflection takes over at once, 0.5 s of rest hands back (docs/real_robot.md)."""

    policy: str
    """A trained run PATH (or blind, stride, spiral for a dry run)."""
    data: Path
    """The store the corrections go to (source intervention, a per-step actor column). Created as a
    copy of the run's dataset when it does not exist; the run's own store is never written."""
    out: Path = Path("runs/robot-improve")
    """Writes OUT/result.json (every rollout, its operator steps and take-overs)."""
    episodes: int = 10
    """Gated rollouts, from fresh tolerance-region poses (never the store's test poses)."""
    seed: int = 0
    round: int = 1
    """Which round these poses are for (a new round draws new poses)."""
    deadzone: float = 0.1
    """A deflection beyond this fraction of full scale, on any axis, takes over."""
    rest_s: float = 0.5
    """This long with the puck at rest hands back to the policy, s."""


@dataclass
class CheckArgs:
    """Print the tool-frame wrench and the tip pose; no motion. Push the plug by hand to check signs."""

    robot_ip: str
    socket_tcp_pose: tuple[float, float, float, float, float, float] | None = None
    seconds: float = 10.0


def connect_robot(config: URConfig, spec: Any, camera: Any | None, image_size: int) -> Any:
    """The hardware boundary (tests replace it with the fake RTDE pair)."""
    from connector_bc.robot.ur import URRobot

    return URRobot.connect(config, spec=spec, camera=camera, image_size=image_size)


def _camera_and_robot(camera_config: CameraConfig | None, config: URConfig, spec: Any,
                      image_size: int) -> tuple[Any | None, Any]:
    """The camera (none for ``camera_config`` None: --no-camera) and the connected robot of every
    session; a robot that fails to connect closes the camera first."""
    camera = None if camera_config is None else open_camera(
        dataclasses.replace(camera_config, image_size=image_size, max_age=config.period))
    try:
        return camera, connect_robot(config, spec, camera, image_size)
    except BaseException:
        if camera is not None:
            camera.close()
        raise


def open_camera(config: CameraConfig) -> Any:
    from connector_bc.robot.camera import Camera

    return Camera.open(config)


def _fmt_pose(pose: np.ndarray) -> str:
    return f"({pose[0] * 1e3:+.1f}, {pose[1] * 1e3:+.1f}, {pose[2] * 1e3:+.1f} mm, {np.degrees(pose[3]):+.1f} deg)"


def warn_if_slow(controller: Any, image_size: int, deadline: float, steps: int) -> dict[str, float] | None:
    """Time ``steps`` inferences of a trained policy before the robot moves; warn when the p99 is
    above half the deadline (a loaded PC misses deadlines, and each miss sends a zero wrench)."""
    if steps <= 0 or not hasattr(controller, "observe"):
        return None  # scripted controllers and baselines cost nothing
    from connector_bc.policy.latency import inference_latency

    latency = inference_latency(controller, steps, warmup=5)
    if latency["p99"] > 0.5 * deadline * 1e3:
        print(f"warning: policy inference p99 {latency['p99']:.1f} ms over {steps} warm-up steps is above half the "
              f"{deadline * 1e3:.0f} ms deadline; expect deadline misses (try --runtime onnx, or free the CPU)",
              file=sys.stderr)
    controller.reset()
    return latency


def _until_stopped(episodes: Callable[[], int], robot: Any, teleop: Any | None = None) -> int:
    """Run a session's episode loop and return its exit code; Ctrl-C ends it with 130. Either way
    the robot leaves force mode (and ``teleop``, the SpaceMouse, is released) before anything is
    written."""
    try:
        return episodes()
    except KeyboardInterrupt:
        print("interrupted; the robot is out of force mode", file=sys.stderr)
        return 130
    finally:
        robot.close()
        if teleop is not None:
            teleop.close()


def run(argv: list[str], prog: str) -> int:
    args = tyro.cli(RunArgs, args=argv, prog=prog)
    from connector_bc.connectors import load_connector
    from connector_bc.evaluation.controllers import controller_factory
    from connector_bc.evaluation.runner import pose_to_dict, random_start_poses, summarise
    from connector_bc.data.inputs import ON_ROBOT, extra_dim
    from connector_bc.robot.runlog import EpisodeBuffer, RunLog

    if args.trials < 1:
        print(f"{prog}: --trials = {args.trials}: must be >= 1", file=sys.stderr)
        return 2
    if (args.out / "runlog.zarr").exists():
        print(f"{prog}: {args.out / 'runlog.zarr'} exists; choose another --out", file=sys.stderr)
        return 2
    spec = load_connector(args.connector)
    factory = controller_factory(args.policy, residual=args.residual)
    twin_only = [name for name in getattr(factory, "inputs", ()) if not ON_ROBOT.get(name, True)]
    if twin_only:
        print(f"{prog}: --policy {args.policy}: the policy reads the {twin_only[0]} input (the true plug pose in the "
              "socket frame), which only the twin has; a robot cannot run it (data/inputs.py)", file=sys.stderr)
        return 2
    if args.runtime == "onnx" and extra_dim(getattr(factory, "inputs", ())):
        print(f"{prog}: --runtime onnx: --policy {args.policy} reads --inputs {','.join(factory.inputs)}; the ONNX "
              "runtime feeds the wrench and image only: use --runtime torch", file=sys.stderr)
        return 2
    controller = factory(spec)
    image_size = getattr(factory, "image_size", None) or args.camera.image_size
    residual = getattr(factory, "residual", None)
    if residual is not None:
        print(f"residual: {residual} (BC + residual; --residual none runs the BC policy alone)")
    if args.runtime == "onnx":
        if getattr(factory, "image_size", None) is None:
            raise ValueError(f"--runtime onnx: --policy {args.policy} is not a trained run (nothing to run in onnxruntime)")
        if residual is not None:
            raise ValueError(f"--runtime onnx: {residual} is a residual, which runs in torch only; pass "
                             "--runtime torch, or --residual none for the BC policy alone in onnxruntime")
        from connector_bc.policy.export import load_onnx_policy

        controller = load_onnx_policy(args.policy)
    config = args.robot
    warn_if_slow(controller, image_size, config.deadline, args.warmup_steps)
    loop = config.loop_config(spec)
    poses = random_start_poses(spec, args.trials, args.seed)
    camera, robot = _camera_and_robot(None if args.no_camera else args.camera, config, spec, image_size)
    episodes: list[dict[str, Any]] = []
    stops: dict[str, int] = {}

    def trials() -> int:  # the exit code: 0, 3 (a safety stop) or 130 (interrupted)
        args.out.mkdir(parents=True, exist_ok=True)
        log = RunLog(args.out / "runlog.zarr", image_size,
                     attrs={"connector": spec.name, "setup": args.setup, "policy": args.policy, "seed": args.seed,
                            "residual": None if residual is None else str(residual),
                            "robot": {k: v for k, v in dataclasses.asdict(config).items() if k != "robot_ip"}})
        for i, pose in enumerate(poses):
            buffer = EpisodeBuffer()
            try:
                result = run_episode(robot, controller, pose, on_step=buffer.after_step, max_steps=config.max_steps,
                                     config=loop, on_record=buffer.add)
            except BaseException as exc:
                log.add(buffer, None, connector=spec.name, setup=args.setup, policy=args.policy, pose_index=i,
                        start_pose=pose, failure=f"error: {type(exc).__name__}")
                raise
            log.add(buffer, result, connector=spec.name, setup=args.setup, policy=args.policy, pose_index=i,
                    start_pose=pose)
            episodes.append({"index": i, "start_pose": pose_to_dict(pose), "success": result.success,
                             "steps": result.steps, "failure": result.failure, "stop_reason": result.stop_reason,
                             "stop_detail": result.stop_detail, "misses": result.misses,
                             "max_latency_ms": result.max_latency_s * 1e3})
            outcome = "success" if result.success else f"{result.failure} {result.stop_detail or ''}".strip()
            print(f"trial {i + 1}/{len(poses)} {_fmt_pose(pose)}: {outcome}, {result.steps} steps, "
                  f"{result.misses} deadline misses, max latency {result.max_latency_s * 1e3:.0f} ms")
            if result.stop_reason is not None:
                stops[result.stop_reason] = stops.get(result.stop_reason, 0) + 1
                if result.stop_reason == "interrupted" or not args.continue_after_stop:
                    print(f"stopped: {result.stop_reason} ({result.stop_detail}); the robot is out of force mode")
                    return 130 if result.stop_reason == "interrupted" else 3
        return 0

    code = _until_stopped(trials, robot)
    summary = {"policy": args.policy, "connector": spec.name, "setup": args.setup, "seed": args.seed,
               "image_size": image_size, "device": "ur", "residual": None if residual is None else str(residual), **summarise(episodes), "stops": stops, "episodes": episodes}
    (args.out / "result.json").write_text(json.dumps(summary, indent=2))
    print(f"{summary['successes']}/{summary['trials']} inserted; log {args.out / 'runlog.zarr'}, "
          f"summary {args.out / 'result.json'}")
    return code


def record(argv: list[str], prog: str) -> int:
    args = tyro.cli(RecordArgs, args=argv, prog=prog)
    from connector_bc.connectors import load_connector
    from connector_bc.data.store import DemoStore
    from connector_bc.demos.planner import PlannerConfig, parse_grid
    from connector_bc.demos.teleop import SpaceMouseController, TeleopUnavailable
    from connector_bc.robot.record import make_store, record_session

    spec = load_connector(args.connector)
    try:
        teleop = make_teleop()
    except TeleopUnavailable as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    if args.out.exists():
        if not args.resume:
            print(f"{prog}: {args.out} exists; pass --resume to continue it", file=sys.stderr)
            return 2
        store = DemoStore.open(args.out, mode="a")
    else:
        planner = (PlannerConfig(grid=None, demos=args.demos, n_val=args.n_val, seed=args.seed) if args.demos
                   else PlannerConfig(grid=parse_grid(args.grid), n_val=args.n_val, seed=args.seed))
        store = make_store(args.out, spec, args.setup, args.camera.image_size, planner,
                           {"teleop": "spacemouse", "seed": args.seed, "device": "ur"})
    config = dataclasses.replace(args.robot, max_steps=args.attempt_steps)
    _, robot = _camera_and_robot(args.camera, config, spec, store.image_size[0])
    try:
        result = record_session(store, robot, teleop, connector=spec.name, setup=args.setup, source="spacemouse",
                                loop=config.loop_config(spec), max_steps=args.attempt_steps,
                                max_attempts=args.max_attempts)
    finally:
        robot.close()
        if isinstance(teleop, SpaceMouseController):
            teleop.close()
    print(f"store {args.out}: {store.n_episodes} episodes; this session {result.recorded} recorded, "
          f"{result.failed} failed, {result.discarded} discarded")
    if result.given_up:
        print(f"given up after {args.max_attempts} attempts: {result.given_up}")
    return 130 if result.quit else 0


def ask_operator(prompt: str) -> str:
    """The y/n/d/q question after a corrected rollout (tests replace it)."""
    return input(prompt)


def improve(argv: list[str], prog: str) -> int:
    """``robot improve``: the run loop of ``robot run`` (same watchdog and limits) with a SpaceMouse gate."""
    args = tyro.cli(ImproveArgs, args=argv, prog=prog)
    from connector_bc.connectors import load_connector
    from connector_bc.data.store import DemoStore
    from connector_bc.demos.teleop import SpaceMouseController, TeleopUnavailable
    from connector_bc.evaluation.controllers import controller_factory
    from connector_bc.evaluation.runner import pose_to_dict
    from connector_bc.improve.gate import SpaceMouseGate, SpaceMouseGateConfig
    from connector_bc.improve.loop import copy_store, fresh_poses, rollout_seed
    from connector_bc.robot.record import _failure_label, confirm
    from connector_bc.robot.runlog import EpisodeBuffer

    if args.episodes < 1:
        raise ValueError(f"--episodes {args.episodes}: must be >= 1")
    config = args.robot
    gate_config = SpaceMouseGateConfig(deadzone=args.deadzone, rest_s=args.rest_s, control_hz=config.control_hz)
    spec = load_connector(args.connector)
    factory = controller_factory(args.policy)
    controller = factory(spec)
    image_size = getattr(factory, "image_size", None) or args.camera.image_size
    if not args.data.exists():
        from connector_bc.evaluation.runs import run_dataset

        if getattr(factory, "image_size", None) is None:
            raise ValueError(f"--data {args.data}: does not exist, and --policy {args.policy} is not a trained run "
                             "whose dataset could be copied")
        base, _ = run_dataset(Path(args.policy))
        copy_store(Path(base.path), args.data)
    store = DemoStore.open(args.data, mode="a")
    if store.image_size != (image_size, image_size):
        raise ValueError(f"--data {args.data}: images are {store.image_size[0]} px, the policy's {image_size} px")
    try:
        teleop = make_teleop()
    except TeleopUnavailable as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    gate = SpaceMouseGate(teleop, gate_config)
    poses = fresh_poses(spec, args.seed, args.round, args.episodes, store.start_poses()["test"])
    loop = config.loop_config(spec)
    camera, robot = _camera_and_robot(None if args.no_camera else args.camera, config, spec, image_size)
    from connector_bc.data.store import EpisodeMeta, FailedAttempt

    episodes: list[dict[str, Any]] = []

    def rollouts() -> int:  # the exit code: 0, 3 (a safety stop) or 130 (interrupted, or the operator quit)
        for i, pose in enumerate(poses):
            where = f"rollout {i + 1}/{len(poses)} {_fmt_pose(pose)}"
            buffer = EpisodeBuffer()
            result = run_episode(robot, controller, pose, on_step=buffer.after_step, max_steps=config.max_steps,
                                 config=loop, on_record=buffer.add, gate=gate)
            row = {"index": i, "start_pose": pose_to_dict(pose), "success": result.success, "steps": result.steps,
                   "operator_steps": result.operator_steps, "interventions": result.interventions,
                   "failure": result.failure, "stop_reason": result.stop_reason, "stop_detail": result.stop_detail,
                   "stored": None}
            print(f"{where}: {'success' if result.success else result.failure}, {result.steps} steps, "
                  f"{result.operator_steps} by the operator ({len(result.interventions)} take-overs)")
            if result.stop_reason == "interrupted":
                episodes.append(row)
                return 130
            if result.operator_steps > 0 and len(buffer):
                answer = confirm(ask_operator, result, where)
                seed = rollout_seed(args.seed, args.round, i)
                start = tuple(float(v) for v in pose)
                if answer == "y":
                    store.add_episode(buffer.data(), EpisodeMeta(
                        connector=spec.name, setup=args.setup, source="intervention", split="train", pose_index=-1,
                        start_pose=start, success=True, seed=seed))
                    row["stored"] = "episode"
                elif answer == "n":
                    store.add_failed_attempt(FailedAttempt(split="train", pose_index=-1, start_pose=start,
                                                           failure=_failure_label(result), steps=len(buffer),
                                                           seed=seed, source="intervention", attempt=0))
                    row["stored"] = "failed_attempt"
                episodes.append(row)
                if answer == "q":
                    return 130
            else:
                episodes.append(row)
            if result.stop_reason is not None and not args.continue_after_stop:
                print(f"stopped: {result.stop_reason} ({result.stop_detail}); the robot is out of force mode")
                return 3
        return 0

    code = _until_stopped(rollouts, robot, teleop if isinstance(teleop, SpaceMouseController) else None)
    args.out.mkdir(parents=True, exist_ok=True)
    summary = {"policy": args.policy, "connector": spec.name, "setup": args.setup, "data": str(args.data),
               "seed": args.seed, "round": args.round, "device": "ur", "gate": dataclasses.asdict(gate_config),
               "operator_steps": sum(e["operator_steps"] for e in episodes),
               "stored": sum(e["stored"] == "episode" for e in episodes), "episodes": episodes}
    (args.out / "result.json").write_text(json.dumps(summary, indent=2, default=str))
    print(f"{summary['stored']} corrected episodes stored in {args.data}; {summary['operator_steps']} operator steps; "
          f"summary {args.out / 'result.json'}")
    return code


def make_teleop() -> Any:
    from connector_bc.demos.teleop import SpaceMouseController

    return SpaceMouseController()


def check(argv: list[str], prog: str) -> int:
    args = tyro.cli(CheckArgs, args=argv, prog=prog)
    import rtde_receive

    from connector_bc.robot.frames import base_to_tool_wrench, relative_from_tcp_pose

    receive = rtde_receive.RTDEReceiveInterface(args.robot_ip)
    try:
        end = time.monotonic() + args.seconds
        while time.monotonic() < end:
            pose = receive.getActualTCPPose()
            w = base_to_tool_wrench(receive.getActualTCPForce(), pose)
            line = f"tool wrench F ({w[0]:+6.1f}, {w[1]:+6.1f}, {w[2]:+6.1f}) N  T ({w[3]:+.2f}, {w[4]:+.2f}, {w[5]:+.2f}) N.m"
            if args.socket_tcp_pose is not None:
                line += "  tip " + _fmt_pose(relative_from_tcp_pose(pose, args.socket_tcp_pose))
            print(line, flush=True)
            time.sleep(0.2)
    finally:
        receive.disconnect()
    return 0


SUBCOMMANDS = {"run": run, "record": record, "improve": improve, "check": check}


def robot(argv: list[str], prog: str) -> int:
    """``connector-bc robot {run,record,improve,check} ...``"""
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in SUBCOMMANDS:
        usage = (f"usage: {prog} {{run,record,improve,check}} [ARGS...]\n\n"
                 "  run     roll a policy out on the UR (--policy RUN --robot-ip IP ...)\n"
                 "  record  teleoperated demonstrations with the SpaceMouse\n"
                 "  improve roll a policy out with the SpaceMouse as a gate; store the corrections\n"
                 "  check   print the tool-frame wrench and the tip pose (no motion)\n")
        known = not argv or argv[0] in ("-h", "--help")
        print(usage if known else f"{prog}: unknown subcommand {argv[0]!r}; known: run, record, improve, check\n{usage}",
              file=sys.stdout if known else sys.stderr)
        return 0 if known else 2
    return int(SUBCOMMANDS[argv[0]](argv[1:], prog=f"{prog} {argv[0]}") or 0)
