"""``connector-bc improve``: rounds of gated rollouts, recorded corrections and re-training (HG-DAgger).

One round r = 1..R, starting from the policy of round r-1 (round 0 is ``--policy``):

1. roll the policy out ``--episodes`` times from fresh start poses, uniform in the tolerance region
   (``default_rng([seed, r, 16])``; never the stored test poses), with the twin's operator gate
   (``improve/gate.py``: the human-like demonstrator watches and takes over by its rule);
2. record every rollout in which the operator took over into the store (``source =
   intervention``, a per-step ``actor`` column); one that still failed is counted in
   ``meta/failed_attempts``, never trained on; a rollout the policy finished alone adds no labels
   and is only logged;
3. fine-tune the policy of round r-1 (``--update finetune``: its weights and normalisation) or
   retrain from scratch (``--update retrain``) on demos plus interventions, learning from the
   operator's steps only (``--learn-from operator``, HG-DAgger) or from all steps, the
   corrections weighted (``--learn-from all --operator-weight W``);
4. evaluate on the run's stored test poses (``--trials``).

``--gate none`` (self-labelling, issue 37): no operator. The policy drives alone, and each rollout
it finishes is stored (``source = policy``) for the hindsight pose labels of its frames: a successful
insertion's last TCP pose is the socket's, as for a demo (data/hindsight.py), so a pose head
(``train --pose-head``) learns to see on the states BC itself visits, not only on the demonstrator's.
Those episodes are never action labels (data/dataset.py); a failed rollout has no label and is only
counted, unless ``--recover spiral``: then the spiral search tries again from the same start on
the same placement (a real cell's socket stays where it is), and if it inserts, its last TCP pose
is stored as the failed rollout's ``data/socket_pose``, whose frames that labels. The failures are
where the estimate misled the policy, so they are the frames the head most needs. It needs a base
run with a pose head, and it takes no ``--baseline``.

``--fresh-trials N``: after the last round, round 0 and the last round are also evaluated on N
fresh poses of the tolerance region (``evaluation.runner.random_start_poses`` with
:func:`fresh_eval_seed`), drawn from their own stream: never a test pose, never a rollout pose.
The seed depends on ``--seed`` and the base run's training seed only, so an improve chain and its
``--baseline more-demos`` chain are judged on the same poses.

The table (``OUT/improve.md``, ``OUT/improve.json``) and the figure (``OUT/improve.png``) give
success against round with the operator's effort: the steps it drove in that round's rollouts.

``--baseline more-demos``: the equal-effort comparison. Each round records plain demonstrations
by the same demonstrator (no policy) from fresh poses until their steps reach that round's
operator steps of the improve run given by ``--match DIR`` (or ``--demo-steps N``), then trains
and evaluates as above. Its round 0 is the same policy on the same poses as the matched chain's,
so it takes that chain's round-0 evaluations (recorded as ``copied_from``) when they exist.

Layout: ``OUT/data.zarr`` (a copy of the run's dataset plus the new episodes; ``--data`` elsewhere),
``OUT/round<r>/`` (a training run, ``rollouts.jsonl`` with one line per rollout, ``evaluation.json``),
``OUT/improve_config.json``. Ctrl-C keeps every committed episode and the training state;
``--resume`` goes on where it stopped: a rollout is logged before its episode is committed, and a
logged rollout whose episode is missing from the store runs again (every rollout is a function of
its seed).
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from connector_bc.improve.gate import TwinGateConfig
from connector_bc.interrupted import Interrupted

STATE_FILE = "improve_config.json"
ROLLOUTS_FILE = "rollouts.jsonl"
EVAL_FILE = "evaluation.json"


class ImproveInterrupted(Interrupted):
    """Ctrl-C during ``improve``; everything committed is kept, ``--resume`` continues."""


@dataclass
class ImproveConfig:
    """Improve a trained policy with the operator's corrections (HG-DAgger) in the twin."""

    policy: Path
    """A trained run (`connector-bc train --out`), or a `train --seeds` folder: one chain per seed."""
    out: Path
    """The improve folder (with several seeds: OUT/seed<S>/ each)."""
    data: Path | None = None
    """The store of demos + interventions; default OUT/data.zarr, a copy of the run's dataset (the
    run's own store is never written)."""
    rounds: int = 3
    episodes: int = 20
    """Gated rollouts per round."""
    update: Literal["finetune", "retrain"] = "finetune"
    """finetune: start each round from the previous round's weights; retrain: from scratch."""
    learn_from: Literal["operator", "all"] = "operator"
    """operator: learn only from the operator's steps (HG-DAgger); all: every step, weighted."""
    operator_weight: float | None = None
    """With --learn-from all: the weight of the operator's corrections (None: balanced against all
    other samples; 1: none)."""
    epochs: int | None = None
    """Epochs per round; default: the base run's."""
    trials: int = 30
    """Test trials per round on the run's stored test poses."""
    fresh_trials: int = 0
    """After the last round, evaluate round 0 and the last round on this many fresh poses too (the
    module docstring); 0: none. It may be added to a finished chain with --resume."""
    seed: int = 0
    """Seed of the fresh rollout poses and of the operator."""
    demonstrator: str = "human-like-2"
    """The twin's operator (demos/demonstrators.py); it must not read the wrench."""
    gate: Literal["operator", "none"] = "operator"
    """operator: the twin's operator watches and takes over (HG-DAgger); none: the policy drives alone
    and its successful rollouts teach its pose head only (the module docstring)."""
    train_only: Literal["all", "pose-head"] = "all"
    """With --update finetune: all weights, or only the pose head's (train --train-only): the action
    head then reads the base run's features and only a better estimate."""
    recover: Literal["none", "spiral"] = "none"
    """--gate none: after a failed rollout the spiral search inserts on the same placement, and its
    last TCP pose labels the failed rollout's frames (the module docstring); none: no label."""
    realism: str | None = None
    """Realism profile of the rollouts and evaluations (sim/realism.py); default: the run's."""
    other_realism: bool = False
    """Allow --realism to differ from the profile the run's data was collected under."""
    baseline: Literal["none", "more-demos"] = "none"
    """more-demos: plain demos of equal operator effort instead of gated rollouts (module docstring)."""
    match: Path | None = None
    """--baseline more-demos: the improve folder whose per-round operator steps to match."""
    demo_steps: int | None = None
    """--baseline more-demos without --match: demo steps per round."""
    resume: bool = False
    threads: int = 1
    """torch CPU threads for the rollouts, evaluations and training."""
    progress: bool = True

    def check(self) -> ImproveConfig:
        for name, low in (("rounds", 1), ("episodes", 1), ("trials", 1), ("threads", 1), ("epochs", 1),
                          ("demo_steps", 1), ("fresh_trials", 0)):
            value = getattr(self, name)
            if value is not None and value < low:
                raise ValueError(f"--{name.replace('_', '-')} {value}: must be >= {low}")
        if self.operator_weight is not None and not self.operator_weight > 0:
            raise ValueError(f"--operator-weight {self.operator_weight}: must be > 0")
        if self.train_only != "all" and self.update != "finetune":
            raise ValueError(f"--train-only {self.train_only}: only with --update finetune")
        if self.recover != "none" and self.gate != "none":
            raise ValueError(f"--recover {self.recover}: only with --gate none")
        if self.gate == "none" and self.baseline != "none":
            raise ValueError(f"--gate none: takes no --baseline (got {self.baseline}); the policy's own rollouts "
                             "have no operator effort to match")
        if self.baseline == "more-demos" and (self.match is None) == (self.demo_steps is None):
            raise ValueError("--baseline more-demos: give exactly one of --match IMPROVE_DIR or --demo-steps N")
        from connector_bc.demos.demonstrators import READS_WRENCH, check_demonstrator

        check_demonstrator(self.demonstrator)
        if self.demonstrator in READS_WRENCH:
            raise ValueError(f"--demonstrator {self.demonstrator!r} reads the F/T wrench; the operator of the gate "
                             "may use only a force near the limit: use human-like-2")
        return self


