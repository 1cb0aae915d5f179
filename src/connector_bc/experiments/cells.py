"""Cells: one (config, seed) of a study, keyed by a hash of its full config.

A cell collects its dataset (shared and cached by :class:`DatasetSpec`), trains, evaluates and
writes one small JSON result. Layout under the study folder ``OUT`` (``WORK`` defaults to ``OUT``):

    OUT/cells/<key>.json          the result (written atomically, last: a cell is done iff it exists)
    WORK/datasets/<name>.zarr     the collected store; <name>.json marks it complete; <name>.log
    WORK/runs/<key>/              the training run (resumable), cell.log

The key is a hash of the cell's config only (never of the study that asked for it), so a study
reuses every cell another study already ran, and an interrupted study resumes where it stopped.
Fields that do not change the result (threads, device, backend) are not part of the key, and a
realism profile enters it by its values (``realism_values``), not by its spelling.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
import platform
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, ClassVar

from connector_bc.numerics import NUMERICS_VERSION
from connector_bc.demos.demonstrators import DEFAULT_DEMONSTRATOR, check_demonstrator
from connector_bc.locks import file_lock
from connector_bc.policy.latency import inference_latency
from connector_bc.sim.realism import resolve_realism
from connector_bc.sim.webcam import IMAGE_FORMAT
from connector_bc.training.config import TrainConfig

LEGACY_IMAGES = 1
"""The image format of cells whose dataset spec has no ``images`` field (sim/webcam.IMAGE_FORMAT)."""
LEGACY_DEMONSTRATOR = "human-like-1"
"""The demonstrator of cells whose dataset spec has no ``demonstrator`` field. It is left out of the
key for this one, so that every cell made before the field existed keeps its key (whatever the
default becomes later)."""


def _spec_dict(spec: DatasetSpec) -> dict[str, Any]:
    """The spec as a cell's result records it. A profile other than ``ideal`` also records its
    ``realism_values`` (sim/realism.RealismProfile.values_id): the spec string alone names values
    relative to the profile's defaults of the day."""
    d = asdict(spec)
    if d["demonstrator"] == LEGACY_DEMONSTRATOR:
        del d["demonstrator"]
    if d["realism"] == "ideal":  # keys from before realism profiles stay valid
        del d["realism"]
    else:
        d["realism_values"] = resolve_realism(d["realism"]).values_id
    if d["images"] == LEGACY_IMAGES:
        del d["images"]
    return d


def _key_form(config: dict[str, Any]) -> dict[str, Any]:
    """What a key hashes: the config, with a profile keyed by its values and not by its spelling."""
    data = config.get("data", config)
    if "realism_values" not in data:
        return config
    data = {k: v for k, v in data.items() if k != "realism"}
    return {**config, "data": data} if "data" in config else data

FRESH_SEED = 1000
"""Fresh test poses of seed s are drawn from seed FRESH_SEED + s (BCCell.eval_poses)."""

CELL_FORMAT = 1
"""Bumped when a change of the protocol makes old results incomparable (it is part of every key)."""


def stable_hash(obj: Any, length: int = 16) -> str:
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:length]


def write_json_atomic(path: Path, obj: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(obj, indent=2, default=str) + "\n")
    os.replace(tmp, path)


@dataclass(frozen=True)
class Paths:
    """Where a study's cells live: results under ``out``, datasets and runs under ``work``."""

    out: Path
    work: Path | None = None

    @property
    def cells(self) -> Path:
        return Path(self.out) / "cells"

    @property
    def datasets(self) -> Path:
        return Path(self.work or self.out) / "datasets"

    @property
    def runs(self) -> Path:
        return Path(self.work or self.out) / "runs"

    def result(self, key: str) -> Path:
        return self.cells / f"{key}.json"


