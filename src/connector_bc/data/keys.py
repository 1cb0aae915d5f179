"""Batch keys shared by the sampler and the policy (docs/ARCHITECTURE.md)."""

OBS_IMAGES = "observation.images"  # (B, k, H, W) float32, z-normalised
OBS_WRENCH = "observation.wrench"  # (B, k, 6) float32, z-normalised per dimension
OBS_MASK = "observation.mask"  # (B, k) bool, True where the history entry is real
ACTION = "action"  # (B, h, 6) float32 in [-1, 1]
ACTION_MASK = "action.mask"  # (B, h) bool, True where the action is real (not end padding)
POSE = "pose"  # (B, 3) float32: the hindsight pose label of the current step, mm / mm / deg (data/hindsight.py)
POSE_MASK = "pose.mask"  # (B,) bool, True where the label is real (a successful episode)