def rollout_seed(seed: int, round_: int, index: int) -> int:
    state = np.random.SeedSequence([seed, round_, index, 16]).generate_state(1)
    return int(state[0] & 0x7FFFFFFF)


def fresh_eval_seed(seed: int, base_seed: int) -> int:
    """Seed of the final evaluation's fresh poses: ``--seed`` and the base run's training seed."""
    state = np.random.SeedSequence([seed, base_seed, 17]).generate_state(1)
    return int(state[0] & 0x7FFFFFFF)


def fresh_poses(spec: Any, seed: int, round_: int, n: int, test: np.ndarray) -> np.ndarray:
    """``n`` uniform poses of the tolerance region for one round; never a stored test pose."""
    rng = np.random.default_rng([seed, round_, 16])
    poses = []
    while len(poses) < n:
        pose = spec.tolerance.sample(rng)
        if not any(np.allclose(pose, t) for t in test):
            poses.append(pose)
    return np.array(poses)


def _train_args(run: Path) -> dict[str, str]:
    path = Path(run) / "train_config.json"
    return json.loads(path.read_text())["train"] if path.is_file() else {}


def _opt_int(value: str | None) -> int | None:
    return None if value in (None, "None") else int(value)


def copy_store(source: Path, dest: Path) -> None:
    """Copy a store atomically (a Ctrl-C mid-copy leaves no half store at ``dest``)."""
    tmp = dest.with_name(dest.name + ".copying")
    if tmp.exists():
        shutil.rmtree(tmp)
    shutil.copytree(source, tmp)
    os.replace(tmp, dest)