@dataclass(frozen=True)
class DatasetSpec:
    """What `connector-bc collect` records; one store per distinct spec, shared by all cells."""

    connector: str
    setup: str
    grid: str
    """"m_axial,m_x,m_y", e.g. 3,6,6."""
    val: int
    """N validation demos."""
    test: int
    """J test poses stored (not recorded)."""
    image_size: int
    seed: int = 0
    rotations: str = "paired"
    demonstrator: str = DEFAULT_DEMONSTRATOR
    """The scripted demonstrator that collects it (demos/demonstrators.py)."""
    realism: str = "ideal"
    """The twin's realism profile spec (sim/realism.py); left out of the key when ideal."""
    images: int = IMAGE_FORMAT
    """The image pipeline's version (sim/webcam.py); 1, the version with the grey-level bug, is
    left out of the key, so that the cells made with it keep theirs and are never reused."""

    @property
    def name(self) -> str:
        grid = self.grid.replace(",", "x")
        return f"{self.connector}-{self.setup}-{grid}-{self.image_size}px-{stable_hash(_key_form(_spec_dict(self)), 8)}"

    def collect_argv(self, out: Path) -> list[str]:
        return ["collect", "--connector", self.connector, "--setup", self.setup, "--grid", self.grid,
                "--val", str(self.val), "--test", str(self.test), "--image-size", str(self.image_size),
                "--seed", str(self.seed), "--rotations", self.rotations, "--demonstrator", self.demonstrator,
                "--realism", self.realism, "--out", str(out)]


