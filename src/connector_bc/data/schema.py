"""The layout of a demonstration store (zarr v3, Diffusion Policy's ReplayBuffer layout).

```
<store>/                          root attrs: format, format_version, image_size, control_hz, ...
  data/<key>                      per-step arrays, all episodes concatenated along axis 0
  data/actor          (T,) uint8  who acted at each step (format >= 3): ACTORS[code]
  meta/episode_ends   (E,) int64  end index (exclusive) of each episode; written LAST
  meta/episodes/<field> (E, ...)  per-episode metadata (EPISODE_FIELDS)
  meta/failed_attempts/<field>    one row per failed attempt (FAILED_FIELDS); `attempt` written last
  meta/start_poses/{train,val,test} (n, 4) float64   the planned start poses; attrs: planner config
```

An episode is committed when its end index is appended to ``meta/episode_ends``. Anything beyond
(data longer than ``episode_ends[-1]``, metadata rows beyond ``len(episode_ends)``) is the
uncommitted tail of an interrupted write: readers ignore it and a writer truncates it on open.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FORMAT = "connector_bc.demos"
FORMAT_VERSION = 3
"""2 adds ``meta/episodes/checksum`` (SHA-256 of the episode's per-step arrays, data/integrity.py).
3 adds ``data/actor`` (who acted at each step, ``ACTORS``) and ``meta/episodes/actor_checksum``
(its SHA-256, data/integrity.py; ``checksum`` still covers STEP_KEYS alone). An older store is read as it is (a missing actor column reads as
``default_actor(source)`` for every step: ``operator`` for demos, ``policy`` for run logs) and is
upgraded in place when opened for appending."""
MIN_FORMAT_VERSION = 1

# "test" and "policy" mark the episodes of a run log (`connector-bc robot run`): a policy's
# rollouts on test poses, stored in the same layout so that failures can be replayed
SPLITS = ("train", "val", "test")
POSE_SETS = ("train", "val", "test")
SOURCES = ("expert", "spacemouse", "keyboard", "policy", "intervention")
"""``intervention``: a rollout of a policy in which the operator took over at least once
(``connector-bc improve``, HG-DAgger); its ``data/actor`` says who drove each step, and its
``pose_index`` is -1 (a fresh start pose, not one of ``meta/start_poses``)."""

ACTORS = ("operator", "policy")
"""``data/actor`` codes: 0 = the operator (a person, a scripted demonstrator, the SpaceMouse),
1 = the policy."""
OPERATOR, POLICY = 0, 1
ACTOR_COLUMN = "actor"


def default_actor(source: str) -> int:
    """The actor of every step of an episode without an actor column (stores before format 3, or
    an episode added without one): the policy for a run log's rollouts, else the operator."""
    return POLICY if source == "policy" else OPERATOR


@dataclass(frozen=True)
class Column:
    """One array of the store: dtype and the shape after the leading (time or row) axis."""

    dtype: str
    trailing: tuple[int, ...] = ()
    doc: str = ""

    def np_dtype(self) -> np.dtype:
        return np.dtype(self.dtype) if self.dtype != "str" else np.dtypes.StringDType()


# Per-step keys. "image" trailing shape is (H, W), taken from the root attribute image_size.
IMAGE = (-1, -1)
STEP_KEYS: dict[str, Column] = {
    "wrench": Column("float32", (6,), "measured wrench (Fx,Fy,Fz,Tx,Ty,Tz), tool frame, N and N.m"),
    "image": Column("uint8", IMAGE, "grayscale camera image (H, W)"),
    "action": Column("float32", (6,), "target wrench chosen after observing this step, in [-1, 1]"),
    "time": Column("float64", (), "sim time of the observation, s"),
    "privileged_pose": Column("float32", (4,), "true (dx,dy,dz,dyaw) of the plug tip; analysis only"),
}

ACTOR = Column("uint8", (), "who chose this step's action: 0 operator, 1 policy (format >= 3)")

OPTIONAL_STEP_KEYS: dict[str, Column] = {
    "tcp_pose": Column("float32", (4,), "the robot's own (x, y, z, yaw) of the tip from forward kinematics, "
                       "world frame (info['tcp_pose']): proprioception, the own-motion input's source"),
    "socket_pose": Column("float32", (4,), "where a later insertion on the same placement found the socket: its "
                          "last TCP pose, world frame (`improve --gate none --recover spiral`); NaN: the "
                          "episode's own last pose, if it succeeded (data/hindsight.py)"),
}
"""Per-step keys a store may lack (stores made before they existed; writers that do not know them):
created in every new store, NaN where a writer gave none, never in the episode checksum (it
covers STEP_KEYS, so the checksums of older stores stay valid)."""

# Per-episode metadata, meta/episodes/<field>.
EPISODE_FIELDS: dict[str, Column] = {
    "connector": Column("str"),
    "setup": Column("str"),
    "source": Column("str", doc="expert | spacemouse | keyboard | policy | intervention"),
    "split": Column("str", doc="train | val"),
    "pose_index": Column("int64", doc="row of meta/start_poses/<split> this episode started from"),
    "start_pose": Column("float64", (4,), "(dx, dy, dz, dyaw), socket frame, m and rad"),
    "success": Column("bool"),
    "steps": Column("int64"),
    "seed": Column("int64", doc="controller seed of the recorded attempt"),
    "attempt": Column("int64", doc="0 for a first try; n after n failed attempts at this pose"),
    "checksum": Column("str", doc="SHA-256 of the episode's per-step arrays (format >= 2)"),
    "actor_checksum": Column("str", doc="SHA-256 of the episode's data/actor (format >= 3)"),
}
V2_EPISODE_FIELDS = {k: v for k, v in EPISODE_FIELDS.items() if k != "actor_checksum"}
V1_EPISODE_FIELDS = {k: v for k, v in V2_EPISODE_FIELDS.items() if k != "checksum"}


def episode_fields(version: int) -> dict[str, Column]:
    """The per-episode fields a store of ``version`` has."""
    return EPISODE_FIELDS if version >= 3 else V2_EPISODE_FIELDS if version >= 2 else V1_EPISODE_FIELDS

# Failed attempts, meta/failed_attempts/<field>. Never training data, always counted.
FAILED_FIELDS: dict[str, Column] = {
    "split": Column("str"),
    "pose_index": Column("int64"),
    "start_pose": Column("float64", (4,)),
    "failure": Column("str", doc="jammed | missed | timeout | force_limit | unknown"),
    "steps": Column("int64"),
    "seed": Column("int64"),
    "source": Column("str"),
    "attempt": Column("int64"),  # written last: the commit column of this table
}
FAILED_COMMIT = "attempt"

STEP_CHUNK = 4096  # time steps per chunk for the small per-step keys
META_CHUNK = 1024


def image_chunk_len(height: int, width: int, target_bytes: int = 3 << 20) -> int:
    """Frames per image chunk: a power of two in [32, 512] close to ``target_bytes`` per chunk.

    96x96 -> 256 frames (2.4 MB), 224x224 -> 64 frames (3.2 MB): a history window of k <= 32
    frames touches at most two chunks.
    """
    frames = max(1, target_bytes // max(1, height * width))
    return int(np.clip(2 ** int(np.round(np.log2(frames))), 32, 512))
