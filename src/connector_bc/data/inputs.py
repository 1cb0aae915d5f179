"""The policy's inputs (``train --inputs``): the paper's wrench and image, and low-dimensional
extras appended to the wrench history as further sensor channels (issue 36's error budget).

| name | dims | from (training: the store; rollout: the step's ``info``) | on a real UR | what |
|---|---|---|---|---|
| ``wrench`` | 6 | ``data/wrench``; ``obs["wrench"]`` | yes | the paper's F/T input (always on) |
| ``image`` | H x W | ``data/image``; ``obs["image"]`` | yes | the paper's camera input (always on) |
| ``motion`` | 4 | ``data/tcp_pose``; ``info["tcp_pose"]`` | yes: ur_rtde's TCP pose | the robot's own displacement since the episode's first step: (dx, dy, dz, dyaw) of the tip from forward kinematics, world frame. It says where the robot has been, never where the socket is |
| ``oracle`` | 3 | ``data/privileged_pose``; ``info["privileged"]["relative_pose"]`` | **no**: analysis only, `robot run` refuses it | the true (dx, dy, dyaw) of the plug in the socket frame, plus per-step Gaussian noise of ``oracle_noise`` = (σ mm, σ deg): an upper bound on what a perception module of that precision could give |

**Scales.** The extras enter the network divided by :data:`EXTRA_SCALE` (1 mm, 1°), not by
statistics of the training set: an oracle of zero noise and a spiral demonstrator's motion then
read in the same units in every store, and a checkpoint needs no new statistics. The tolerance
regions span a few mm and a few degrees, so the values stay within about ±10.

A history step before the episode's start is zero, as the wrench's is (data/dataset.py).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

PAPER_INPUTS: tuple[str, ...] = ("wrench", "image")
"""The paper's inputs; every policy has them."""
EXTRA_INPUTS: dict[str, int] = {"motion": 4, "oracle": 3}
"""Extra input -> its number of channels, in the order they are appended to the wrench."""
ON_ROBOT: dict[str, bool] = {"motion": True, "oracle": False}
"""Whether a real UR cell gives the quantity (`robot run` refuses the others)."""
EXTRA_SCALE = {"motion": np.array([1e-3, 1e-3, 1e-3, math.radians(1.0)]),
               "oracle": np.array([1e-3, 1e-3, math.radians(1.0)])}
"""What one unit of each channel is, m and rad (module docstring, "Scales")."""
ORACLE_CHANNELS = [0, 1, 3]
"""dx, dy, dyaw of privileged_pose (dx, dy, dz, dyaw)."""
STORE_COLUMN = {"motion": "tcp_pose", "oracle": "privileged_pose"}


def parse_inputs(value: str | Iterable[str]) -> tuple[str, ...]:
    """``"wrench,image,motion"`` (or a sequence) -> the canonical tuple: the paper's inputs first,
    then the extras in :data:`EXTRA_INPUTS` order. Refuses an unknown name or a missing paper input."""
    names = [v.strip() for v in (value.split(",") if isinstance(value, str) else value) if v.strip()]
    known = (*PAPER_INPUTS, *EXTRA_INPUTS)
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(f"--inputs {','.join(names)}: unknown input {unknown[0]!r}; known: {', '.join(known)}")
    missing = [n for n in PAPER_INPUTS if n not in names]
    if missing:
        raise ValueError(f"--inputs {','.join(names)}: {missing[0]} is missing; every policy reads "
                         f"{' and '.join(PAPER_INPUTS)} (extras: {', '.join(EXTRA_INPUTS)})")
    return (*PAPER_INPUTS, *(n for n in EXTRA_INPUTS if n in names))


def extras(inputs: Iterable[str]) -> tuple[str, ...]:
    return tuple(n for n in EXTRA_INPUTS if n in tuple(inputs))


def extra_dim(inputs: Iterable[str]) -> int:
    """Channels appended to the wrench's 6."""
    return sum(EXTRA_INPUTS[n] for n in extras(inputs))


def check_oracle_noise(noise: Iterable[float]) -> tuple[float, float]:
    noise = tuple(float(v) for v in noise)
    if len(noise) != 2 or min(noise) < 0 or not all(math.isfinite(v) for v in noise):
        raise ValueError(f"--oracle-noise {','.join(map(str, noise))}: expected two sigmas >= 0, mm and deg, e.g. 0.5,1")
    return noise  # type: ignore[return-value]


def motion_channels(tcp_pose: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """(..., 4) TCP poses and the episode's first one -> (..., 4) displacement in scale units."""
    d = np.asarray(tcp_pose, np.float64) - np.asarray(origin, np.float64)
    d[..., 3] = (d[..., 3] + math.pi) % (2 * math.pi) - math.pi  # a yaw difference, wrapped
    return d / EXTRA_SCALE["motion"]


def oracle_channels(relative_pose: np.ndarray, noise: tuple[float, float], rng: np.random.Generator) -> np.ndarray:
    """(..., 4) true relative poses -> (..., 3) (dx, dy, dyaw) with per-step noise, in scale units."""
    pose = np.asarray(relative_pose, np.float64)[..., ORACLE_CHANNELS]
    sigma = np.array([noise[0] * 1e-3, noise[0] * 1e-3, math.radians(noise[1])])
    if sigma.any():
        pose = pose + rng.normal(size=pose.shape) * sigma
    return pose / EXTRA_SCALE["oracle"]


def extra_channels(inputs: Iterable[str], *, tcp_pose: np.ndarray | None, origin: np.ndarray | None,
                   relative_pose: np.ndarray | None, noise: tuple[float, float],
                   rng: np.random.Generator) -> np.ndarray:
    """The extras of ``inputs`` for (..., ) steps, concatenated: (..., extra_dim) float32."""
    parts = []
    for name in extras(inputs):
        if name == "motion":
            parts.append(motion_channels(tcp_pose, origin))
        else:
            parts.append(oracle_channels(relative_pose, noise, rng))
    lead = np.shape(tcp_pose if tcp_pose is not None else relative_pose)[:-1] if parts else ()
    return (np.concatenate(parts, axis=-1) if parts else np.zeros((*lead, 0))).astype(np.float32)


def from_info(inputs: Iterable[str], info: dict | None, where: str) -> dict[str, np.ndarray | None]:
    """The raw quantities the extras need from one step's ``info`` (the twin's or the UR's)."""
    names = extras(inputs)
    out: dict[str, np.ndarray | None] = {"tcp_pose": None, "relative_pose": None}
    if not names:
        return out
    info = info or {}
    if "motion" in names:
        if info.get("tcp_pose") is None:
            raise ValueError(f"{where}: the policy reads its own motion, but the step's info has no 'tcp_pose'")
        out["tcp_pose"] = np.asarray(info["tcp_pose"], np.float64).reshape(-1)[:4]
    if "oracle" in names:
        pose = (info.get("privileged") or {}).get("relative_pose")
        if pose is None:
            raise ValueError(f"{where}: the policy reads the oracle pose, which only the twin gives "
                             "(info['privileged']['relative_pose']); it is for analysis, never for a robot")
        out["relative_pose"] = np.asarray(pose, np.float64).reshape(4)
    return out


__all__ = ["EXTRA_INPUTS", "EXTRA_SCALE", "ON_ROBOT", "PAPER_INPUTS", "STORE_COLUMN", "check_oracle_noise",
           "extra_channels", "extra_dim", "extras", "from_info", "motion_channels", "oracle_channels", "parse_inputs"]