@contextlib.contextmanager
def _log_to(path: Path) -> Iterator[None]:
    """stdout and stderr (prints, tqdm) of library code into ``path``; workers stay quiet."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as log, contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
        yield


def ensure_dataset(spec: DatasetSpec, root: Path) -> tuple[Path, float]:
    """The store of ``spec`` under ``root``, collected first if needed; (path, seconds spent).

    Collection goes to ``<name>.partial.zarr`` (resumed if a previous attempt was interrupted) and
    is renamed when complete. A file lock makes concurrent workers wait for one collector.
    """
    from connector_bc.cli import main

    root = Path(root)
    path, done = root / f"{spec.name}.zarr", root / f"{spec.name}.json"
    if done.is_file():
        return path, 0.0
    check_demonstrator(spec.demonstrator)
    tick = time.perf_counter()
    with file_lock(root / f"{spec.name}.lock"):
        if done.is_file():
            return path, time.perf_counter() - tick
        partial = root / f"{spec.name}.partial.zarr"
        argv = spec.collect_argv(partial) + (["--resume"] if partial.exists() else [])
        with _log_to(root / f"{spec.name}.log"):
            rc = main(argv)
        if rc != 0:
            raise RuntimeError(f"collect failed (exit {rc}) for {spec}; see {root / (spec.name + '.log')}")
        os.replace(partial, path)
        write_json_atomic(done, {"spec": asdict(spec), "argv": spec.collect_argv(path),
                                 "seconds": time.perf_counter() - tick})
    return path, time.perf_counter() - tick


@dataclass
class CellTrainConfig(TrainConfig):
    """TrainConfig plus the policy fields a study varies that the train command does not expose."""

    readout: str | None = None
    """small_cnn readout: spatial_softmax | flatten | gap."""
    pretrained: str | None = None

    def policy_config(self):
        config = super().policy_config()
        vision = config.vision
        if self.readout is not None:
            vision = dataclasses.replace(vision, readout=self.readout)
        if self.pretrained is not None:
            vision = dataclasses.replace(vision, pretrained=self.pretrained)
        return dataclasses.replace(config, vision=vision)


@dataclass(frozen=True)
class CellContext:
    """How a worker runs a cell (not part of the key)."""

    paths: Paths
    threads: int = 1
    device: str = "auto"


def _host(threads: int, device: str) -> dict[str, Any]:
    return {"hostname": platform.node(), "cpu_count": os.cpu_count(), "threads": threads, "device": device}


def _eval_fields(result: dict[str, Any]) -> dict[str, Any]:
    keep = ("success_rate", "successes", "trials", "mean_steps_success", "mean_steps_demonstrations",
            "time_ratio_vs_demonstrations", "failures", "poses", "max_penetration_mm")
    out = {k: result.get(k) for k in keep}
    out["episodes"] = [{k: e[k] for k in ("start_pose", "success", "steps", "failure")} for e in result["episodes"]]
    return out


@dataclass(frozen=True)
class BCCell:
    """Train one BC policy (one seed) on a dataset and evaluate it on J stored test poses."""

    kind: ClassVar[str] = "bc"
    data: DatasetSpec
    seed: int
    trials: int
    preset: str
    vision: str
    readout: str | None
    pretrained: str | None
    sensor: str
    head: str | None  # None for policy kinds without an action head (act, diffusion)
    history: int
    horizon: int
    epochs: int
    max_demos: int | None = None
    select_by: str = "val-mse"
    latency_steps: int = 200
    """Not part of the key (a measurement budget)."""
    policy: str = "bc"
    """The policy kind (train --policy): bc | act | diffusion; left out of the key when bc."""
    execution: str = "first"
    """How the chunk is executed (evaluate --execute, canonical spelling): first | n:N | ensemble:m;
    left out of the key when first, so the paper's cells keep their keys."""
    inputs: str = "wrench,image"
    """What the policy reads (train --inputs, data/inputs.py); left out of the key for the paper's."""
    oracle_noise: str = "0,0"
    """With the oracle input: its per-step σ, "mm,deg" (train --oracle-noise)."""
    numerics: int = NUMERICS_VERSION
    """The training numerics (connector_bc/numerics.py); left out of the key at 1, so today's cells keep
    their keys and a bump re-keys new ones."""
    stem_init: str = "reinit"
    """efficientnet_lite0 with pretrained weights: its first conv for k frames (train --stem-init)."""
    frozen: bool = False
    """efficientnet_lite0 with pretrained weights: frozen, on cached frame features (train --frozen)."""
    pose_head: str = "off"
    """A pose head on hindsight labels (train --pose-head, policy/pose_head.py): off | aux | input | label."""
    pose_rollouts: int = 0
    """With a pose head: after training, N rollouts of the policy alone on fresh poses of its own
    stream, whose successes label the pose head on the states BC visits, then a fine-tune of
    ``pose_rollout_epochs`` (``improve --gate none``, one round); the cell evaluates that run. 0: none."""
    pose_rollout_epochs: int = 5
    """The fine-tune's epochs: half the cpu preset's 10, for the cost (not tuned)."""
    pose_rollout_train: str = "all"
    """With pose_rollouts: all: the fine-tune moves every weight; pose-head: only the pose head's
    (``train --train-only pose-head``)."""
    pose_recovery: str = "none"
    """With pose_rollouts: spiral: a failed rollout is labelled where the spiral search then finds the
    socket (``improve --recover spiral``); none: only the successes are labels."""
    eval_poses: str = "stored"
    """stored: the dataset's J stored test poses (one set for every seed); fresh: ``trials`` poses
    drawn per seed from seed FRESH_SEED + seed (evaluate --seed), the poses of issues 16-18's fresh
    evaluations, so that their results pair with these."""

    NOT_IN_KEY: ClassVar[tuple[str, ...]] = ("latency_steps",)
    DEFAULT_OUT_OF_KEY: ClassVar[dict[str, Any]] = {"policy": "bc", "execution": "first", "inputs": "wrench,image",
                                                    "oracle_noise": "0,0", "eval_poses": "stored",
                                                    "numerics": 1, "stem_init": "reinit", "frozen": False,
                                                    "pose_head": "off", "pose_rollouts": 0,
                                                    "pose_rollout_epochs": 5, "pose_recovery": "none",
                                                    "pose_rollout_train": "all"}
    """Fields left out of the key while they hold these values (the cells made before they existed)."""

    def config(self) -> dict[str, Any]:
        body = {k: v for k, v in asdict(self).items() if k not in self.NOT_IN_KEY
                and not (k in self.DEFAULT_OUT_OF_KEY and v == self.DEFAULT_OUT_OF_KEY[k])}
        return {"kind": self.kind, "format": CELL_FORMAT, **body, "data": _spec_dict(self.data)}

    def execution_config(self):
        from connector_bc.policy.execution import ExecutionConfig

        return ExecutionConfig.parse(self.execution)

    @property
    def key(self) -> str:
        return stable_hash(_key_form(self.config()))

    @property
    def run_key(self) -> str:
        """The folder of the trained run under ``runs/``: the key of this cell executed the paper's
        way. The execution mode acts at evaluation only, so every mode of one training shares its
        training (issue 18's execution-mode table costs evaluations, not trainings)."""
        first = dataclasses.replace(self, execution="first", eval_poses="stored")
        return self.key if first == self else first.key

    SELF_LABEL_FIELDS: ClassVar[tuple[str, ...]] = ("pose_rollouts", "pose_rollout_epochs", "pose_recovery",
                                                     "pose_rollout_train")
    """The fields of the own-rollout round (:meth:`_self_label`), all acting after the base training."""

    def self_label_base(self) -> BCCell:
        """The cell without its own-rollout round: the plain row whose trained run it starts from."""
        return dataclasses.replace(self, **{f: self.DEFAULT_OUT_OF_KEY[f] for f in self.SELF_LABEL_FIELDS})

    def eval_seed(self) -> int | None:
        """The seed of the fresh test poses (None: the stored ones)."""
        return None if self.eval_poses == "stored" else FRESH_SEED + self.seed

    def label(self) -> str:
        d = self.data
        vision = self.vision + (f"/{self.readout}" if self.readout else "")
        m = f" m={self.max_demos}" if self.max_demos else ""
        kind = "" if self.policy == "bc" else f"{self.policy} "
        execute = "" if self.execution == "first" else f" --execute {self.execution}"
        if self.inputs != "wrench,image":
            execute += f" --inputs {self.inputs}" + (f" noise {self.oracle_noise}" if "oracle" in self.inputs else "")
        if self.pose_head != "off":
            execute += f" --pose-head {self.pose_head}"
        if self.pose_rollouts:
            execute += f" + {self.pose_rollouts} own rollouts" + (f", {self.pose_recovery}-found socket"
                                                                 if self.pose_recovery != "none" else "") + (
                " (pose head alone)" if self.pose_rollout_train != "all" else "")
        if self.data.demonstrator != "human-like-2":
            execute += f" demos {self.data.demonstrator}"
        if self.eval_poses != "stored":
            execute += f" {self.trials} fresh poses"
        if self.pretrained or self.frozen:
            vision += f" {self.pretrained or 'random init'}" + (" frozen" if self.frozen else f" stem {self.stem_init}")
        return (f"{kind}{vision} {self.sensor} {self.head if self.policy == 'bc' else ''} k={self.history} "
                f"h={self.horizon}{m}{execute} {d.connector}/{d.setup} {d.grid} {d.image_size}px "
                f"seed={self.seed}").replace("  ", " ")

    def group(self) -> dict[str, Any]:
        """The config without the seed: the cells that form one row of a table."""
        return {k: v for k, v in self.config().items() if k != "seed"}

    def train_config(self, data: Path, out: Path, ctx: CellContext) -> CellTrainConfig:
        return CellTrainConfig(
            data=data, out=out, preset=self.preset, vision=self.vision, sensor=self.sensor,
            head=self.head if self.policy == "bc" else None, policy=self.policy, history=self.history, horizon=self.horizon, epochs=self.epochs, max_demos=self.max_demos,
            select_by=self.select_by, seed=self.seed, trials=0, progress=False, threads=ctx.threads,
            resume=True, device=ctx.device, readout=self.readout, pretrained=self.pretrained,
            stem_init=self.stem_init if self.pretrained else None, frozen=self.frozen,
            image_size=self.data.image_size, inputs=None if self.inputs == "wrench,image" else self.inputs,
            oracle_noise=tuple(float(v) for v in self.oracle_noise.split(",")) if "oracle" in self.inputs else None,
            pose_head=None if self.pose_head == "off" else self.pose_head)  # fmt: skip

    def run(self, ctx: CellContext) -> dict[str, Any]:
        import torch

        from connector_bc.evaluation.runs import evaluate_run
        from connector_bc.evaluation.selection import validation_success
        from connector_bc.policy.execution import with_execution
        from connector_bc.policy.model import count_parameters
        from connector_bc.policy.runtime import load_policy
        from connector_bc.training.trainer import pick_device, train_run

        torch.set_num_threads(ctx.threads)
        run_dir = ctx.paths.runs / self.run_key
        run_dir.mkdir(parents=True, exist_ok=True)
        start = time.perf_counter()
        with _log_to(run_dir / "cell.log"):
            store, collect_s = ensure_dataset(self.data, ctx.paths.datasets)
            tick = time.perf_counter()
            # cells that share the run (other execution modes; another study process on the same
            # folder) wait here for one trainer, then find the run finished
            rollouts = None
            if self.pose_rollouts:  # the base run is the plain row's, shared with it
                base_dir = ctx.paths.runs / self.self_label_base().run_key
                base_dir.mkdir(parents=True, exist_ok=True)
                with file_lock(base_dir / "train.lock"):
                    train_run(self.train_config(store, base_dir, ctx), self.seed, base_dir, sim_success=validation_success)
                with file_lock(run_dir / "train.lock"):
                    run_dir, rollouts = self._self_label(base_dir, run_dir, ctx)
                summary = json.loads((run_dir / "summary.json").read_text())
            else:
                with file_lock(run_dir / "train.lock"):
                    summary = train_run(self.train_config(store, run_dir, ctx), self.seed, run_dir,
                                        sim_success=validation_success)
            train_s = time.perf_counter() - tick
            tick = time.perf_counter()
            execution = self.execution_config()
            evaluation = evaluate_run(run_dir, self.trials, seed=self.eval_seed(), progress=False, execution=execution)
            eval_s = time.perf_counter() - tick
            device = pick_device(ctx.device)
            policy = load_policy(run_dir, device)
            tick = time.perf_counter()
            # the controller as the rollout runs it: with n:N most steps only pop the queue
            latency = inference_latency(with_execution(policy, execution), self.latency_steps,
                                        image_size=policy.config.image_size)
            latency_s = time.perf_counter() - tick
        epochs = summary["epochs"]
        result = {
            "train": {k: summary.get(k) for k in ("best_epoch", "val_mse", "min_val_mse", "select_by")}
            | {"epochs": epochs},
            "eval": _eval_fields(evaluation),
            "n_params": count_parameters(policy.network),
            "latency_ms": latency | {"device": str(device)},
            "timing": {
                "collect_s": collect_s, "train_s": train_s, "eval_s": eval_s, "latency_s": latency_s,
                "total_s": time.perf_counter() - start,
                "seconds_per_epoch": sum(e["seconds"] for e in epochs) / max(len(epochs), 1),
                "samples_per_s": sum(e["samples_per_s"] for e in epochs) / max(len(epochs), 1),
                "train_device": summary.get("device"),
            },
        }
        if rollouts is not None:
            result["pose_rollouts"] = {"rollouts": len(rollouts), "successes": sum(r["success"] for r in rollouts),
                                       "stored": sum(r["stored"] for r in rollouts),
                                       "socket_found": sum(r.get("socket_found", False) for r in rollouts),
                                       "val_pose_rmse": summary.get("val_pose_rmse")}
        return result

    def _self_label(self, base_dir: Path, out: Path, ctx: CellContext) -> tuple[Path, list[dict[str, Any]]]:
        """``improve --gate none``, one round of ``pose_rollouts`` rollouts (improve/loop.py)."""
        from connector_bc.improve.loop import ImproveConfig, self_labelled_run

        cfg = ImproveConfig(policy=base_dir, out=out, rounds=1, episodes=self.pose_rollouts, gate="none",
                            recover=self.pose_recovery, train_only=self.pose_rollout_train,
                            epochs=self.pose_rollout_epochs, seed=self.seed, resume=True, threads=ctx.threads,
                            progress=False)
        return self_labelled_run(cfg, base_dir, out)


