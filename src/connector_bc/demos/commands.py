"""``connector-bc collect``: record demonstrations into a zarr store."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import tyro

ENV_ID = "connector_bc/ConnectorInsertion-v0"


@dataclass
class CollectArgs:
    """Record demonstrations from planned start poses into a zarr store (docs/ARCHITECTURE.md).

    Writes the training demos (one per grid pose), N validation demos from random poses and the J
    test poses (not recorded; the evaluation uses them). Only successful attempts become demos;
    failed attempts are retried and recorded in meta/failed_attempts.
    """

    connector: str
    """Connector name (see `connector-bc connectors`) or path to a spec TOML."""
    out: Path
    """The store directory to create (or, with --resume, to continue)."""
    grid: str | None = None
    """Training grid "m_axial,m_x,m_y" (3,6,6 = 108; 3,10,10 = 300) or a name: paper-108, paper-300."""
    demos: int | None = None
    """Instead of --grid: this many uniform random training poses."""
    setup: Literal["car_door", "positioning"] | None = None
    """The hardware setup to simulate; default: the env's default for the connector."""
    teleop: Literal["expert", "spacemouse", "keyboard"] = "expert"
    """Who drives: the scripted human-like expert, a SpaceMouse or the keyboard (both need a display)."""
    demonstrator: str | None = None
    """--teleop expert: which scripted demonstrator (demos/demonstrators.py): human-like-1 or
    human-like-2. Default: human-like-1 under ideal, human-like-2 when the profile's operator factor is
    on (human-like-1 reads the wrench, which a SpaceMouse user never feels)."""
    realism: str = "hardware"
    """Realism profile of the twin (sim/realism.py): hardware (the cell's sensing and a person's
    demos) | ideal (exact physics), with --realism.FACTOR on|off for one factor. Recorded in the
    store; `evaluate` uses it by default."""
    image_size: int | None = None
    """Camera image side, px; default: the --preset's input size, else 96 (the cpu preset)."""
    preset: str | None = None
    """Take the image size from this policy preset (cpu 96 px, paper 224 px, tiny 32 px), so that
    `train --preset` accepts the store."""
    rotations: Literal["paired", "independent", "per-cell"] = "paired"
    """Yaws of the grid: the paper's shuffled pairing, uniform random per demo, or R per cell."""
    rotations_per_cell: int = 2
    """R for --rotations per-cell."""
    val: int = 10
    """N validation demos (uniform random poses)."""
    test: int = 30
    """J test poses (uniform random, disjoint from train/val), saved, not recorded."""
    seed: int = 0
    """Seed of the planner, the env and the expert."""
    resume: bool = False
    """Continue an interrupted store: skip poses that already have an episode."""
    max_attempts: int = 3
    """Attempts per start pose (retries use a new expert seed) before the pose is given up."""

    def check(self) -> CollectArgs:
        """Refuse bad values before anything is created (an empty store left behind is lost work).
        Called after parsing: tyro would box a ``__post_init__`` error in many lines."""
        from connector_bc.demos.demonstrators import check_demonstrator, default_demonstrator
        from connector_bc.sim.realism import resolve_realism

        profile = resolve_realism(self.realism)
        self.realism = profile.spec
        self.demonstrator = check_demonstrator(self.demonstrator or default_demonstrator(profile))
        from connector_bc.demos.demonstrators import READS_WRENCH

        if self.demonstrator in READS_WRENCH and profile.operator.enabled:
            raise ValueError(f"--demonstrator {self.demonstrator}: reads the F/T wrench, which a SpaceMouse user "
                             f"never feels; --realism {profile.spec} has the operator factor on: use human-like-2")
        at_least = {"max_attempts": 1, "demos": 1, "val": 0, "test": 0, "rotations_per_cell": 1, "image_size": 16}
        for name, low in at_least.items():
            value = getattr(self, name)
            if value is not None and value < low:
                raise ValueError(f"--{name.replace('_', '-')} {value}: must be >= {low}")
        return self


