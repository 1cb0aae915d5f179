"""One training run, top to bottom: data, model, Adam, epochs, selection, logs.

Loss: MSE over the horizon (paper eq. 4), masked where the horizon runs past an episode's end.
Selection: after every epoch the validation MSE on the N validation demos; the checkpoint with
the lowest one is kept in ``OUT/best`` (the paper's selection), or with ``select_by="sim-success"``
the one whose rollout on the validation start poses succeeds most often (ties: lower MSE).
"""

from __future__ import annotations

import dataclasses

import hashlib
import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from connector_bc.interrupted import Interrupted
from connector_bc.numerics import NUMERICS_VERSION
from connector_bc.training.config import TrainConfig
from connector_bc.training.state import load_state, save_state

LOG_FILE = "train_log.jsonl"
DATASET_FILE = "dataset.json"


class TrainingInterrupted(Interrupted):
    """Ctrl-C during training; a resumable state was written to OUT/last."""


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ValueError("--device cuda: no CUDA device is available; use --device auto or cpu")
    return torch.device(name)


def dataset_record(store) -> dict[str, Any]:
    """Where the run's data came from: enough to find and verify it again."""
    ends = np.asarray(store.episode_ends, np.int64)
    return {
        "path": str(Path(store.path).resolve()),
        "episode_ends_sha256": hashlib.sha256(ends.tobytes()).hexdigest(),
        "episodes": int(len(ends)),
        "splits": {s: store.split_indices(s).tolist() for s in ("train", "val")},
        "image_size": list(store.image_size),
        "attrs": {k: v for k, v in store.attrs.items()
                  if isinstance(v, str | int | float | bool) or k == "realism_profile"},
    }  # realism_profile: every value, since a profile's name alone means today's defaults


class ResumeMismatch(ValueError):
    """``--resume`` of a run with other data or other settings than it was started with."""


# Settings a resume may change: how the run is executed, not what it learns. ``epochs`` may grow
# (extending a finished run), never shrink below what is done.
RESUMABLE_CHANGES = frozenset({"resume", "progress", "threads", "device", "trials", "epochs", "out", "seeds"})


def check_resume(out: Path, record: dict[str, Any], cfg, config, done_epochs: int) -> None:
    """Refuse a resume on another dataset (by its ``episode_ends`` hash) or with another config; the
    message names the differing field and both values."""
    saved_record = json.loads((out / DATASET_FILE).read_text()) if (out / DATASET_FILE).is_file() else None
    if saved_record is not None and saved_record["episode_ends_sha256"] != record["episode_ends_sha256"]:
        raise ResumeMismatch(f"{out}/{DATASET_FILE}: --resume with other data: the run was trained on "
                             f"{saved_record['path']} (episode_ends sha256 {saved_record['episode_ends_sha256'][:12]}), "
                             f"--data is {record['path']} ({record['episode_ends_sha256'][:12]})")
    saved_path = out / "train_config.json"
    if not saved_path.is_file():
        return
    saved = json.loads(saved_path.read_text())
    if saved.get("numerics", NUMERICS_VERSION) != NUMERICS_VERSION:  # runs from before the field: today's
        raise ResumeMismatch(f"{saved_path}: --resume under numerics {NUMERICS_VERSION}, but the run was trained "
                             f"under numerics {saved['numerics']} (connector_bc/numerics.py); start a new --out")
    now_train = {k: str(v) for k, v in vars(cfg).items()}
    for key, value in saved["train"].items():
        if key not in RESUMABLE_CHANGES and key != "data" and now_train.get(key) != value:
            raise ResumeMismatch(f"{saved_path}: --resume with train.{key} = {now_train.get(key)}, but the run was "
                                 f"started with {value}; start a new --out for new settings")
    now_policy = json.loads(json.dumps(config.to_dict()))  # as saved: tuples become lists
    for key, value in saved["policy"].items():
        if key != "epochs" and now_policy.get(key) != value:
            raise ResumeMismatch(f"{saved_path}: --resume with policy.{key} = {now_policy.get(key)!r}, but the run "
                                 f"was started with {value!r}; start a new --out for new settings")
    if config.epochs < done_epochs:
        raise ResumeMismatch(f"{saved_path}: --resume --epochs {config.epochs}, but {done_epochs} epochs are done "
                             "already; pass --epochs >= the done epochs to extend the run")


def check_store(data_path: Path) -> None:
    """The fast integrity check before any training: every chunk on disk, the schema, finite
    actions (data/validate.py). A problem is one line naming the array."""
    from connector_bc.data.store import StoreError
    from connector_bc.data.validate import validate_store

    report = validate_store(data_path)
    if not report.ok:
        more = f" (and {len(report.problems) - 1} more)" if len(report.problems) > 1 else ""
        raise StoreError(f"{data_path}: {report.problems[0]}{more}; run `connector-bc dataset validate --deep "
                         f"{data_path}`")


