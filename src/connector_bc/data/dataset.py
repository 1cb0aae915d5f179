"""The training sampler (paper eqs. 2-4): history windows of k observations, horizons of h actions.

A sample at step t of episode m (0-based, see :mod:`connector_bc.demos.recorder` for the alignment):

- ``observation.wrench`` / ``observation.images``: steps t-k+1 .. t, z-normalised with the
  training split's :class:`NormStats`. Entries before the episode start (t-k+1 < 0) are set to
  **zero after normalisation** (the paper's w_{t<0} = 0, I_{t<0} = 0) and ``observation.mask`` is
  False there.
- ``action``: ``action[t .. t+h-1]`` of the store, i.e. the paper's ŵ_{t+1} .. ŵ_{t+h} (the store's
  action[t] is the target chosen after observing t).

**Episode end** (``SamplerConfig.episode_end``):
- ``"pad"`` (default): every t in 0..T-1 is a sample; actions past the end repeat the last action
  and ``action.mask`` is False there. The final approach and insertion (the last h-1 steps) stay in
  the training data, and a loss that honours the mask is exactly the paper's loss over real targets.
- ``"drop"``: only t with t+h <= T, so every target is real: the paper's sum over t = 1..T_m − h
  (T − h + 1 samples per episode with our index offset of one).

**Who acted** (``SamplerConfig.learn_from``; data/schema.py's ``data/actor``): demos are operator
steps throughout; an intervention episode (``connector-bc improve``) mixes the policy's steps and the
operator's corrections.
- ``"all"`` (default): every step is a sample. ``operator_weight`` makes a sample at an operator
  step of an intervention episode that many times likelier to be drawn than any other
  (``sample_weights``; None = balanced: those samples together weigh as much as all others, as in
  Intervention Weighted Regression, Mandlekar et al. 2020). 1 = no weighting.
- ``"operator"`` (HG-DAgger, Kelly et al. 2019): only operator steps are samples, and targets of
  the horizon that fall on policy steps are masked (``action.mask`` False): the policy learns only
  the operator's labels, from the states its own mistakes led to.

**The policy's own rollouts** (source ``policy`` in the training split; ``connector-bc improve
--gate none``): samples for a pose head's hindsight labels only (``hindsight``), never action
labels: ``action.mask`` is False throughout, because the policy's own actions are what BC is to
improve on, not a teacher's. Without ``hindsight`` they are no samples at all, and they never enter
the normalisation statistics (those stay the demos').

``max_episodes`` counts the episodes that are not interventions or rollouts; every intervention
and rollout episode of the split is used.

**Extra inputs** (``SamplerConfig.inputs``, data/inputs.py): ``motion`` and ``oracle`` are appended
to ``observation.wrench`` as further channels, (k, 6 + extra_dim); the oracle's noise is drawn
per sample from ``default_rng([seed, epoch, index, 1])``, in the validation split too.

Augmentation (training split only, see :mod:`.augment`) draws from
``default_rng([seed, epoch, index])``: call :meth:`DemoDataset.set_epoch` once per epoch.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import torch

from connector_bc.data import keys
from connector_bc.data import inputs as extra_inputs
from connector_bc.data.augment import AugmentConfig, augment_history
from connector_bc.data.schema import OPERATOR
from connector_bc.data.normalization import NormStats, compute_stats
from connector_bc.data.store import DemoStore


@dataclass(frozen=True)
class SamplerConfig:
    history: int = 10
    """k: observations per sample (1 = the current step only)."""
    horizon: int = 10
    """h: target wrenches per sample."""
    episode_end: Literal["pad", "drop"] = "pad"
    """How samples near an episode's end are built (module docstring)."""
    max_episodes: int | None = None
    """Use only the first m episodes of the split (the number-of-demos study); None = all."""
    augment: AugmentConfig = field(default_factory=AugmentConfig)
    in_memory: bool | None = None
    """Load the whole store into RAM; None = when it fits in max_memory_bytes."""
    max_memory_bytes: int = 4 << 30
    seed: int = 0
    std_floor: float = 1e-6
    """Lower bound of every normalisation std (a constant channel would otherwise divide by 0)."""
    learn_from: Literal["all", "operator"] = "all"
    """Which steps are samples and targets (module docstring, "Who acted")."""
    operator_weight: float | None = 1.0
    """With ``learn_from="all"``: the sampling weight of operator steps of intervention episodes
    (None = balanced against all other samples; 1 = no weighting)."""
    inputs: tuple[str, ...] = extra_inputs.PAPER_INPUTS
    """The policy's inputs (data/inputs.py); extras are appended to the wrench channels."""
    oracle_noise: tuple[float, float] = (0.0, 0.0)
    """With the ``oracle`` input: per-step Gaussian σ of its (dx, dy) in mm and of its yaw in deg."""
    hindsight: bool = False
    """Add each sample's hindsight pose label (data/hindsight.py) under ``pose`` / ``pose.mask``: the
    target of a pose head (policy/pose_head.py); the policy's inputs do not change."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "inputs", extra_inputs.parse_inputs(self.inputs))
        object.__setattr__(self, "oracle_noise", extra_inputs.check_oracle_noise(self.oracle_noise))
        if self.history < 1 or self.horizon < 1:
            raise ValueError(f"history (k) and horizon (h) must be >= 1, got {self.history}, {self.horizon}")
        if self.episode_end not in ("pad", "drop"):
            raise ValueError(f"episode_end must be 'pad' or 'drop', got {self.episode_end!r}")
        if self.max_episodes is not None and self.max_episodes < 1:
            raise ValueError(f"max_episodes must be >= 1 or None, got {self.max_episodes}")
        if self.learn_from not in ("all", "operator"):
            raise ValueError(f"learn_from must be 'all' or 'operator', got {self.learn_from!r}")
        if self.operator_weight is not None and not self.operator_weight > 0:
            raise ValueError(f"operator_weight must be > 0 or None, got {self.operator_weight}")


class _Arrays:
    """Per-step data of the committed episodes: numpy in RAM, or zarr read per window."""

    def __init__(self, store: DemoStore, names: tuple[str, ...], in_memory: bool) -> None:
        self.in_memory = in_memory
        self._data = {n: self._load(store, n) if in_memory else store.array(f"data/{n}") for n in names}

    @staticmethod
    def _load(store: DemoStore, name: str) -> np.ndarray:
        from connector_bc.data.integrity import first_line
        from connector_bc.data.store import StoreError

        try:
            return store.step_data(name)
        except Exception as exc:  # noqa: BLE001 - a damaged chunk: name the array, not a codec's traceback
            raise StoreError(f"{store.path}/data/{name}: unreadable ({first_line(exc)}); run `connector-bc dataset "
                             f"validate --deep {store.path}`") from exc

    def window(self, name: str, idx: np.ndarray) -> np.ndarray:
        arr = self._data[name]
        if self.in_memory:
            return arr[idx]
        lo, hi = int(idx.min()), int(idx.max()) + 1
        return np.asarray(arr[lo:hi])[idx - lo]


class DemoDataset(torch.utils.data.Dataset):
    """Samples of one split of a store. Normalisation stats come from the training split
    (``stats`` from a training dataset can be passed to a validation dataset)."""

    def __init__(
        self,
        store: DemoStore | str | Path,
        split: Literal["train", "val"] = "train",
        config: SamplerConfig = SamplerConfig(),
        stats: NormStats | None = None,
    ) -> None:
        self.store = store if isinstance(store, DemoStore) else DemoStore.open(store, mode="r")
        self.split = split
        self.config = config
        self.epoch = 0
        self.episodes = self._select(split)
        if len(self.episodes) == 0:
            raise ValueError(f"{self.store.path}: no {split!r} episodes")
        h, w = self.store.image_size
        in_memory = config.in_memory
        if in_memory is None:
            in_memory = self.store.n_steps * (h * w + 4 * 6) <= config.max_memory_bytes
        self._extras = extra_inputs.extras(config.inputs)
        columns = tuple(dict.fromkeys(extra_inputs.STORE_COLUMN[n] for n in self._extras))
        if config.hindsight and "tcp_pose" not in columns:
            columns = (*columns, "tcp_pose")
        for column in columns:
            self._check_column(column)
        self._arrays = _Arrays(self.store, ("image", "wrench", "action", *columns), in_memory)
        self._pose_labels = self._hindsight_labels() if config.hindsight else None
        self._operator = self.store.actors() == OPERATOR  # (T_total,) bool
        self._rollout_steps = self._rollout_step_mask()  # (T_total,) bool: pose-label-only steps
        self.stats = stats if stats is not None else self._train_stats()
        self._index = self._build_index()  # (n, 3): global start of the episode, T, t
        if len(self._index) == 0:
            raise ValueError(f"{self.store.path}: no {split!r} samples (learn_from={config.learn_from!r})")
        self.sample_weights = self._sample_weights()
        self.frame_features: np.ndarray | None = None

    def use_frame_features(self, features: np.ndarray) -> None:
        """Serve ``features`` (T_total + 1, F), a frozen backbone's features of every step's
        normalised frame and, last, of the zero frame (a missing history step), in place of the
        images (training/feature_cache.py); they are computed once, so never augmented."""
        if len(features) != self.store.n_steps + 1:
            raise ValueError(f"{self.store.path}: {len(features)} cached frame features, expected "
                             f"{self.store.n_steps + 1} (its {self.store.n_steps} steps and the zero frame)")
        self.frame_features = features

    def _hindsight_labels(self) -> tuple[np.ndarray, np.ndarray]:
        """(T_total, 3) labels and (T_total,) valid of every step (data/hindsight.py)."""
        from connector_bc.data.hindsight import store_labels

        success = self.store.episodes_table()["success"].astype(bool)
        found = self.store.step_data("socket_pose") if self.store.has_column("socket_pose") else None
        return store_labels(self.store.step_data("tcp_pose"), self.store.episode_ends, success, found)

    def _check_column(self, column: str) -> None:
        """An extra input needs its column, recorded in every step of the split."""
        if not self.store.has_column(column):
            raise ValueError(f"{self.store.path}: no data/{column}, which {self._reader(column)} reads; the store "
                             "was made before it existed: collect it again")
        values = self.store.step_data(column)
        steps = np.concatenate([np.arange(self.store.episode_slice(int(e)).start, self.store.episode_slice(int(e)).stop)
                                for e in self.episodes])
        if np.isnan(values[steps]).any():
            raise ValueError(f"{self.store.path}: data/{column} is NaN in some {self.split!r} steps (a writer that "
                             f"did not record it); {self._reader(column)} needs it")

    def _reader(self, column: str) -> str:
        """The flag that needs ``column``, for an error."""
        if any(extra_inputs.STORE_COLUMN[n] == column for n in self._extras):
            return f"--inputs {','.join(self.config.inputs)}"
        return "--pose-head (its hindsight labels)"

    def _select(self, split: str) -> np.ndarray:
        episodes = self.store.split_indices(split)
        if not self.config.hindsight:  # a rollout's only use is its pose label
            episodes = episodes[~self._rollouts()[episodes]]
        m = self.config.max_episodes
        if m is None:
            return episodes
        added = (self._interventions() | self._rollouts())[episodes]
        return np.sort(np.concatenate([episodes[~added][:m], episodes[added]]))

    @functools.cached_property
    def _sources(self) -> np.ndarray:
        """(E,) str: who acted in each episode of the store, read once (the store is not written
        while a dataset reads it)."""
        return self.store.episodes_table()["source"].astype(str)

    def _interventions(self) -> np.ndarray:
        """(E,) bool: which episodes of the store are interventions."""
        return self._sources == "intervention"

    def _rollouts(self) -> np.ndarray:
        """(E,) bool: which episodes of the store are the policy's own rollouts (module docstring)."""
        return self._sources == "policy"

    def _rollout_step_mask(self) -> np.ndarray:
        return np.repeat(self._rollouts(), self.store.episode_lengths)  # as store.actors() spreads sources

    def _sample_weights(self) -> np.ndarray | None:
        """(n,) float64 sampling weights, or None for uniform (module docstring, "Who acted")."""
        if self.config.learn_from != "all" or self.config.operator_weight == 1.0:
            return None
        steps = self._index[:, 0] + self._index[:, 2]
        episode = np.searchsorted(self.store.episode_ends, steps, side="right")
        corrected = self._operator[steps] & self._interventions()[episode]
        if not corrected.any() or corrected.all():
            return None
        w = self.config.operator_weight
        if w is None:  # balanced: the corrections weigh as much as all other samples together
            w = float((~corrected).sum()) / float(corrected.sum())
        return np.where(corrected, w, 1.0)

    def _train_stats(self) -> NormStats:
        train = self.episodes if self.split == "train" else self._select("train")
        train = train[~self._rollouts()[train]]  # the demos' statistics, with or without rollouts
        if len(train) == 0:
            raise ValueError(f"{self.store.path}: no training episodes to compute normalisation statistics from")
        return compute_stats(self._per_episode("wrench", train), self._per_episode("image", train), self.config.std_floor)

    def _per_episode(self, name: str, episodes: np.ndarray):
        """``name``'s steps of each episode in ``episodes``, one array per episode."""
        for e in episodes:
            sl = self.store.episode_slice(int(e))
            yield self._arrays.window(name, np.arange(sl.start, sl.stop))

    def actions(self) -> np.ndarray:
        """(N, 6) float32: every step's action in this split's episodes (what a policy that
        standardises its targets fits its statistics on)."""
        return np.concatenate(list(self._per_episode("action", self.episodes))).astype(np.float32)

    def _build_index(self) -> np.ndarray:
        rows = []
        for e in self.episodes:
            sl = self.store.episode_slice(int(e))
            length = sl.stop - sl.start
            last = length - 1 if self.config.episode_end == "pad" else length - self.config.horizon
            t = np.arange(0, last + 1)
            if self.config.learn_from == "operator" and not self._rollout_steps[sl.start]:
                t = t[self._operator[sl.start + t]]
            rows.append(np.stack([np.full_like(t, sl.start), np.full_like(t, length), t], axis=1))
        return np.concatenate(rows) if rows else np.zeros((0, 3), np.int64)

    def _extra_channels(self, start: int, obs_idx: np.ndarray, index: int) -> np.ndarray:
        """(k, extra_dim) of the history steps ``obs_idx``; motion is relative to the episode's first step."""
        has = lambda name: name in self._extras  # noqa: E731
        tcp = self._arrays.window("tcp_pose", obs_idx) if has("motion") else None
        origin = self._arrays.window("tcp_pose", np.array([start]))[0] if has("motion") else None
        pose = self._arrays.window("privileged_pose", obs_idx) if has("oracle") else None
        rng = np.random.default_rng([self.config.seed, self.epoch, index, 1])
        return extra_inputs.extra_channels(self._extras, tcp_pose=tcp, origin=origin, relative_pose=pose,
                                           noise=self.config.oracle_noise, rng=rng)

    @property
    def augmenting(self) -> bool:
        """Augmentation is on only for the training split."""
        return self.split == "train" and self.config.augment.enabled

    @property
    def in_memory(self) -> bool:
        return self._arrays.in_memory

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self._index)

    def sample_location(self, index: int) -> tuple[int, int]:
        """(episode index in the store, t) of a sample."""
        start, _, t = self._index[index]
        return int(np.searchsorted(self.store.episode_ends, start, side="right")), int(t)

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        start, length, t = (int(v) for v in self._index[index])
        k, h = self.config.history, self.config.horizon
        rel = np.arange(t - k + 1, t + 1)
        obs_mask = rel >= 0
        obs_idx = start + np.maximum(rel, 0)
        rel_a = np.arange(t, t + h)
        act_mask = rel_a < length
        act_idx = start + np.minimum(rel_a, length - 1)  # past the end: repeat the last action
        if self.config.learn_from == "operator":
            act_mask = act_mask & self._operator[act_idx]  # the policy's own steps are no labels
        if self._rollout_steps[start]:
            act_mask = np.zeros_like(act_mask)  # a rollout teaches the pose head only

        if self.frame_features is not None:  # (k, F); the last row is the zero frame's
            images = self.frame_features[np.where(obs_mask, obs_idx, len(self.frame_features) - 1)]
        else:
            images = self._frames(obs_idx, obs_mask, index)
        wrench = self.stats.normalize_wrench(self._arrays.window("wrench", obs_idx).astype(np.float32))  # (k, 6)
        if self._extras:
            wrench = np.concatenate([wrench, self._extra_channels(start, obs_idx, index)], axis=1)  # (k, 6 + d)
        wrench[~obs_mask] = 0.0
        action = self._arrays.window("action", act_idx).astype(np.float32)  # (h, 6)
        sample = {
            keys.OBS_IMAGES: torch.from_numpy(np.ascontiguousarray(images, np.float32)),
            keys.OBS_WRENCH: torch.from_numpy(np.ascontiguousarray(wrench, np.float32)),
            keys.OBS_MASK: torch.from_numpy(obs_mask),
            keys.ACTION: torch.from_numpy(action),
            keys.ACTION_MASK: torch.from_numpy(act_mask),
        }
        if self._pose_labels is not None:  # the current step's: what the camera shows now
            labels, valid = self._pose_labels
            sample[keys.POSE] = torch.from_numpy(labels[start + t].copy())
            sample[keys.POSE_MASK] = torch.tensor(bool(valid[start + t]))
        return sample

    def _frames(self, obs_idx: np.ndarray, obs_mask: np.ndarray, index: int) -> np.ndarray:
        """(k, H, W) normalised, augmented in the training split; a missing step is the zero frame."""
        images = self._arrays.window("image", obs_idx).astype(np.float32)
        if self.augmenting:
            rng = np.random.default_rng([self.config.seed, self.epoch, index])
            images = augment_history(images, obs_mask, rng, self.config.augment)
        images = self.stats.normalize_image(images, out=images)
        images[~obs_mask] = 0.0
        return images