def _planner_config(args: CollectArgs):
    from connector_bc.demos.planner import PlannerConfig, parse_grid

    return PlannerConfig(
        grid=parse_grid(args.grid) if args.grid is not None else None,
        demos=args.demos,
        rotations=args.rotations,
        rotations_per_cell=args.rotations_per_cell,
        n_val=args.val,
        n_test=args.test,
        seed=args.seed,
    )


def make_env(connector: str, setup: str | None, image_size: int, seed: int, realism: str = "ideal") -> Any:
    import gymnasium as gym

    import connector_bc.sim  # noqa: F401 - registers the env

    kwargs: dict[str, Any] = {"connector": connector, "image_size": image_size, "seed": seed, "realism": realism}
    if setup is not None:
        kwargs["setup"] = setup
    return gym.make(ENV_ID, **kwargs)


def make_expert(env: Any, seed: int, demonstrator: str | None = None):
    from connector_bc.demos.demonstrators import make_demonstrator

    from connector_bc.demos.demonstrators import default_demonstrator

    return make_demonstrator(demonstrator or default_demonstrator(env.unwrapped.realism), env, seed)


def _open_store(args: CollectArgs, planner_cfg, spec: Any, setup: str):
    from connector_bc.connectors import spec_attrs
    from connector_bc.data.store import DemoStore
    from connector_bc.numerics import NUMERICS_VERSION
    from connector_bc.sim.realism import realism_attrs, realism_from_attrs, resolve_realism
    from connector_bc.demos.planner import PlannerConfig, plan_start_poses

    if args.out.exists():
        if not args.resume:
            raise SystemExit(f"{args.out} exists; pass --resume to continue it, or choose another --out")
        store = DemoStore.open(args.out, mode="a")
        saved = store.planner_config()
        attrs = store.attrs
        mismatch = [
            f"{name}: store has {attrs.get(name)!r}, asked for {value!r}"
            for name, value in (("connector", spec.name), ("image_size", [args.image_size] * 2), ("setup", setup))
            if attrs.get(name) != value
        ]
        # By values: a profile spelled the same may hold other values after a recalibration.
        stored, asked = realism_from_attrs(attrs), resolve_realism(args.realism)
        if stored.values_id != asked.values_id:
            mismatch.append(f"realism: store has {stored.values_id} ({attrs.get('realism', 'ideal')!r}), "
                            f"asked for {asked.values_id} ({args.realism!r})")
        if planner_cfg is not None and saved is not None and PlannerConfig.from_dict(saved) != planner_cfg:
            mismatch.append(f"planner: store has {saved}, asked for {planner_cfg.to_dict()}")
        if mismatch:
            raise SystemExit("--resume with different settings:\n  " + "\n  ".join(mismatch))
        return store
    if planner_cfg is None:
        raise SystemExit("give --grid (e.g. 3,6,6) or --demos M")
    store = DemoStore.create(
        args.out,
        image_size=(args.image_size, args.image_size),
        attrs={"connector": spec.name, "setup": setup, "control_hz": 20, "teleop": args.teleop, "seed": args.seed,
               "demonstrator": args.demonstrator if args.teleop == "expert" else args.teleop,
               "numerics": NUMERICS_VERSION, **spec_attrs(spec), **realism_attrs(resolve_realism(args.realism))},
    )
    poses = plan_start_poses(spec, planner_cfg)
    store.set_start_poses(poses.as_dict(), planner_cfg.to_dict())
    return store


def _resolve_image_size(args: CollectArgs) -> int:
    if args.preset is None:
        return args.image_size or 96
    from connector_bc.policy.presets import get_preset

    size = get_preset(args.preset).image_size
    if args.image_size is not None and args.image_size != size:
        raise ValueError(f"--image-size {args.image_size} contradicts --preset {args.preset} ({size} px); give one")
    return size