def check_image_size(store, config, data_path: Path) -> None:
    h, w = store.image_size
    if (h, w) != (config.image_size, config.image_size):
        raise ValueError(
            f"{data_path}: the dataset's images are {h}x{w} px but the model expects "
            f"{config.image_size}x{config.image_size}. Re-collect with "
            f"`connector-bc collect ... --image-size {config.image_size}` (or `--preset NAME`), "
            f"or train with a preset whose image size is {h}.")


def _trained_parameters(network, train_only: str, base_run) -> list:
    """The parameters the optimiser moves: all, or (``--train-only pose-head``) the pose head's alone,
    every other weight frozen as the base run left it."""
    if train_only == "all":
        return list(network.parameters())
    if getattr(network, "pose", None) is None:
        raise ValueError(f"--train-only {train_only}: {base_run} has no pose head (--pose-head off)")
    moving = [type(m).__name__ for name, m in network.named_modules() if not name.startswith("pose")
              and isinstance(m, (torch.nn.modules.batchnorm._BatchNorm, torch.nn.Dropout))]
    if moving:  # train() mode would still move a frozen BatchNorm's statistics or drop features
        raise ValueError(f"--train-only {train_only}: {base_run}'s network has {moving[0]} outside the pose head, "
                         "which training mode changes; only networks without BatchNorm or Dropout can freeze it")
    for p in network.parameters():
        p.requires_grad_(False)
    head = list(network.pose.parameters())
    for p in head:
        p.requires_grad_(True)
    return head


def _epoch_order(n: int, seed: int, epoch: int) -> torch.Tensor:
    generator = torch.Generator().manual_seed(seed * 100_003 + epoch)
    return torch.randperm(n, generator=generator)


def _weighted_order(weights: np.ndarray, seed: int, epoch: int) -> torch.Tensor:
    """n draws with replacement, proportional to ``weights``: a function of (seed, epoch), so that a
    resumed run sees the batches it would have seen."""
    generator = torch.Generator().manual_seed(seed * 100_003 + epoch)
    return torch.multinomial(torch.as_tensor(weights, dtype=torch.float64), len(weights), replacement=True,
                             generator=generator)


def _collate(samples: list[dict[str, torch.Tensor]]) -> dict[str, torch.Tensor]:
    return {k: torch.stack([s[k] for s in samples]) for k in samples[0]}


@torch.no_grad()
def validation_mse(policy, dataset, device: torch.device, batch_size: int = 64) -> float:
    policy.eval()
    total, weight = 0.0, 0
    for start in range(0, len(dataset), batch_size):
        batch = _collate([dataset[i] for i in range(start, min(start + batch_size, len(dataset)))])
        batch = {k: v.to(device) for k, v in batch.items()}
        loss, _ = policy.validation_loss(batch)  # bc: the training MSE; act / diffusion: the executed chunk's
        n = int(batch["action.mask"].sum()) if "action.mask" in batch else len(batch["action"])
        total += float(loss) * n
        weight += n
    policy.train()
    return total / max(weight, 1)


@torch.no_grad()
def validation_pose_rmse(policy, dataset, device: torch.device, batch_size: int = 64) -> dict[str, float]:
    """A pose head's RMSE per channel (mm, mm, deg) on the labelled samples of ``dataset``: how
    precisely it sees on poses it was not trained on (policy/pose_head.py)."""
    from connector_bc.policy.pose_head import POSE_NAMES, pose_errors

    policy.eval()
    sq, n = torch.zeros(3), torch.zeros(())
    for start in range(0, len(dataset), batch_size):
        batch = _collate([dataset[i] for i in range(start, min(start + batch_size, len(dataset)))])
        batch = {k: v.to(device) for k, v in batch.items()}
        estimate = policy.pose_estimate(batch)
        s, m = pose_errors(estimate, batch["pose"], batch.get("pose.mask"))
        sq, n = sq + s.cpu(), n + m.cpu()
    policy.train()
    return {name: float(v) for name, v in zip(POSE_NAMES, (sq / n.clamp_min(1.0)).sqrt())}


