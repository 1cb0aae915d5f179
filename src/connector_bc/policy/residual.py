"""The residual policy: a small MLP that adds a bounded correction to a frozen BC policy's action.

Its observation (:class:`ResidualInputs`) is built from the BC policy's own inputs only, the
camera image and the measured wrench of ``obs``, never from ``info`` (whose ``privileged`` entry
holds the true socket pose): the residual runs on the robot as it is. PPO's critic sees the same
vector (a symmetric actor-critic; no privileged state anywhere in the networks).

| slice | key | size | what |
|---|---|---|---|
| ``[0, F)`` | ``features`` | F | x, the BC network's feature vector of this step (``forward_with_features``: bc and diffusion the concatenated vision and sensor features, act the wrench and mean image tokens) |
| ``[F, F + 6)`` | ``bc_action`` | 6 | the BC action a_bc of this step (the first action of its chunk, clipped to [-1, 1]) |
| ``[F + 6, F + 12)`` | ``wrench`` | 6 | the current measured (noisy) wrench, z-normalised with the BC run's statistics |

The action: ``Δa = scale * clip(u, -1, 1)`` for the network's output u (6,), so ``|Δa| <= scale``
per axis, in the normalised units of the env's action (``scale = 0.1`` is 1 N of lateral or axial
force, 0.1 N·m of torque). Clipping, not tanh: SB3's PPO samples an unbounded Gaussian and clips
it to the action space before the env sees it, so the bound is where PPO already puts it. The
executed action is ``a_bc + Δa``, clamped by the run loop (``rollout.run_episode``: ±``action_limit``)
like any other action; the training env applies the same clamp.

Saved as a directory (default ``RUN/residual/``) with ``config.json`` (this module's
:class:`ResidualConfig`, the SHA-256 of the BC weights it was trained on, the twin it was trained
in, the training settings and the SHA-256 of the weights) and ``model.safetensors`` (the SB3
``ActorCriticPolicy``'s state dict: actor, critic and log std). Loading rebuilds the network from
the config and never unpickles; a residual is refused for a BC checkpoint other than its own.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from connector_bc.policy.model import ACTION_DIM, WRENCH_DIM

FORMAT_VERSION = 1
RESIDUAL_DIR = "residual"
"""Where ``finetune-rl`` writes a run's residual, and where ``evaluate --residual auto`` looks."""
RESIDUAL_CHOICES = ("auto", "none")
"""``--residual``: auto (RUN/residual when the run has one), none (BC alone), or a PATH."""


def observation_layout(feature_dim: int) -> dict[str, slice]:
    """The residual observation's parts (module docstring): key -> slice of the flat vector."""
    f = feature_dim
    return {"features": slice(0, f), "bc_action": slice(f, f + ACTION_DIM),
            "wrench": slice(f + ACTION_DIM, f + ACTION_DIM + WRENCH_DIM)}


@dataclass
class ResidualConfig:
    """Everything needed to rebuild a residual network, and its bound."""

    feature_dim: int
    """F: the size of the BC network's feature vector (taken from the BC run)."""
    scale: float = 0.1
    """The bound of the correction per axis, normalised action units: |Δa| <= scale."""
    hidden: tuple[int, ...] = (256, 256)
    """Hidden layers of the actor and of the critic (each its own MLP, tanh)."""
    log_std_init: float = -1.0
    """Initial log std of PPO's Gaussian (exp(-1) = 0.37 before the scale: a quiet start)."""

    def __post_init__(self) -> None:
        self.hidden = tuple(int(v) for v in self.hidden)
        if not 0.0 < self.scale <= 1.0:
            raise ValueError(f"ResidualConfig.scale = {self.scale}: must be in (0, 1] (normalised action units)")
        if self.feature_dim < 1:
            raise ValueError(f"ResidualConfig.feature_dim = {self.feature_dim}: must be >= 1")
        if not self.hidden or min(self.hidden) < 1:
            raise ValueError(f"ResidualConfig.hidden = {self.hidden}: needs at least one layer, each >= 1")

    @property
    def obs_dim(self) -> int:
        return self.feature_dim + ACTION_DIM + WRENCH_DIM

    def correction(self, action: np.ndarray) -> np.ndarray:
        """Δa = scale * clip(action, -1, 1): (6,) or (N, 6) float32."""
        return (self.scale * np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)).astype(np.float32)

    def spaces(self):
        """(observation space, action space) of the residual env and network."""
        from gymnasium import spaces

        return (spaces.Box(-np.inf, np.inf, (self.obs_dim,), np.float32),
                spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32))

    def policy_kwargs(self) -> dict[str, Any]:
        """The ``policy_kwargs`` of SB3's MlpPolicy (ActorCriticPolicy) for this config."""
        from torch import nn

        return {"net_arch": {"pi": list(self.hidden), "vf": list(self.hidden)}, "activation_fn": nn.Tanh,
                "log_std_init": self.log_std_init}


