"""Resumable training state without pickle: tensors in safetensors, the rest in JSON.

``OUT/last/`` holds the model, the Adam moments, torch's RNG state and the position in the data
order (epoch, batch). The data order of an epoch is a function of (seed, epoch), so a resumed run
continues with exactly the batches it would have seen.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load_file, save_file

from connector_bc.policy.checkpoint import CheckpointError, file_sha256, load_tensors

STATE_FILE = "state.json"
MODEL_FILE = "model.safetensors"
OPTIM_FILE = "optimizer.safetensors"


def _atomic_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=2))
    os.replace(tmp, path)


def save_state(directory: Path, model: torch.nn.Module, optimizer: torch.optim.Optimizer,
               progress: dict[str, Any]) -> None:
    """Write the tensors first and the JSON last, so a crash mid-save leaves the previous state."""
    directory.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    save_file(state, str(directory / (MODEL_FILE + ".tmp")))
    opt = optimizer.state_dict()
    tensors: dict[str, torch.Tensor] = {"torch_rng": torch.get_rng_state()}
    for index, slots in opt["state"].items():
        for name, value in slots.items():
            tensors[f"state.{index}.{name}"] = torch.as_tensor(value).detach().cpu().contiguous()
    save_file(tensors, str(directory / (OPTIM_FILE + ".tmp")))
    os.replace(directory / (MODEL_FILE + ".tmp"), directory / MODEL_FILE)
    os.replace(directory / (OPTIM_FILE + ".tmp"), directory / OPTIM_FILE)
    # the same integrity rule as best/ (policy/checkpoint.py): the JSON names the hash of each tensor file
    hashes = {MODEL_FILE: file_sha256(directory / MODEL_FILE), OPTIM_FILE: file_sha256(directory / OPTIM_FILE)}
    _atomic_json(directory / STATE_FILE, {**progress, "param_groups": opt["param_groups"], "sha256": hashes})


def load_state(directory: Path, model: torch.nn.Module, optimizer: torch.optim.Optimizer) -> dict[str, Any]:
    path = directory / STATE_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{directory}: no resumable state ({STATE_FILE}); train without --resume")
    progress = json.loads(path.read_text())
    for name, expected in progress.pop("sha256", {}).items():  # states from before hashes have none
        if file_sha256(directory / name) != expected:
            raise CheckpointError(f"{directory / name} is corrupted: its SHA-256 does not match {path}; "
                                  "resume is refused (train a new run, or restore the file)")
    load_tensors(model, load_file(str(directory / MODEL_FILE)))
    tensors = load_file(str(directory / OPTIM_FILE))
    torch.set_rng_state(tensors.pop("torch_rng"))
    slots: dict[int, dict[str, torch.Tensor]] = {}
    for key, value in tensors.items():
        _, index, name = key.split(".", 2)
        slots.setdefault(int(index), {})[name] = value
    optimizer.load_state_dict({"state": slots, "param_groups": progress.pop("param_groups")})
    return progress