def _read_lines(path: Path) -> list[dict[str, Any]]:
    if not path.is_file():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:  # a line cut by a kill: the rollout runs again
            break
    return out


def _stored_poses(store) -> set[tuple[float, ...]]:
    """Start poses of every committed new episode (interventions, baseline demos, their failures)."""
    table, failed = store.episodes_table(), store.failed_table()
    poses = {tuple(np.round(p, 12)) for p, i in zip(table["start_pose"], table["pose_index"], strict=True) if i < 0}
    poses |= {tuple(np.round(p, 12)) for p, i in zip(failed["start_pose"], failed["pose_index"], strict=True) if i < 0}
    return poses


def _record(store, buffer, result, *, spec, setup: str, source: str, pose: np.ndarray, seed: int) -> None:
    """A success into the training data; a failure into meta/failed_attempts (counted, never trained on)."""
    from connector_bc.data.store import EpisodeMeta, FailedAttempt
    from connector_bc.robot.record import _failure_label

    start = tuple(float(v) for v in pose)
    if result.success:
        store.add_episode(buffer.data(), EpisodeMeta(connector=spec.name, setup=setup, source=source, split="train",
                                                     pose_index=-1, start_pose=start, success=True, seed=seed))
    else:
        store.add_failed_attempt(FailedAttempt(split="train", pose_index=-1, start_pose=start,
                                               failure=_failure_label(result), steps=len(buffer), seed=seed,
                                               source=source, attempt=0))


def _check_pose_head(run: Path) -> None:
    """``--gate none`` teaches a pose head: the base run must have one."""
    path = run / "train_config.json"
    mode = json.loads(path.read_text())["policy"].get("pose_head", "off") if path.is_file() else "off"
    if mode == "off":
        raise ValueError(f"{path}: pose_head = off; --gate none stores the policy's rollouts for a pose head's "
                         "labels only: train the base run with --pose-head input (or aux, label)")


def _find_socket(env, pose: np.ndarray, seed: int) -> np.ndarray | None:
    """The spiral search from ``pose`` on the same placement (the same reset seed): its last TCP pose
    if it inserts (the socket's), else None."""
    from connector_bc.demos.demonstrators import make_demonstrator
    from connector_bc.rollout import run_episode
    from connector_bc.sim.robot import SimRobot

    result = run_episode(SimRobot(env, seed=seed), make_demonstrator("spiral", env, seed=seed), pose,
                         max_steps=env.max_steps)
    return np.asarray(result.info["tcp_pose"], np.float32).reshape(-1)[:4] if result.success else None


def _record_found(store, buffer, socket: np.ndarray, *, spec, setup: str, pose: np.ndarray, seed: int) -> None:
    """A failed rollout whose socket the spiral found: stored for its pose labels (success False)."""
    from connector_bc.data.store import EpisodeMeta

    data = buffer.data()
    data["socket_pose"] = np.repeat(socket[None], len(buffer), axis=0)
    store.add_episode(data, EpisodeMeta(connector=spec.name, setup=setup, source="policy", split="train",
                                        pose_index=-1, start_pose=tuple(float(v) for v in pose), success=False,
                                        seed=seed))