class _EvaluationCell:
    """What the cells that train nothing share: the key is a hash of every field and the dataset
    spec, and the seeds of one config form its group."""

    def config(self) -> dict[str, Any]:
        return {"kind": self.kind, "format": CELL_FORMAT, **asdict(self), "data": _spec_dict(self.data)}

    @property
    def key(self) -> str:
        return stable_hash(_key_form(self.config()))

    def group(self) -> dict[str, Any]:
        return {k: v for k, v in self.config().items() if k != "seed"}


@dataclass(frozen=True)
class BaselineCell(_EvaluationCell):
    """A rule-based search (no training) on the same J stored test poses as the BC cells."""

    kind: ClassVar[str] = "baseline"
    data: DatasetSpec
    policy: str
    """A controller_factory name: stride-tuned | stride | spiral."""
    trials: int
    tuned_sha: str | None = None
    """sha256 of the tuned config file, so a re-tuning makes a new cell."""
    seed: int = 0

    def label(self) -> str:
        return f"{self.policy} {self.data.connector}/{self.data.setup} J={self.trials}"

    def run(self, ctx: CellContext) -> dict[str, Any]:
        from connector_bc.connectors import load_connector
        from connector_bc.data.store import DemoStore
        from connector_bc.evaluation.controllers import controller_factory
        from connector_bc.evaluation.runner import evaluate_controller

        run_dir = ctx.paths.runs / self.key
        start = time.perf_counter()
        with _log_to(run_dir / "cell.log"):
            path, collect_s = ensure_dataset(self.data, ctx.paths.datasets)
            store = DemoStore.open(path, mode="r")
            poses = store.start_poses()["test"][: self.trials]
            spec = load_connector(self.data.connector)
            tick = time.perf_counter()
            result = evaluate_controller(controller_factory(self.policy, self.data.setup, realism=self.data.realism), spec, self.data.setup,
                                         poses, image_size=self.data.image_size, seed=0, progress=False,
                                         label=self.policy, realism=self.data.realism)
        result["poses"] = "dataset test poses"
        return {"eval": _eval_fields(result),
                "timing": {"collect_s": collect_s, "eval_s": time.perf_counter() - tick,
                           "total_s": time.perf_counter() - start}}


