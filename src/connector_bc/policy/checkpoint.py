"""Policy checkpoints: a directory with ``config.json`` and ``model.safetensors``.

``config.json`` holds ``format_version``, the full :class:`PolicyConfig` (its ``kind`` picks the
network class: bc, act or diffusion; a bc config has no ``kind`` key), the normalisation
statistics and the SHA-256 of the weights file. ``model.safetensors`` holds the network's state
dict, buffers included (the ROCKET kernels). Loading never unpickles. It refuses, with a
:class:`CheckpointError` that names the problem:

- a missing or unparsable file, a weights file whose hash does not match (corruption);
- a format version, config key or value the code does not know;
- a missing or unexpected tensor, or a tensor whose shape or dtype differs from the network the
  config builds (``key: expected (..), found (..)``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import typing
from pathlib import Path

import torch

from connector_bc.policy.model import PolicyConfig, PolicyNetwork, build_network

FORMAT_VERSION = 1
CONFIG_FILE = "config.json"
WEIGHTS_FILE = "model.safetensors"


class CheckpointError(ValueError):
    """A checkpoint that cannot be loaded by this code."""


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def save_checkpoint(directory: str | Path, config: PolicyConfig, stats: dict, network: PolicyNetwork) -> Path:
    """Write ``config.json`` + ``model.safetensors`` into ``directory`` (created); returns it."""
    from safetensors.torch import save_file

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    tensors = {k: v.detach().cpu().contiguous() for k, v in network.state_dict().items()}
    weights = directory / WEIGHTS_FILE
    save_file(tensors, str(weights), metadata={"format_version": str(FORMAT_VERSION)})
    doc = {
        "format_version": FORMAT_VERSION,
        "config": config.to_dict(),
        "normalization": stats,
        "weights_sha256": file_sha256(weights),
    }
    (directory / CONFIG_FILE).write_text(json.dumps(doc, indent=2) + "\n")
    return directory


def _from_dict(cls: type, data: object, where: str):
    """Strictly rebuild dataclass ``cls`` from JSON: unknown or missing keys are errors."""
    if not isinstance(data, dict):
        raise CheckpointError(f"{where or 'config'}: expected an object, found {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    missing = sorted(set(fields) - set(data) - set(getattr(cls, "OPTIONAL_KEYS", ())))
    if unknown:
        raise CheckpointError(f"config key '{where}{unknown[0]}' is unknown to this code; known: {', '.join(fields)}")
    if missing:
        raise CheckpointError(f"config key '{where}{missing[0]}' is missing from the checkpoint")
    kwargs = {}
    for name in fields:
        if name not in data:  # an optional key (PolicyConfig.OPTIONAL_KEYS): the field's default
            continue
        hint, value = hints[name], data[name]
        if dataclasses.is_dataclass(hint):
            kwargs[name] = _from_dict(hint, value, f"{where}{name}.")
        elif typing.get_origin(hint) is tuple and isinstance(value, list):
            kwargs[name] = tuple(value)
        else:
            kwargs[name] = value
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as err:
        raise CheckpointError(f"config {where or 'root'} is invalid for this code: {err}") from err


def config_from_dict(data: dict) -> PolicyConfig:
    return _from_dict(PolicyConfig, data, "")


def dataclass_from_dict(cls: type, data: object, where: str = ""):
    """Strictly rebuild any config dataclass from JSON, as a checkpoint's config is rebuilt: an
    unknown or missing key, or a value ``__post_init__`` refuses, is a :class:`CheckpointError`
    naming ``where`` + the key (e.g. ``config.scale``)."""
    return _from_dict(cls, data, where)


def read_config_doc(directory: str | Path, what: str = "a checkpoint") -> tuple[Path, Path, object]:
    """(the config.json path, the weights path, config.json parsed) of a checkpoint-like directory
    (``what``: how a missing file names it); a missing file or invalid JSON is a CheckpointError."""
    directory = Path(directory)
    config_path, weights = directory / CONFIG_FILE, directory / WEIGHTS_FILE
    for path in (config_path, weights):
        if not path.is_file():
            raise CheckpointError(f"{path} not found: {what} is a directory with {CONFIG_FILE} and {WEIGHTS_FILE}")
    try:
        return config_path, weights, json.loads(config_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise CheckpointError(f"{config_path} is corrupted (not valid JSON: {err})") from err


def load_weights(weights: Path, sha256: object) -> dict[str, torch.Tensor]:
    """The tensors of a weights file whose SHA-256 must be ``sha256`` (what config.json records)."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    if file_sha256(weights) != sha256:
        raise CheckpointError(f"{weights} is corrupted: its SHA-256 does not match {CONFIG_FILE}")
    try:
        return load_file(str(weights))
    except (SafetensorError, OSError, ValueError) as err:
        raise CheckpointError(f"{weights} is corrupted or not a safetensors file: {err}") from err