class _Chain:
    """One improve chain: a base run, its store copy, its rounds."""

    def __init__(self, cfg: ImproveConfig, base_run: Path, out: Path) -> None:
        from connector_bc.connectors import spec_from_attrs
        from connector_bc.evaluation.runs import run_dataset
        from connector_bc.sim.realism import check_same_realism, realism_from_attrs, resolve_realism

        self.cfg, self.base_run, self.out = cfg, Path(base_run), Path(out)
        base_store, record = run_dataset(base_run)
        self.attrs = record["attrs"]
        trained = realism_from_attrs(base_store.attrs)
        self.realism = trained if cfg.realism is None else resolve_realism(cfg.realism)
        check_same_realism(self.realism, trained, str(base_run), cfg.other_realism)
        self.spec = spec_from_attrs(base_store.attrs, str(base_store.path))
        self.setup = base_store.attrs.get("setup", "car_door")
        self.train_args = _train_args(base_run)
        if cfg.gate == "none":
            _check_pose_head(Path(base_run))
        self.data = Path(cfg.data) if cfg.data is not None else self.out / "data.zarr"
        if self.data.resolve() == Path(base_store.path).resolve():
            raise ValueError(f"--data {self.data}: is the run's own dataset; improve writes a copy (leave --data out)")
        self._prepare(Path(base_store.path))

    def _prepare(self, base_store: Path) -> None:
        from connector_bc.data.store import DemoStore

        cfg, state_path = self.cfg, self.out / STATE_FILE
        saved = {k: str(v) for k, v in asdict(cfg).items() if k not in ("resume", "progress", "threads")}
        saved.update(base_run=str(self.base_run), gate=asdict(TwinGateConfig()))
        if state_path.is_file():
            if not cfg.resume:
                raise FileExistsError(f"{self.out}: an improve run exists; pass --resume to continue it or choose "
                                      "another --out")
            before = json.loads(state_path.read_text())
            for key, value in before.items():
                if key not in ("rounds", "out", "policy", "fresh_trials") and saved.get(key) != value:
                    raise ValueError(f"{state_path}: --resume with {key} = {saved.get(key)}, but the run was started "
                                     f"with {value}; start a new --out for new settings")
        elif self.data.exists():
            raise FileExistsError(f"--data {self.data}: exists and is not this improve run's; choose another --data")
        self.out.mkdir(parents=True, exist_ok=True)
        if not self.data.exists():
            copy_store(base_store, self.data)
        state_path.write_text(json.dumps(saved, indent=2))
        self.store = DemoStore.open(self.data, mode="a")  # upgrades a copy of format < 3

    # -- the steps ------------------------------------------------------------------------------
    def run_dir(self, round_: int) -> Path:
        return self.base_run if round_ == 0 else self.out / f"round{round_}"

    def evaluate(self, round_: int) -> dict[str, Any]:
        """``round_`` on the run's stored test poses (``--trials``), cached."""
        return self._evaluation(round_, EVAL_FILE, self.cfg.trials, None)

    def evaluate_fresh(self, round_: int) -> dict[str, Any]:
        """``round_`` on ``--fresh-trials`` fresh poses (the module docstring), cached per pose count."""
        seed = fresh_eval_seed(self.cfg.seed, int(self.train_args.get("seed", 0)))
        return self._evaluation(round_, f"evaluation_fresh{self.cfg.fresh_trials}.json", self.cfg.fresh_trials, seed)

    def _evaluation(self, round_: int, name: str, trials: int, seed: int | None) -> dict[str, Any]:
        from connector_bc.evaluation.runs import evaluate_run

        path = self.out / f"round{round_}" / name
        if path.is_file():
            return json.loads(path.read_text())
        shared = self._matched_round0(name, trials, seed) if round_ == 0 else None
        if shared is not None:  # the same base run on the same poses: the same evaluation, not run twice
            path.parent.mkdir(parents=True, exist_ok=True)
            result = dict(json.loads(shared.read_text()), copied_from=str(shared))
            path.write_text(json.dumps(result, indent=2))
            return result
        result = evaluate_run(self.run_dir(round_), trials, seed=seed, progress=self.cfg.progress,
                              realism=self.realism, other_realism=self.cfg.other_realism)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(result, indent=2))
        return result

    def _matched_round0(self, name: str, trials: int, seed: int | None) -> Path | None:
        """``--match DIR``'s round-0 evaluation ``name`` when it judged this base run on these poses and profile."""
        if self.cfg.match is None:
            return None
        match = Path(self.cfg.match)
        path, state = match / "round0" / name, match / STATE_FILE
        if not (path.is_file() and state.is_file()):
            return None
        theirs, result = json.loads(state.read_text()), json.loads(path.read_text())
        poses = "dataset test poses" if seed is None else f"fresh poses, seed {seed}"
        same = (Path(theirs.get("base_run", "")).resolve() == self.base_run.resolve() and result.get("poses") == poses
                and result.get("trials") == trials and result.get("realism") == self.realism.spec)
        return path if same else None

    def _target_steps(self, round_: int) -> int:
        cfg = self.cfg
        if cfg.demo_steps is not None:
            return cfg.demo_steps
        table = json.loads((Path(cfg.match) / "improve.json").read_text())
        rows = {r["round"]: r for r in table["rounds"]}
        if round_ not in rows:
            raise ValueError(f"--match {cfg.match}: improve.json has no round {round_}")
        return int(rows[round_]["operator_steps"])

    def rollouts(self, round_: int) -> list[dict[str, Any]]:
        """The round's rollouts (gated, or plain demos for the baseline), resumable."""
        from tqdm.auto import tqdm

        from connector_bc.demos.demonstrators import make_demonstrator
        from connector_bc.improve.gate import TwinOperatorGate
        from connector_bc.policy.runtime import load_policy
        from connector_bc.robot.runlog import EpisodeBuffer
        from connector_bc.rollout import run_episode
        from connector_bc.sim.env import FORCE_LIMIT, ConnectorInsertionEnv
        from connector_bc.sim.robot import SimRobot

        cfg = self.cfg
        log_path = self.out / f"round{round_}" / ROLLOUTS_FILE
        log_path.parent.mkdir(parents=True, exist_ok=True)
        lines = _read_lines(log_path)
        baseline = cfg.baseline == "more-demos"
        target = self._target_steps(round_) if baseline else None
        test = self.store.start_poses()["test"]
        stored = _stored_poses(self.store)
        policy = None if baseline else load_policy(self.run_dir(round_ - 1))
        image_size = int(self.store.image_size[0])
        env = ConnectorInsertionEnv(self.spec, self.setup, image_size=image_size, realism=self.realism)
        done = {line["index"]: line for line in lines}
        # a logged rollout whose episode was not committed runs again
        self_labels = cfg.gate == "none"
        redo = {i for i, line in done.items() if (line["operator_steps"] > 0 or self_labels)
                and tuple(np.round(line["start_pose_m"], 12)) not in stored}
        lines = [line for line in lines if line["index"] not in redo]
        log_path.write_text("".join(json.dumps(line) + "\n" for line in lines))
        done = {line["index"]: line for line in lines}

        def effort() -> int:
            return sum(line["operator_steps"] for line in done.values())

        n = cfg.episodes if not baseline else None
        bar = tqdm(total=n if n is not None else target, desc=f"round {round_} {'demos' if baseline else 'rollouts'}",
                   disable=not cfg.progress, leave=False)
        index = 0
        try:
            while (index < n) if n is not None else (effort() < target):
                if index in done:
                    index += 1
                    continue
                pose = fresh_poses(self.spec, cfg.seed, round_, index + 1, test)[index]
                seed = rollout_seed(cfg.seed, round_, index)
                operator = make_demonstrator(cfg.demonstrator, env, seed=seed)
                buffer = EpisodeBuffer()
                robot = SimRobot(env, seed=seed)
                found = None
                if baseline:
                    result = run_episode(robot, operator, pose, on_record=buffer.add, max_steps=env.max_steps,
                                         gate=_Always())
                elif self_labels:
                    result = run_episode(robot, policy, pose, on_record=buffer.add, max_steps=env.max_steps)
                    if not result.success and cfg.recover == "spiral":
                        found = _find_socket(env, pose, seed)
                else:
                    gate = TwinOperatorGate(operator, self.spec, seed=seed, force_limit=FORCE_LIMIT)
                    result = run_episode(robot, policy, pose, on_record=buffer.add, max_steps=env.max_steps,
                                         gate=gate)
                keep = len(buffer) > 0 and (result.operator_steps > 0 or self_labels)
                recovered = self_labels and not result.success and found is not None
                line = {"round": round_, "index": index, "start_pose_m": [float(v) for v in pose], "seed": seed,
                        "success": bool(result.success), "steps": int(len(buffer)),
                        "operator_steps": int(result.operator_steps), "failure": result.failure,
                        "interventions": result.interventions,
                        "stored": bool(keep and (result.success or recovered))}
                if self_labels and cfg.recover != "none":
                    line["socket_found"] = bool(found is not None)
                with log_path.open("a") as f:  # logged first: a rollout logged but not committed runs again
                    f.write(json.dumps(line) + "\n")
                if recovered:
                    _record_found(self.store, buffer, found, spec=self.spec, setup=self.setup, pose=pose, seed=seed)
                elif keep:
                    _record(self.store, buffer, result, spec=self.spec, setup=self.setup,
                            source="expert" if baseline else "policy" if self_labels else "intervention",
                            pose=pose, seed=seed)
                done[index] = line
                bar.update(1 if n is not None else line["operator_steps"])
                index += 1
        except KeyboardInterrupt:
            raise ImproveInterrupted(f"interrupted in round {round_}, rollout {index + 1}; resume with: connector-bc "
                                     f"improve --policy {cfg.policy} --out {cfg.out} ... --resume") from None
        finally:
            bar.close()
            env.close()
        return [done[i] for i in sorted(done)]

    def train(self, round_: int) -> dict[str, Any]:
        from connector_bc.training.config import TrainConfig
        from connector_bc.evaluation.selection import validation_success
        from connector_bc.training.trainer import TrainingInterrupted, train_run

        cfg, out = self.cfg, self.run_dir(round_)
        if (out / "summary.json").is_file():
            return json.loads((out / "summary.json").read_text())
        args = self.train_args
        previous = self.run_dir(round_ - 1)
        max_demos = _opt_int(args.get("max_demos"))
        if max_demos is not None and cfg.baseline == "more-demos":  # the baseline's demos count as demos
            table = self.store.episodes_table()
            max_demos += int(np.sum((table["pose_index"] < 0) & (table["split"].astype(str) == "train")))
        train = TrainConfig(
            data=self.data, out=out, epochs=cfg.epochs, trials=0, progress=cfg.progress, threads=cfg.threads,
            resume=True, seed=int(args.get("seed", 0)), max_demos=max_demos,
            episode_end=args.get("episode_end", "pad"), augment=args.get("augment", "True") == "True",
            select_by=args.get("select_by", "val-mse"), device="cpu",
            base_run=previous if cfg.update == "finetune" else self.base_run,
            init="base" if cfg.update == "finetune" else "scratch",
            learn_from=cfg.learn_from, operator_weight=cfg.operator_weight, train_only=cfg.train_only).check()
        try:
            return train_run(train, train.seed, out, sim_success=validation_success)
        except TrainingInterrupted as exc:
            raise ImproveInterrupted(f"interrupted training round {round_} ({exc}); resume with: connector-bc "
                                     f"improve --policy {cfg.policy} --out {cfg.out} ... --resume") from None