def _plot_curves(history: list[dict[str, Any]], best_epoch: int | None, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    epochs = [h["epoch"] for h in history]
    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.plot(epochs, [h["train_loss"] for h in history], marker="o", label="train MSE")
    ax.plot(epochs, [h["val_mse"] for h in history], marker="s", label="validation MSE")
    if best_epoch is not None:
        ax.axvline(best_epoch, color="gray", linestyle="--", label=f"selected (epoch {best_epoch})")
    if any("val_success" in h for h in history):
        ax2 = ax.twinx()
        ax2.plot(epochs, [h.get("val_success", math.nan) for h in history], color="tab:green", marker="^",
                 label="val. success")
        ax2.set_ylabel("validation success rate")
        ax2.set_ylim(-0.05, 1.05)
    ax.set_xlabel("epoch")
    ax.set_ylabel("MSE (normalised actions)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


SimSuccess = Callable[[Any, Any, str, str, int], float]
"""(policy, store, setup, connector, seed) -> the success rate of a rollout on the store's validation
poses (evaluation/selection.py): ``select_by="sim-success"`` scores each epoch with it. Passed in by
the commands above the evaluation layer, so that training does not import it."""


def train_run(cfg: TrainConfig, seed: int, out: Path, sim_success: SimSuccess | None = None) -> dict[str, Any]:
    """Train one seed into ``out``; returns the run summary (also in ``out/summary.json``)."""
    from torch.utils.tensorboard import SummaryWriter
    from tqdm.auto import tqdm

    from connector_bc.data.augment import AugmentConfig
    from connector_bc.data.dataset import DemoDataset, SamplerConfig
    from connector_bc.data.store import DemoStore
    from connector_bc.policy.runtime import BCPolicy

    cfg.check()
    if cfg.select_by == "sim-success" and sim_success is None:
        raise ValueError("--select-by sim-success: this caller passed no rollout scorer (train_run's sim_success)")
    torch.set_num_threads(cfg.threads)
    device = pick_device(cfg.device)
    config = cfg.policy_config()
    if config.vision.frozen and cfg.augment:  # its features are computed once per store frame
        print("--frozen: the cached frame features are not augmented (augment off)", flush=True)
        cfg = dataclasses.replace(cfg, augment=False)
    check_store(cfg.data)
    store = DemoStore.open(cfg.data, mode="r")
    check_image_size(store, config, cfg.data)
    connector, setup = store.attrs.get("connector", "car_door"), store.attrs.get("setup", "car_door")

    sampler = SamplerConfig(history=config.history, horizon=config.horizon, episode_end=cfg.episode_end,
                            max_episodes=cfg.max_demos, augment=AugmentConfig(enabled=cfg.augment), seed=seed,
                            learn_from=cfg.learn_from, operator_weight=cfg.operator_weight,
                            inputs=config.inputs, oracle_noise=config.oracle_noise,
                            hindsight=config.pose_head != "off")
    base = None
    if cfg.init == "base":  # fine-tuning: the base run's weights, and its normalisation with them
        from connector_bc.policy.runtime import load_policy

        base = load_policy(cfg.base_run)
    train_set = DemoDataset(store, "train", sampler, stats=None if base is None else base.stats)
    val_set = DemoDataset(store, "val", sampler, stats=train_set.stats)

    torch.manual_seed(seed)
    np.random.seed(seed)
    policy = BCPolicy(config, train_set.stats).to(device)
    if config.vision.frozen:
        from connector_bc.training.feature_cache import frame_features

        features = frame_features(store, policy.network.vision, config.vision.name, config.image_size,
                                  train_set.stats, progress=cfg.progress)
        train_set.use_frame_features(features)
        val_set.use_frame_features(features)
    if base is not None:
        policy.network.load_state_dict(base.network.state_dict())  # its own action statistics with it
    elif hasattr(policy.network, "fit_action_stats"):  # act, diffusion: their papers' action normalisation
        policy.network.fit_action_stats(torch.from_numpy(train_set.actions()))
    trained = _trained_parameters(policy.network, cfg.train_only, cfg.base_run)
    # fused: one kernel for all parameters; 1.37 ms a step against the per-tensor loop's 6.49 on one CPU thread
    # (benchmarks/train_step_speed.py, quiet dev VM)
    optimizer = torch.optim.Adam(trained, lr=config.lr, fused=device.type in ("cpu", "cuda"))

    out.mkdir(parents=True, exist_ok=True)
    last_dir, best_dir = out / "last", out / "best"
    progress: dict[str, Any] = {"epoch": 0, "batch": 0, "global_step": 0, "history": [], "best": None,
                                "complete": False, "seed": seed}
    record = dataset_record(store)
    if cfg.resume and (last_dir / "state.json").is_file():
        progress = load_state(last_dir, policy.network, optimizer)
        check_resume(out, record, cfg, config, progress["epoch"])
        if progress.get("complete") and progress["epoch"] >= config.epochs:
            return json.loads((out / "summary.json").read_text())
        progress["complete"] = False  # --epochs beyond the done epochs: extend the run
    elif (out / LOG_FILE).exists() and not cfg.resume:
        raise FileExistsError(f"{out}: a run already exists; pass --resume to continue it or choose another --out")
    (out / DATASET_FILE).write_text(json.dumps(record, indent=2))
    (out / "train_config.json").write_text(json.dumps(
        {"train": {k: str(v) for k, v in vars(cfg).items()}, "policy": config.to_dict(), "seed": seed,
         "numerics": NUMERICS_VERSION, "device": str(device), "samples_train": len(train_set), "samples_val": len(val_set)}, indent=2))

    writer = SummaryWriter(str(out / "tensorboard"))
    n, bs = len(train_set), config.batch_size
    batches_per_epoch = math.ceil(n / bs)
    log = open(out / LOG_FILE, "a")  # noqa: SIM115 - closed in finally
    try:
        for epoch in range(progress["epoch"], config.epochs):
            train_set.set_epoch(epoch)
            order = _epoch_order(n, seed, epoch) if train_set.sample_weights is None else \
                _weighted_order(train_set.sample_weights, seed, epoch)
            start_batch = progress["batch"] if epoch == progress["epoch"] else 0
            policy.train()
            losses: list[float] = progress.get("epoch_losses", []) if start_batch else []
            bar = tqdm(range(start_batch, batches_per_epoch), desc=f"seed {seed} epoch {epoch + 1}/{config.epochs}",
                       unit="batch", disable=not cfg.progress, leave=False)
            tick, seen = time.perf_counter(), 0
            try:
                for b in bar:
                    batch = _collate([train_set[int(i)] for i in order[b * bs:(b + 1) * bs]])
                    batch = {k: v.to(device, non_blocking=True) for k, v in batch.items()}
                    loss, _ = policy(batch)
                    optimizer.zero_grad(set_to_none=True)
                    loss.backward()
                    optimizer.step()
                    losses.append(float(loss.detach()))
                    seen += len(batch["action"])
                    progress["global_step"] += 1
                    progress["batch"] = b + 1
                    if progress["global_step"] % 50 == 0:
                        rate = seen / (time.perf_counter() - tick)
                        writer.add_scalar("train/loss", float(np.mean(losses[-50:])), progress["global_step"])
                        writer.add_scalar("train/samples_per_s", rate, progress["global_step"])
                        writer.add_scalar("train/lr", optimizer.param_groups[0]["lr"], progress["global_step"])
                        bar.set_postfix(loss=f"{np.mean(losses[-50:]):.4f}", samples_s=f"{rate:.0f}")
            except KeyboardInterrupt:
                progress.update(epoch=epoch, epoch_losses=losses)
                save_state(last_dir, policy.network, optimizer, progress)
                raise TrainingInterrupted(f"interrupted in epoch {epoch + 1}, batch {progress['batch']}; "
                                          f"resume with: connector-bc train --data {cfg.data} --out {cfg.out} "
                                          f"--resume") from None
            elapsed = time.perf_counter() - tick
            entry = {"epoch": epoch + 1, "train_loss": float(np.mean(losses)),
                     "val_mse": validation_mse(policy, val_set, device),
                     "samples_per_s": seen / max(elapsed, 1e-9), "seconds": elapsed}
            if config.pose_head != "off":
                entry["val_pose_rmse"] = validation_pose_rmse(policy, val_set, device)
            if cfg.select_by == "sim-success":
                policy.eval()
                entry["val_success"] = sim_success(policy, store, setup, connector, seed)
                policy.train()
            key = (entry.get("val_success", 0.0), -entry["val_mse"])
            best = progress["best"]
            if best is None or key > tuple(best["key"]):
                progress["best"] = {"epoch": epoch + 1, "key": list(key), "val_mse": entry["val_mse"],
                                    "val_success": entry.get("val_success")}
                policy.save(best_dir)
            progress["history"].append(entry)
            progress.update(epoch=epoch + 1, batch=0, epoch_losses=[])
            save_state(last_dir, policy.network, optimizer, progress)
            log.write(json.dumps(entry) + "\n")
            log.flush()
            for name in ("train_loss", "val_mse", "val_success", "samples_per_s"):
                if name in entry:
                    writer.add_scalar(f"epoch/{name}", entry[name], epoch + 1)
            _plot_curves(progress["history"], progress["best"]["epoch"], out / "loss_curve.png")
    finally:
        log.close()
        writer.close()
    progress["complete"] = True
    save_state(last_dir, policy.network, optimizer, progress)
    summary = {"seed": seed, "run": str(out), "best_epoch": progress["best"]["epoch"],
               "val_mse": progress["best"]["val_mse"], "val_success": progress["best"]["val_success"],
               "min_val_mse": min(h["val_mse"] for h in progress["history"]),
               "epochs": progress["history"], "select_by": cfg.select_by, "device": str(device)}
    if "val_pose_rmse" in progress["history"][-1]:  # the selected epoch's: what the deployed head sees
        summary["val_pose_rmse"] = progress["history"][progress["best"]["epoch"] - 1]["val_pose_rmse"]
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary
