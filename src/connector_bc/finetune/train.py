"""``connector-bc finetune-rl``: PPO (Stable-Baselines3) trains a residual on a frozen BC run.

The env is :class:`~connector_bc.finetune.env.ResidualEnv` on the run's own twin (its dataset's
connector, setup and realism profile), fresh uniform start poses every episode, E copies in
SB3's ``SubprocVecEnv`` (``DummyVecEnv`` for E = 1), each process with its own BC policy on one
torch thread. The BC policy is frozen: PPO trains only the residual's actor and critic.

Layout (``RUN/residual/`` unless ``--out``):

| path | what |
|---|---|
| ``config.json``, ``model.safetensors`` | the residual (policy/residual.py), written when ``--steps`` is reached |
| ``train/finetune_config.json`` | the settings; a rerun must match them (all but the ``RESUMABLE`` fields) |
| ``train/checkpoints/step_<N>/`` | the state at N env steps: the PPO network and Adam moments in safetensors, the rest in JSON (training/state.py, no pickle); the last two are kept |
| ``train/episodes.jsonl`` | one line per finished training episode: env steps so far, success, steps, failure, return |
| ``train/curve.png`` | training success (stochastic policy, windows of episodes) against env steps |
| ``train/tensorboard/`` | SB3's logs (``rollout/success_rate``, ``train/*``) and ``residual/*`` |

**Resume.** Rerunning the same command continues from the last checkpoint; a larger ``--steps``
extends a finished run. A checkpoint is written every ``--checkpoint-every`` env steps, between
two PPO iterations (where the network, Adam and the step count agree), so Ctrl-C loses at most
the steps since then. The env processes restart from a seed derived from (``--seed``, steps done),
so a resumed run draws new start poses but is not bit-identical to an uninterrupted one.
``--steps`` counts env steps over all processes, rounded up to whole PPO iterations
(``n_steps * envs``).
"""

from __future__ import annotations

import json
import os
import shutil
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from connector_bc.policy.residual import RESIDUAL_DIR, ResidualConfig
from connector_bc.interrupted import Interrupted

TRAIN_DIR = "train"
SETTINGS_FILE = "finetune_config.json"
EPISODES_FILE = "episodes.jsonl"
CHECKPOINTS = "checkpoints"
KEEP_CHECKPOINTS = 2
RESUMABLE = frozenset({"policy", "out", "steps", "progress", "threads", "checkpoint_every"})
"""Settings a rerun may change: how the run is executed or how long, not what it learns."""


class FinetuneInterrupted(Interrupted):
    """Ctrl-C during ``finetune-rl``; the last checkpoint is kept and a rerun continues from it."""