class _Always:
    """A gate that never hands the puck to the policy (the baseline's plain demos)."""

    def __init__(self) -> None:
        self.events: list[dict[str, Any]] = []

    def reset(self) -> None:
        self.events = [{"step": 0, "reason": "demo", "handback": None}]

    def decide(self, obs, info, action):
        return action  # the controller is the demonstrator itself: its action is the operator's


def _row(round_: int, evaluation: dict[str, Any], lines: list[dict[str, Any]], cumulative: int) -> dict[str, Any]:
    op = sum(line["operator_steps"] for line in lines)
    return {
        "round": round_,
        "success_rate": evaluation["success_rate"], "successes": evaluation["successes"],
        "trials": evaluation["trials"],
        "time_ratio_vs_demonstrations": evaluation.get("time_ratio_vs_demonstrations"),
        "mean_steps_success": evaluation.get("mean_steps_success"),
        "operator_steps": op, "operator_steps_cumulative": cumulative + op,
        "rollouts": len(lines), "rollout_successes": sum(line["success"] for line in lines),
        "episodes_with_takeover": sum(line["operator_steps"] > 0 for line in lines),
        "takeovers": sum(len(line["interventions"]) for line in lines),
        "stored": sum(line["stored"] for line in lines),
        "reasons": _reasons(lines),
    }