@dataclass(frozen=True)
class DemonstratorCell(_EvaluationCell):
    """A scripted demonstrator (demos/demonstrators.py) as a controller, on a BC cell's fresh test
    poses: the teacher's own success beside its student's (issue 36's budget)."""

    kind: ClassVar[str] = "demonstrator"
    data: DatasetSpec
    trials: int
    seed: int = 0
    """The fresh poses of BC seed ``seed`` (FRESH_SEED + seed), and the demonstrator's own seed."""

    def label(self) -> str:
        return f"demonstrator {self.data.demonstrator} {self.data.connector}/{self.data.setup} {self.trials} fresh poses seed={self.seed}"

    def run(self, ctx: CellContext) -> dict[str, Any]:
        from types import SimpleNamespace

        from connector_bc.connectors import load_connector
        from connector_bc.demos.demonstrators import make_demonstrator
        from connector_bc.evaluation.runner import evaluate_controller, random_start_poses

        spec, profile = load_connector(self.data.connector), resolve_realism(self.data.realism)
        # what a demonstrator reads of its env: the connector and the profile (its operator factor)
        env = SimpleNamespace(unwrapped=SimpleNamespace(spec_connector=spec, realism=profile))
        seed = FRESH_SEED + self.seed
        start = time.perf_counter()
        result = evaluate_controller(lambda _: make_demonstrator(self.data.demonstrator, env, seed=self.seed), spec,
                                     self.data.setup, random_start_poses(spec, self.trials, seed),
                                     image_size=self.data.image_size, seed=seed, progress=False,
                                     label=self.data.demonstrator, realism=self.data.realism)
        result["poses"] = f"{self.trials} fresh poses (seed {seed})"
        return {"eval": _eval_fields(result), "timing": {"eval_s": time.perf_counter() - start,
                                                          "total_s": time.perf_counter() - start}}