def read_checkpoint(directory: str | Path) -> tuple[PolicyConfig, dict, dict[str, torch.Tensor]]:
    """Read and validate a checkpoint: (config, normalisation stats dict, tensors)."""
    config_path, weights, doc = read_config_doc(directory)
    if not isinstance(doc, dict) or doc.get("format_version") != FORMAT_VERSION:
        found = doc.get("format_version") if isinstance(doc, dict) else None
        raise CheckpointError(f"{config_path}: format_version {found!r}, this code reads {FORMAT_VERSION}")
    for key in ("config", "normalization", "weights_sha256"):
        if key not in doc:
            raise CheckpointError(f"{config_path}: key {key!r} is missing")
    config = config_from_dict(doc["config"])
    return config, doc["normalization"], load_weights(weights, doc["weights_sha256"])


def check_state_dict(network: PolicyNetwork, tensors: dict[str, torch.Tensor]) -> None:
    """Raise :class:`CheckpointError` naming the first key, shape or dtype that does not match."""
    expected = network.state_dict()
    missing = [k for k in expected if k not in tensors]
    unexpected = [k for k in tensors if k not in expected]
    if missing:
        raise CheckpointError(f"tensor {missing[0]!r} expected by the config's network is missing ({len(missing)} missing)")
    if unexpected:
        raise CheckpointError(f"tensor {unexpected[0]!r} is not in the config's network ({len(unexpected)} unexpected)")
    for key, want in expected.items():
        got = tensors[key]
        if tuple(got.shape) != tuple(want.shape):
            raise CheckpointError(f"tensor {key!r}: expected shape {tuple(want.shape)}, found {tuple(got.shape)}")
        if got.dtype != want.dtype:
            raise CheckpointError(f"tensor {key!r}: expected dtype {want.dtype}, found {got.dtype}")


def load_tensors(module: torch.nn.Module, tensors: typing.Mapping[str, torch.Tensor], strict: bool = True) -> None:
    """``module.load_state_dict(tensors)`` for tensors read from a safetensors file. Such a file holds
    no module versions (``state_dict()._metadata``), and torchvision's MNASNet refuses a state dict
    without its version ("version should be set to 1 or 2 instead of None"). The weights were saved
    by this code's modules, so the module's own versions go with them."""
    own = module.state_dict()
    state = type(own)(tensors)  # an OrderedDict, which can carry _metadata
    state._metadata = own._metadata  # type: ignore[attr-defined]
    module.load_state_dict(state, strict=strict)


def load_network(directory: str | Path) -> tuple[PolicyConfig, dict, torch.nn.Module]:
    """Rebuild the network from the checkpoint alone (no pretrained download) and load its weights."""
    config, stats, tensors = read_checkpoint(directory)
    build_cfg = dataclasses.replace(config, vision=dataclasses.replace(config.vision, pretrained=None))
    network = build_network(build_cfg)
    network.config = config
    check_state_dict(network, tensors)
    load_tensors(network, tensors)
    return config, stats, network


def resolve_checkpoint(path: str | Path) -> Path:
    """A checkpoint directory from a checkpoint or a run directory.

    ``path`` itself if it holds ``config.json``, else the first of ``best/``, ``checkpoints/best/``,
    ``checkpoint/``, ``last/``, ``checkpoints/last/`` that does, else the only subdirectory that does.
    """
    path = Path(path)
    if (path / CONFIG_FILE).is_file():
        return path
    for sub in ("best", "checkpoints/best", "checkpoint", "last", "checkpoints/last"):
        if (path / sub / CONFIG_FILE).is_file():
            return path / sub
    found = sorted(p.parent for p in path.glob(f"**/{CONFIG_FILE}") if (p.parent / WEIGHTS_FILE).is_file())
    if len(found) == 1:
        return found[0]
    what = "several" if found else "no"
    raise CheckpointError(f"{path}: {what} checkpoints found ({CONFIG_FILE} + {WEIGHTS_FILE}); pass the checkpoint directory")


__all__ = [
    "CONFIG_FILE",
    "FORMAT_VERSION",
    "WEIGHTS_FILE",
    "CheckpointError",
    "check_state_dict",
    "config_from_dict",
    "dataclass_from_dict",
    "load_network",
    "load_weights",
    "read_config_doc",
    "read_checkpoint",
    "resolve_checkpoint",
    "save_checkpoint",
]