def _fresh_row(evaluation: dict[str, Any]) -> dict[str, Any]:
    return {k: evaluation.get(k) for k in ("success_rate", "successes", "trials", "time_ratio_vs_demonstrations",
                                           "poses")}


def _reasons(lines: list[dict[str, Any]]) -> dict[str, int]:
    out: dict[str, int] = {}
    for line in lines:
        for event in line["interventions"]:
            out[event["reason"]] = out.get(event["reason"], 0) + 1
    return out


def improve_chain(cfg: ImproveConfig, base_run: Path, out: Path) -> dict[str, Any]:
    """Every round of one base run; returns (and writes) the table."""
    chain = _Chain(cfg, base_run, out)
    rows = [_row(0, chain.evaluate(0), [], 0)]
    for round_ in range(1, cfg.rounds + 1):
        lines = chain.rollouts(round_)
        chain.train(round_)
        rows.append(_row(round_, chain.evaluate(round_), lines, rows[-1]["operator_steps_cumulative"]))
    table = {"policy": str(base_run), "out": str(out), "data": str(chain.data), "update": cfg.update,
             "learn_from": cfg.learn_from, "baseline": cfg.baseline, "realism": chain.realism.spec,
             "connector": chain.spec.name, "gate": asdict(TwinGateConfig()) if cfg.gate == "operator" else "none",
             "rounds": rows}
    if cfg.fresh_trials:
        table["fresh"] = {r: _fresh_row(chain.evaluate_fresh(r)) for r in (0, cfg.rounds)}
    write_table(table, Path(out))
    return table