Cell = BCCell | BaselineCell | DemonstratorCell
CELL_KINDS: dict[str, type] = {"bc": BCCell, "baseline": BaselineCell, "demonstrator": DemonstratorCell}


def cell_from_config(config: dict[str, Any]) -> Cell:
    """Rebuild a cell from the ``config`` of its result JSON."""
    body = {k: v for k, v in config.items() if k not in ("kind", "format")}
    data = {k: v for k, v in body["data"].items() if k != "realism_values"}
    body["data"] = DatasetSpec(**{"demonstrator": LEGACY_DEMONSTRATOR, "images": LEGACY_IMAGES, **data})
    try:
        cls = CELL_KINDS[config["kind"]]
    except KeyError:
        raise ValueError(f"unknown cell kind {config.get('kind')!r}; known: {', '.join(CELL_KINDS)}") from None
    return cls(**body)


def load_result(paths: Paths, key: str) -> dict[str, Any] | None:
    path = paths.result(key)
    if not path.is_file():
        return None
    return json.loads(path.read_text())


def load_results(out: Path) -> dict[str, dict[str, Any]]:
    """Every finished cell under ``out/cells``, by key."""
    return {p.stem: json.loads(p.read_text()) for p in sorted((Path(out) / "cells").glob("*.json"))}


def run_cell(cell: Cell, ctx: CellContext) -> dict[str, Any]:
    """Run one cell in this process and write ``OUT/cells/<key>.json``; returns the result."""
    if (done := load_result(ctx.paths, cell.key)) is not None:
        return done
    started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    body = cell.run(ctx)
    result = {"key": cell.key, "kind": cell.kind, "config": cell.config(), "seed": cell.seed, **body,
              "numerics": NUMERICS_VERSION, "host": _host(ctx.threads, ctx.device), "started": started,
              "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    write_json_atomic(ctx.paths.result(cell.key), result)
    return result


def cell_images(result: dict[str, Any]) -> int:
    """The image format version a finished cell's dataset was rendered with."""
    return result["config"]["data"].get("images", LEGACY_IMAGES)


def cell_demonstrator(result: dict[str, Any]) -> str:
    """The demonstrator version a finished cell's dataset was collected with."""
    return result["config"]["data"].get("demonstrator", LEGACY_DEMONSTRATOR)


__all__ = ["FRESH_SEED", "DemonstratorCell", "LEGACY_DEMONSTRATOR", "LEGACY_IMAGES", "cell_images", "BCCell", "BaselineCell", "cell_demonstrator", "Cell", "CellContext", "CellTrainConfig", "DatasetSpec", "Paths",
           "cell_from_config", "ensure_dataset", "load_result", "load_results", "run_cell", "stable_hash"]