def build_network(config: ResidualConfig):
    """SB3's ActorCriticPolicy for ``config``, freshly initialised (PPO builds the same one)."""
    from stable_baselines3.common.policies import ActorCriticPolicy

    obs_space, act_space = config.spaces()
    return ActorCriticPolicy(obs_space, act_space, lambda _: 0.0, **config.policy_kwargs())


class ResidualInputs:
    """The residual's observation from ``obs`` alone (module docstring), stepping the frozen BC
    policy once: ``inputs(obs) -> (o (F + 12,), a_bc (6,))``. ``info`` is not an argument: nothing
    privileged can reach the residual."""

    def __init__(self, bc) -> None:
        self.bc = bc
        self.feature_dim = int(bc.network.feature_dim)
        self.layout = observation_layout(self.feature_dim)

    def reset(self) -> None:
        self.bc.reset()

    def observe(self, obs: dict, info: dict | None = None) -> None:
        self.bc.observe(obs, info)

    def __call__(self, obs: dict) -> tuple[np.ndarray, np.ndarray]:
        from connector_bc.policy.runtime import clip_finite

        self.bc.observe(obs)
        chunk, features = self.bc.plan_with_features()  # (h, 6), (F,): one forward pass
        bc_action = clip_finite(chunk[0])
        wrench = self.bc.normalize_wrench(np.asarray(obs["wrench"], np.float32)).cpu().numpy()
        return np.concatenate([features, bc_action, wrench]).astype(np.float32), bc_action


class ResidualPolicy:
    """A trained residual: config + SB3 network; ``correction(o) -> Δa`` (deterministic: the mean)."""

    def __init__(self, config: ResidualConfig, network=None, meta: dict[str, Any] | None = None) -> None:
        self.config = config
        self.network = network if network is not None else build_network(config)
        self.network.set_training_mode(False)
        self.meta = meta or {}
        """What config.json records beside the config: ``base``, ``twin``, ``training``."""

    def correction(self, observation: np.ndarray) -> np.ndarray:
        """Δa (6,) float32 for one observation (F + 12,), or (N, 6) for (N, F + 12)."""
        action, _ = self.network.predict(np.asarray(observation, np.float32), deterministic=True)
        return self.config.correction(action)

    def save(self, directory: str | Path) -> Path:
        return save_residual(directory, self.config, self.network, self.meta)

    @classmethod
    def load(cls, directory: str | Path) -> ResidualPolicy:
        return load_residual(directory)


class ResidualController:
    """BC + residual as one Controller for ``rollout.run_episode``: ``a_bc + Δa``, which the run
    loop clamps (and stops when non-finite) like any action. ``config`` is the BC's PolicyConfig."""

    def __init__(self, bc, residual: ResidualPolicy) -> None:
        if residual.config.feature_dim != bc.network.feature_dim:
            raise ValueError(f"residual feature_dim {residual.config.feature_dim} != the BC network's "
                             f"{bc.network.feature_dim}")
        self.inputs = ResidualInputs(bc)
        self.residual = residual
        self.config = bc.config

    def reset(self) -> None:
        self.inputs.reset()

    def observe(self, obs: dict, info: dict | None = None) -> None:
        """Append to the BC history without acting (policy/latency.py and warm-up checks use it)."""
        self.inputs.observe(obs, info)

    def select_action(self, obs: dict, info: dict | None = None) -> np.ndarray:
        observation, bc_action = self.inputs(obs)  # info is ignored: nothing privileged
        return bc_action + self.residual.correction(observation)


# ---------------------------------------------------------------------- persistence


def save_residual(directory: str | Path, config: ResidualConfig, network, meta: dict[str, Any]) -> Path:
    """``config.json`` + ``model.safetensors`` into ``directory`` (created); the JSON is written last."""
    from safetensors.torch import save_file

    from connector_bc.policy.checkpoint import CONFIG_FILE, WEIGHTS_FILE, file_sha256

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    tensors = {k: v.detach().cpu().contiguous() for k, v in network.state_dict().items()}
    weights = directory / WEIGHTS_FILE
    save_file(tensors, str(weights), metadata={"format_version": str(FORMAT_VERSION), "kind": "residual"})
    doc = {"format_version": FORMAT_VERSION, "kind": "residual", "config": asdict(config), **meta,
           "weights_sha256": file_sha256(weights)}
    tmp = directory / (CONFIG_FILE + ".tmp")
    tmp.write_text(json.dumps(doc, indent=2) + "\n")
    tmp.replace(directory / CONFIG_FILE)
    return directory