def self_labelled_run(cfg: ImproveConfig, base_run: Path, out: Path) -> tuple[Path, list[dict[str, Any]]]:
    """One ``--gate none`` round without the chain's evaluations: (the fine-tuned run, the rollouts'
    log). A study's cell evaluates the run on its own fresh poses (experiments/cells.py)."""
    if cfg.gate != "none" or cfg.rounds != 1:
        raise ValueError(f"self_labelled_run: one round of --gate none, got gate {cfg.gate}, rounds {cfg.rounds}")
    chain = _Chain(cfg.check(), base_run, out)
    lines = chain.rollouts(1)
    chain.train(1)
    return chain.run_dir(1), lines


def improve(cfg: ImproveConfig) -> list[dict[str, Any]]:
    """Every seed run of ``--policy``; with several, OUT/seed<S>/ each and OUT/improve.* over seeds."""
    from connector_bc.evaluation.runs import seed_runs

    cfg.check()
    runs = seed_runs(cfg.policy)
    if len(runs) == 1:
        return [improve_chain(cfg, runs[0], cfg.out)]
    if cfg.data is not None:
        raise ValueError(f"--data {cfg.data}: with several seed runs every chain has its own store; leave --data out")
    tables = [improve_chain(cfg, run, cfg.out / run.name) for run in runs]
    write_table(aggregate_tables(tables), cfg.out)
    return tables


def aggregate_tables(tables: list[dict[str, Any]]) -> dict[str, Any]:
    rows = []
    for r in range(len(tables[0]["rounds"])):
        per = [t["rounds"][r] for t in tables]
        rates = np.array([p["success_rate"] for p in per])
        ratios = [p["time_ratio_vs_demonstrations"] for p in per if p["time_ratio_vs_demonstrations"] is not None]
        rows.append({
            "round": r, "success_rate": float(rates.mean()),
            "sigma_sr": float(rates.std(ddof=1)) if len(rates) > 1 else 0.0,
            "successes": sum(p["successes"] for p in per), "trials": sum(p["trials"] for p in per),
            "time_ratio_vs_demonstrations": float(np.mean(ratios)) if ratios else None,
            "mean_steps_success": None,
            **{k: sum(p[k] for p in per) for k in ("operator_steps", "operator_steps_cumulative", "rollouts",
                                                     "rollout_successes", "episodes_with_takeover", "takeovers",
                                                     "stored")},
            "reasons": {k: sum(p["reasons"].get(k, 0) for p in per) for k in {k for p in per for k in p["reasons"]}},
        })
    first = tables[0]
    out = {**{k: first[k] for k in ("update", "learn_from", "baseline", "realism", "connector", "gate")},
           "policy": "; ".join(t["policy"] for t in tables), "seeds": len(tables), "rounds": rows}
    if all("fresh" in t for t in tables):
        out["fresh"] = {}
        for r in tables[0]["fresh"]:
            per = [t["fresh"][r] for t in tables]
            succ, trials = sum(p["successes"] for p in per), sum(p["trials"] for p in per)
            ratios = [p["time_ratio_vs_demonstrations"] for p in per if p["time_ratio_vs_demonstrations"] is not None]
            out["fresh"][r] = {"success_rate": succ / trials, "successes": succ, "trials": trials,
                               "time_ratio_vs_demonstrations": float(np.mean(ratios)) if ratios else None,
                               "poses": "fresh poses, one seed per chain"}
    return out