@dataclass
class FinetuneConfig:
    """Train a residual policy with PPO on top of a frozen BC run, in the twin (docs/finetune.md)."""

    policy: Path
    """The BC training run (`connector-bc train --out`), or a `train --seeds` folder (one residual per seed)."""
    steps: int = 200_000
    """Env steps to train for, over all processes (rounded up to whole PPO iterations)."""
    envs: int = 1
    """Twin processes (SB3 SubprocVecEnv; 1: in this process)."""
    out: Path | None = None
    """Where the residual goes; default RUN/residual (where evaluate --residual auto finds it)."""
    scale: float = 0.1
    """Bound of the correction per axis, normalised action units (0.1: 1 N of force, 0.1 N·m of torque)."""
    hidden: tuple[int, ...] = (256, 256)
    """Hidden layers of the residual's actor and of its critic."""
    log_std_init: float = -1.0
    """Initial log std of PPO's Gaussian, before the scale."""
    progress_weight: float = 0.1
    """w of the depth-progress shaping term (finetune/env.py); 0: the sparse success reward alone."""
    max_steps: int = 300
    """Steps per training episode before truncation (the twin's 300 = 15 s, as evaluate runs them)."""
    lr: float = 1e-4
    """Adam learning rate of PPO. The first defaults (3e-4, --n-steps 512, --batch-size 64, no
    --target-kl) moved the policy too far per iteration with one twin process (approx KL 0.13 and
    clip fraction 0.56 over the second half of 150k steps, the critic's explained variance below 0)
    and lowered the car door's success under `hardware`; these keep KL at 0.009-0.015
    (docs/results/residual/README.md)."""
    n_steps: int = 2048
    """Steps per process per PPO iteration (the rollout length)."""
    batch_size: int = 256
    """PPO minibatch size (env steps)."""
    n_epochs: int = 10
    """PPO epochs over each rollout."""
    gamma: float = 0.99
    """Discount factor, also the gamma of the shaping term's potential."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    clip_range: float = 0.2
    """PPO's clipping of the probability ratio."""
    ent_coef: float = 0.0
    """Entropy bonus weight."""
    target_kl: float | None = 0.02
    """Stop a PPO iteration's epochs once the approximate KL to the rollout policy passes 1.5x this
    (SB3's target_kl); None: all --n-epochs."""
    seed: int = 0
    """Seed of PPO (torch, the action noise) and of the twin processes' start poses."""
    checkpoint_every: int = 10_000
    """Env steps between checkpoints (taken at the next PPO iteration boundary)."""
    threads: int = 1
    """torch CPU threads of this process and of each twin process."""
    progress: bool = True
    """Show SB3's progress bar (tqdm + rich)."""

    def check(self) -> FinetuneConfig:
        """Refuse every bad value, naming its flag."""
        at_least = {"steps": 1, "envs": 1, "n_steps": 2, "batch_size": 2, "n_epochs": 1, "checkpoint_every": 1,
                    "threads": 1, "max_steps": 1}
        for name, low in at_least.items():
            if getattr(self, name) < low:
                raise ValueError(f"--{name.replace('_', '-')} {getattr(self, name)}: must be >= {low}")
        if not 0.0 < self.scale <= 1.0:
            raise ValueError(f"--scale {self.scale}: must be in (0, 1] (normalised action units)")
        for name in ("gamma", "gae_lambda"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise ValueError(f"--{name.replace('_', '-')} {getattr(self, name)}: must be in (0, 1]")
        for name in ("lr", "clip_range"):
            if not getattr(self, name) > 0:
                raise ValueError(f"--{name.replace('_', '-')} {getattr(self, name)}: must be > 0")
        if self.target_kl is not None and not self.target_kl > 0:
            raise ValueError(f"--target-kl {self.target_kl}: must be > 0 (or leave it out)")
        for name in ("progress_weight", "ent_coef"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"--{name.replace('_', '-')} {getattr(self, name)}: must be >= 0")
        if not self.hidden or min(self.hidden) < 1:
            raise ValueError(f"--hidden {' '.join(map(str, self.hidden))}: needs at least one layer, each >= 1")
        return self

    def residual_config(self, feature_dim: int) -> ResidualConfig:
        return ResidualConfig(feature_dim=feature_dim, scale=self.scale, hidden=self.hidden,
                              log_std_init=self.log_std_init)

    def ppo_kwargs(self) -> dict[str, Any]:
        return {"learning_rate": self.lr, "n_steps": self.n_steps, "batch_size": self.batch_size,
                "n_epochs": self.n_epochs, "gamma": self.gamma, "gae_lambda": self.gae_lambda,
                "clip_range": self.clip_range, "ent_coef": self.ent_coef,
                # left out when None, so that the residual's config.json reads as it did before the flag
                **({} if self.target_kl is None else {"target_kl": self.target_kl})}


@dataclass(frozen=True)
class EnvRecipe:
    """What a twin process needs to build its residual env (a loaded policy does not cross a
    process boundary): SubprocVecEnv calls it in the child."""

    run: str
    config: ResidualConfig
    progress_weight: float
    gamma: float
    max_steps: int = 300
    threads: int = 1

    def __call__(self):
        for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
            os.environ[var] = str(self.threads)
        os.environ.setdefault("MUJOCO_GL", "egl")
        import torch
        from stable_baselines3.common.monitor import Monitor

        from connector_bc.finetune.env import make_residual_env

        torch.set_num_threads(self.threads)
        return Monitor(make_residual_env(self.run, self.config, progress_weight=self.progress_weight,
                                         gamma=self.gamma, max_steps=self.max_steps))


def make_vec_env(recipe: EnvRecipe, envs: int):
    """E twin processes (SubprocVecEnv), or the env in this process for E = 1 (DummyVecEnv)."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if envs == 1:
        return DummyVecEnv([recipe])
    return SubprocVecEnv([recipe] * envs)  # forkserver (or spawn): no torch / EGL state is forked


def close_vec_env(vec) -> None:
    """Close the env processes; after Ctrl-C they may be gone already (each got the SIGINT too)."""
    try:
        vec.close()
    except (EOFError, OSError):
        for process in getattr(vec, "processes", []):
            if process.is_alive():
                process.terminate()


# ---------------------------------------------------------------------- checkpoints


def checkpoints(train_dir: Path) -> list[Path]:
    """Complete checkpoints (their state.json written last), oldest first."""
    from connector_bc.training.state import STATE_FILE

    root = train_dir / CHECKPOINTS
    return sorted(p for p in root.glob("step_*") if (p / STATE_FILE).is_file()) if root.is_dir() else []


def save_checkpoint(train_dir: Path, model, progress: dict[str, Any]) -> Path:
    from connector_bc.training.state import save_state

    path = train_dir / CHECKPOINTS / f"step_{model.num_timesteps:012d}"
    save_state(path, model.policy, model.policy.optimizer,
               {**progress, "env_steps": int(model.num_timesteps), "n_updates": int(model._n_updates)})
    for old in checkpoints(train_dir)[:-KEEP_CHECKPOINTS]:
        shutil.rmtree(old)
    return path


def segment_seed(seed: int, done: int) -> int:
    """The seed of a training segment that starts after ``done`` env steps (``seed`` itself at 0)."""
    if done == 0:
        return seed
    return int(np.random.SeedSequence([seed, done, 17]).generate_state(1)[0] & 0x7FFFFFFF)


def _callback(train_dir: Path, every: int, last_saved: int, progress):
    from stable_baselines3.common.callbacks import BaseCallback

    class Callback(BaseCallback):
        """Checkpoints between PPO iterations (``progress()``: what the state records beside the
        step count); every finished episode into episodes.jsonl; the residual's corrections and the
        shaping term into TensorBoard."""

        def __init__(self) -> None:
            super().__init__()
            self.last_saved = last_saved
            self.log = open(train_dir / EPISODES_FILE, "a")  # noqa: SIM115 - closed in _on_training_end

        def _on_rollout_start(self) -> None:  # after train(): network, Adam and num_timesteps agree
            if self.model.num_timesteps - self.last_saved >= every:
                save_checkpoint(train_dir, self.model, progress())
                self.last_saved = self.model.num_timesteps

        def _on_step(self) -> bool:
            for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
                self.logger.record_mean("residual/abs_correction", float(np.abs(info["correction"]).mean()))
                self.logger.record_mean("residual/reward_progress", info["reward_progress"])
                if done:
                    line = {"env_steps": int(self.model.num_timesteps), "success": bool(info["is_success"]),
                            "steps": int(info["steps"]), "failure": info["failure"],
                            "return": float(info["episode"]["r"])}
                    self.log.write(json.dumps(line) + "\n")
            self.log.flush()
            return True

        def _on_training_end(self) -> None:
            self.log.close()

    return Callback()


def _trim_episodes(train_dir: Path, upto: int) -> None:
    """Drop the episode lines after the checkpoint a run resumes from (they are collected again)."""
    path = train_dir / EPISODES_FILE
    if not path.is_file():
        return
    keep = []
    for line in path.read_text().splitlines():
        try:
            if json.loads(line)["env_steps"] <= upto:
                keep.append(line)
        except (json.JSONDecodeError, KeyError):  # a line cut by a kill
            break
    path.write_text("".join(line + "\n" for line in keep))


BEFORE_THE_SETTING_EXISTED = {"target_kl": "None"}  # as saved: str(value)
"""What a run saved before a setting was added ran with: an older residual saved no ``target_kl``
and ran every epoch, so it continues only under ``--target-kl None``."""


def _check_settings(path: Path, saved: dict[str, Any], now: dict[str, Any]) -> None:
    from connector_bc.training.trainer import ResumeMismatch

    for section in ("finetune", "base", "twin"):
        for key in saved[section].keys() | now[section].keys():
            if section == "finetune" and key in RESUMABLE:
                continue
            missing = BEFORE_THE_SETTING_EXISTED if section == "finetune" else {}
            value = saved[section].get(key, missing.get(key))
            if now[section].get(key) != value:
                raise ResumeMismatch(f"{path}: {section}.{key} = {value}, but this run asks for "
                                     f"{now[section].get(key)}; rerun with the same settings to continue, or "
                                     "pass another --out (or delete it) to start a new residual")


def read_episodes(train_dir: Path) -> list[dict[str, Any]]:
    """The finished training episodes in ``train_dir``'s episodes.jsonl (none where it is absent)."""
    path = Path(train_dir) / EPISODES_FILE
    return [json.loads(line) for line in path.read_text().splitlines()] if path.is_file() else []


def windowed_success(steps, success, window: int) -> tuple[np.ndarray, np.ndarray]:
    """(the env steps where each window of ``window`` episodes ends, the success rate over it);
    fewer episodes than ``window``: one window over all of them."""
    steps, success = np.asarray(steps), np.asarray(success, dtype=float)
    w = min(window, len(success))
    if w == 0:
        return np.array([]), np.array([])
    return steps[w - 1:], np.convolve(success, np.ones(w) / w, mode="valid")


def write_curve(train_dir: Path, window: int = 50) -> Path | None:
    """Training success (mean over ``window`` episodes) against env steps, from episodes.jsonl."""
    lines = read_episodes(train_dir)
    if not lines:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x, rate = windowed_success([e["env_steps"] for e in lines], [e["success"] for e in lines], window)
    w = min(window, len(lines))
    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.plot(x, 100 * rate)
    ax.set_xlabel("env steps")
    ax.set_ylabel(f"training success % (last {w} episodes)")
    ax.set_ylim(-2, 102)
    ax.set_title("residual PPO: stochastic training episodes", fontsize=9)
    fig.tight_layout()
    out = train_dir / "curve.png"
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


# ---------------------------------------------------------------------- the run


def finetune_run(cfg: FinetuneConfig, run: Path, out: Path) -> dict[str, Any]:
    """Train (or continue) the residual of one BC run into ``out``; returns the summary."""
    import torch
    from stable_baselines3 import PPO

    from connector_bc.evaluation.runs import run_twin
    from connector_bc.policy.residual import ResidualPolicy, bc_weights_sha256
    from connector_bc.policy.checkpoint import CONFIG_FILE, read_checkpoint
    from connector_bc.policy.model import build_meta_network
    from connector_bc.training.state import load_state

    torch.set_num_threads(cfg.threads)
    checkpoint, sha = bc_weights_sha256(run)
    bc_config = read_checkpoint(checkpoint)[0]
    feature_dim = int(build_meta_network(bc_config).feature_dim)  # the twin processes load the weights
    spec, setup, realism = run_twin(run)
    config = cfg.residual_config(feature_dim)
    base = {"run": str(Path(run).resolve()), "checkpoint": str(checkpoint.resolve()), "weights_sha256": sha,
            "kind": bc_config.kind}
    twin = {"connector": spec.name, "connector_sha256": spec.sha256, "setup": setup, "realism": realism.spec,
            "image_size": bc_config.image_size}
    now = {"finetune": {k: str(v) for k, v in vars(cfg).items()},
           "base": {"weights_sha256": sha, "kind": bc_config.kind}, "residual": asdict(config), "twin": twin}
    train_dir = out / TRAIN_DIR
    settings = train_dir / SETTINGS_FILE
    if settings.is_file():
        _check_settings(settings, json.loads(settings.read_text()), now)
    elif (out / CONFIG_FILE).exists():
        raise FileExistsError(f"{out}: holds a residual but no {TRAIN_DIR}/{SETTINGS_FILE} to continue from; "
                              "pass another --out")
    train_dir.mkdir(parents=True, exist_ok=True)
    settings.write_text(json.dumps(now, indent=2))

    found = checkpoints(train_dir)
    done = json.loads((found[-1] / "state.json").read_text())["env_steps"] if found else 0
    if done >= cfg.steps and (out / CONFIG_FILE).is_file() and (train_dir / "summary.json").is_file():
        return json.loads((train_dir / "summary.json").read_text())  # done: a larger --steps extends it
    _trim_episodes(train_dir, done)
    seed = segment_seed(cfg.seed, done)
    recipe = EnvRecipe(str(run), config, cfg.progress_weight, cfg.gamma, cfg.max_steps, cfg.threads)
    vec = make_vec_env(recipe, cfg.envs)
    started = time.perf_counter()
    try:
        model = PPO("MlpPolicy", vec, policy_kwargs=config.policy_kwargs(), tensorboard_log=str(train_dir / "tensorboard"),
                    seed=seed, device="cpu", verbose=0, **cfg.ppo_kwargs())
        seconds_before = 0.0
        if found:
            state = load_state(found[-1], model.policy, model.policy.optimizer)
            model.num_timesteps, model._n_updates = int(state["env_steps"]), int(state["n_updates"])
            seconds_before = float(state.get("seconds", 0.0))

        def progress() -> dict[str, Any]:
            return {"seed": cfg.seed, "seconds": seconds_before + time.perf_counter() - started}

        callback = _callback(train_dir, cfg.checkpoint_every, done, progress)
        try:
            model.learn(max(cfg.steps - done, 0), callback=callback, tb_log_name="ppo", reset_num_timesteps=not found,
                        progress_bar=cfg.progress)
        except KeyboardInterrupt:
            last = checkpoints(train_dir)
            at = json.loads((last[-1] / "state.json").read_text())["env_steps"] if last else 0
            raise FinetuneInterrupted(f"interrupted at {model.num_timesteps} env steps; the last checkpoint is at {at} "
                                      f"({train_dir / CHECKPOINTS}); rerun the same command to continue from it") from None
        seconds = progress()["seconds"]
        save_checkpoint(train_dir, model, progress())
    finally:
        close_vec_env(vec)
    meta = {"base": base, "twin": twin,
            "training": {"env_steps": int(model.num_timesteps), "seconds": seconds, "envs": cfg.envs,
                         "ppo": cfg.ppo_kwargs(), "progress_weight": cfg.progress_weight, "max_steps": cfg.max_steps,
                         "seed": cfg.seed,
                         "sb3": _sb3_version()}}
    ResidualPolicy(config, model.policy, meta).save(out)
    curve = write_curve(train_dir)
    summary = {"run": str(run), "residual": str(out), "env_steps": int(model.num_timesteps), "seconds": seconds,
               "episodes": _episode_summary(train_dir), "curve": None if curve is None else str(curve)}
    (train_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def _episode_summary(train_dir: Path) -> dict[str, Any]:
    path = train_dir / EPISODES_FILE
    lines = [json.loads(line) for line in path.read_text().splitlines()] if path.is_file() else []
    last = lines[-100:]
    return {"episodes": len(lines), "success_last_100": float(np.mean([e["success"] for e in last])) if last else None}


def _sb3_version() -> str:
    import stable_baselines3

    return stable_baselines3.__version__


def finetune(cfg: FinetuneConfig) -> list[dict[str, Any]]:
    """Every seed run of ``--policy``: one residual each (RUN/seed<S>/residual)."""
    from connector_bc.evaluation.runs import seed_runs

    cfg.check()
    runs = seed_runs(cfg.policy)
    if len(runs) > 1 and cfg.out is not None:
        raise ValueError(f"--out {cfg.out}: {cfg.policy} holds {len(runs)} seed runs, each gets its own residual "
                         f"(RUN/seedS/{RESIDUAL_DIR}); leave --out out")
    return [finetune_run(cfg, run, cfg.out if cfg.out is not None else run / RESIDUAL_DIR) for run in runs]


__all__ = ["EnvRecipe", "FinetuneConfig", "FinetuneInterrupted", "checkpoints", "finetune", "finetune_run",
           "make_vec_env", "segment_seed", "write_curve"]