def load_residual(directory: str | Path) -> ResidualPolicy:
    """Rebuild the network from ``config.json`` and load ``model.safetensors`` (no pickle)."""
    from connector_bc.policy.checkpoint import (CheckpointError, check_state_dict, dataclass_from_dict, load_tensors, load_weights,
                                                read_config_doc)

    config_path, weights, doc = read_config_doc(directory, "a residual")
    if not isinstance(doc, dict) or doc.get("kind") != "residual":
        raise CheckpointError(f"{config_path}: kind = {doc.get('kind') if isinstance(doc, dict) else None!r}, "
                              "expected 'residual' (is this a BC checkpoint?)")
    if doc.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(f"{config_path}: format_version {doc.get('format_version')!r}, this code reads "
                              f"{FORMAT_VERSION}")
    try:
        config = dataclass_from_dict(ResidualConfig, doc.get("config"))
    except CheckpointError as err:
        raise CheckpointError(f"{config_path}: {err}") from None
    tensors = load_weights(weights, doc.get("weights_sha256"))
    network = build_network(config)
    try:
        check_state_dict(network, tensors)
    except CheckpointError as err:
        raise CheckpointError(f"{weights}: {err}") from None
    load_tensors(network, tensors)
    meta = {k: doc[k] for k in ("base", "twin", "training") if k in doc}
    return ResidualPolicy(config, network, meta)


def bc_weights_sha256(run: str | Path) -> tuple[Path, str]:
    """(the BC checkpoint directory of ``run``, the SHA-256 of its weights as its config.json records it)."""
    from connector_bc.policy.checkpoint import CONFIG_FILE, resolve_checkpoint

    checkpoint = resolve_checkpoint(run)
    return checkpoint, json.loads((checkpoint / CONFIG_FILE).read_text())["weights_sha256"]


def resolve_residual(run: str | Path, choice: str | None) -> Path | None:
    """The residual directory for ``--residual``: ``auto`` RUN/residual when it holds one (else
    None), ``none`` or None: None, anything else a PATH that must hold one."""
    from connector_bc.policy.checkpoint import CONFIG_FILE

    if choice is None or choice == "none":
        return None
    if choice == "auto":
        path = Path(run) / RESIDUAL_DIR
        return path if (path / CONFIG_FILE).is_file() else None
    path = Path(choice)
    if not (path / CONFIG_FILE).is_file():
        raise FileNotFoundError(f"--residual {choice}: no {CONFIG_FILE} there; pass a directory written by "
                                "`connector-bc finetune-rl`, or auto | none")
    return path


def load_for_run(run: str | Path, path: str | Path) -> ResidualPolicy:
    """The residual at ``path``, checked against the BC checkpoint of ``run`` it must sit on."""
    from connector_bc.policy.checkpoint import CONFIG_FILE, CheckpointError

    residual = load_residual(path)
    checkpoint, sha = bc_weights_sha256(run)
    trained_on = residual.meta.get("base", {}).get("weights_sha256")
    if trained_on != sha:
        raise CheckpointError(f"{Path(path) / CONFIG_FILE}: base.weights_sha256 = {str(trained_on)[:12]}, but the BC "
                              f"checkpoint {checkpoint} has {sha[:12]}: the residual was trained on another BC "
                              "policy; pass --residual none (or the residual of this run)")
    return residual


def run_controller(bc, run: str | Path, execution=None, path: str | Path | None = None):
    """The Controller of a trained run: the BC policy (with its ``execution`` mode), or with a
    residual directory ``path`` (:func:`resolve_residual`) BC + that residual."""
    from connector_bc.policy.execution import with_execution

    if path is None:
        return with_execution(bc, execution)
    if execution is not None and execution.mode != "receding":
        raise ValueError(f"--execute {execution.label()}: the residual {path} corrects the first action of each chunk "
                         "(--execute first); pass --execute first, or --residual none")
    return ResidualController(bc, load_for_run(run, path))


__all__ = ["RESIDUAL_CHOICES", "RESIDUAL_DIR", "ResidualConfig", "ResidualController", "ResidualInputs",
           "ResidualPolicy", "bc_weights_sha256", "build_network", "load_for_run", "load_residual",
           "observation_layout", "resolve_residual", "run_controller", "save_residual"]