def markdown(table: dict[str, Any]) -> str:
    seeds = table.get("seeds", 1)
    learn = ("pose labels of its own rollouts (no operator)" if table.get("gate") == "none"
             else f"learn from {table['learn_from']}")
    head = (f"# improve: {table['connector']}, realism {table['realism']}, update {table['update']}, {learn}"
            f"{', baseline ' + table['baseline'] if table['baseline'] != 'none' else ''}, "
            f"{seeds} seed(s)\n\n")
    cols = ["round", "test success", "SR %", "t_bc / t_demo", "operator steps", "cumulative", "rollouts",
            "with take-over", "take-overs", "stored", "rollout success", "reasons"]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in table["rounds"]:
        ratio = r["time_ratio_vs_demonstrations"]
        sr = f"{100 * r['success_rate']:.1f}" + (f" ± {100 * r['sigma_sr']:.1f}" if "sigma_sr" in r else "")
        reasons = ", ".join(f"{k} {v}" for k, v in sorted(r["reasons"].items())) or "-"
        lines.append("| " + " | ".join(str(v) for v in (
            r["round"], f"{r['successes']}/{r['trials']}", sr, "-" if ratio is None else f"{ratio:.3f}",
            r["operator_steps"], r["operator_steps_cumulative"], r["rollouts"], r["episodes_with_takeover"],
            r["takeovers"], r["stored"], f"{r['rollout_successes']}/{r['rollouts']}" if r["rollouts"] else "-",
            reasons)) + " |")
    fresh = ""
    for r, f in table.get("fresh", {}).items():
        ratio = f["time_ratio_vs_demonstrations"]
        fresh += (f"\nround {r} on {f['trials']} fresh poses ({f['poses']}): {f['successes']}/{f['trials']} = "
                  f"{100 * f['success_rate']:.1f} %, t_bc / t_demo {'-' if ratio is None else f'{ratio:.3f}'}\n")
    return head + "\n".join(lines) + "\n" + fresh


def write_table(table: dict[str, Any], out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "improve.json").write_text(json.dumps(table, indent=2))
    (out / "improve.md").write_text(markdown(table))
    plot(table, out / "improve.png")


def plot(table: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = table["rounds"]
    rounds = [r["round"] for r in rows]
    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax2 = ax.twinx()
    ax2.bar(rounds, [r["operator_steps"] for r in rows], color="tab:orange", alpha=0.35, label="operator steps")
    ax2.set_ylabel("operator steps in the round")
    rates = [100 * r["success_rate"] for r in rows]
    err = [100 * r.get("sigma_sr", 0.0) for r in rows]
    ax.errorbar(rounds, rates, yerr=err if any(err) else None, marker="o", color="tab:blue", label="test success")
    ax.set_ylim(-2, 102)
    ax.set_xticks(rounds)
    ax.set_xlabel("round (0 = the BC policy)")
    ax.set_ylabel("test success %")
    ax.set_zorder(ax2.get_zorder() + 1)
    ax.patch.set_visible(False)
    ax.set_title(f"{table['connector']}, {table['realism']}: {table['update']}, {table['learn_from']}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


__all__ = ["ImproveConfig", "ImproveInterrupted", "fresh_eval_seed", "fresh_poses", "improve", "improve_chain", "markdown",
           "rollout_seed", "self_labelled_run"]