def collect(argv: list[str], prog: str) -> int:
    args = tyro.cli(CollectArgs, args=argv, prog=prog).check()
    try:
        args.image_size = _resolve_image_size(args)
    except ValueError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    from tqdm import tqdm

    from connector_bc.connectors import load_connector
    from connector_bc.data.info import step_statistics
    from connector_bc.demos.collection import CollectJob, GracefulStop, collect_demos, pending_poses
    from connector_bc.demos.recorder import RecorderConfig
    from connector_bc.demos.teleop import TeleopUnavailable

    if (args.grid is None) == (args.demos is None) and not (args.resume and args.out.exists()):
        print(f"{prog}: give exactly one of --grid (e.g. 3,6,6) or --demos M", file=sys.stderr)
        return 2
    try:
        planner_cfg = _planner_config(args) if (args.grid or args.demos) else None
    except ValueError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2

    teleop = None
    try:  # fail fast, before the env and the store exist
        teleop = _make_teleop(args.teleop)
    except TeleopUnavailable as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2

    spec = load_connector(args.connector)
    env = make_env(args.connector, args.setup, args.image_size, args.seed, args.realism)
    setup = args.setup or str(getattr(env.unwrapped, "setup", None) or "car_door")
    try:
        store = _open_store(args, planner_cfg, spec, setup)
    except SystemExit as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2

    viewer = None
    on_step = None
    if teleop is not None:
        from connector_bc.demos.teleop import open_viewer

        try:
            viewer = open_viewer(env.unwrapped.model, env.unwrapped.data, key_callback=getattr(teleop, "key_callback", None))
        except TeleopUnavailable as exc:
            print(f"{prog}: {exc}", file=sys.stderr)
            return 2
        on_step = lambda obs, info: viewer.sync()  # noqa: E731
        make_controller = lambda seed: teleop  # noqa: E731
    else:
        make_controller = lambda seed: make_expert(env, seed, args.demonstrator)  # noqa: E731

    job = CollectJob(
        connector=spec.name, setup=setup, source=args.teleop, max_attempts=args.max_attempts, seed=args.seed,
        recorder=RecorderConfig(realtime=teleop is not None),
    )  # fmt: skip
    work, done, _ = pending_poses(store, job.max_attempts)
    n_total = done + len(work)
    counts = {"ok": 0, "failed": 0}
    with tqdm(total=n_total, initial=done, desc="demos", unit="demo", dynamic_ncols=True) as bar:

        def on_attempt(episode, recorded: bool) -> None:
            counts["ok" if recorded else "failed"] += 1
            if recorded:
                bar.update(1)
            bar.set_postfix(success=counts["ok"], failed=counts["failed"], steps=episode.steps)

        with GracefulStop() as stop:
            result = collect_demos(store, env, make_controller, job, should_stop=stop, on_step=on_step, on_attempt=on_attempt)
    if viewer is not None:
        viewer.close()
    env.close()

    table = store.episodes_table()
    lengths = store.episode_lengths
    print(f"store {args.out}: {store.n_episodes} episodes ({store.n_steps} steps)")
    for split in ("train", "val"):
        stats = step_statistics(lengths[table["split"] == split])
        if stats:
            print(f"  {split:<5} {int((table['split'] == split).sum()):4d} demos, steps " + ", ".join(f"{k} {v:.1f}" for k, v in stats.items()))
    attempts = result.recorded + result.failed
    print(f"this run: {result.recorded} recorded, {result.failed} failed attempts ({attempts} attempts), "
          f"{len(store.failed_table()['attempt'])} failed attempts in the store")  # fmt: skip
    if result.given_up:
        print(f"given up after {job.max_attempts} attempts: {result.given_up}")
    if result.stopped:
        print(f"stopped by signal; completed episodes are kept. Continue with: {prog} ... --resume")
        return 130
    return 0


def _make_teleop(teleop: str):
    """None for the expert; a teleop controller (after the display check) otherwise."""
    from connector_bc.demos.teleop import KeyboardController, SpaceMouseController, require_display

    if teleop == "expert":
        return None
    require_display()
    return SpaceMouseController() if teleop == "spacemouse" else KeyboardController()
