"""Hindsight pose labels: where the socket was, learned after the fact from the robot's own kinematics.

A real UR does not know where the socket is while it approaches, but after a successful insertion
it does: the plug then sits in the socket, so the demo's **last** TCP pose is the socket's pose (to
within the clearance). Every earlier step of that demo gets a label, the plug's offset from there:

    label_t = tcp_pose_t - tcp_pose_T    (dx, dy in mm; dyaw in deg, wrapped; world frame)

It is the quantity the error budget's ``oracle`` input gives exactly (data/inputs.py; issue 36's
oracle rows lift BC by 30-42 points), but every value comes from ``data/tcp_pose``, which ur_rtde
gives: a policy trained on it runs on a robot. The policy reads it only through a head that must
estimate it from the camera (policy/pose_head.py), never as an input.

Frames. The labels are in the world frame, the oracle's in the socket frame; they differ by the
socket's yaw tolerance (a few degrees), i.e. by ~5 % of an offset, which a learned estimate absorbs.

Only successful episodes are labelled: a failed or corrected-and-failed episode's last pose is not
the socket's (its mask is False). The exception is a failed rollout of the policy whose socket was
found afterwards (``data/socket_pose``, ``improve --gate none --recover spiral``): the robot backs
off and the spiral search inserts on the same placement, and its last TCP pose is the socket's, so
the failed rollout's frames are labelled from there. A real cell has that too: the socket does not
move between the two tries.
"""

from __future__ import annotations

import math

import numpy as np

POSE_DIM = 3
"""(dx, dy, dyaw)."""
UNITS = np.array([1e-3, 1e-3, math.radians(1.0)])
"""One unit of each label channel: mm, mm, deg (the oracle input's units, data/inputs.EXTRA_SCALE)."""


def episode_labels(tcp_pose: np.ndarray, socket: np.ndarray | None = None) -> np.ndarray:
    """(T, 4) TCP poses (x, y, z, yaw) of one successful episode -> (T, 3) float32 labels in mm, mm, deg;
    ``socket`` (4,): the socket's pose found by a later insertion, in place of the episode's last pose."""
    tcp = np.asarray(tcp_pose, np.float64)
    anchor = tcp[-1] if socket is None else np.asarray(socket, np.float64)
    d = tcp[:, [0, 1, 3]] - anchor[[0, 1, 3]]
    d[:, 2] = (d[:, 2] + math.pi) % (2 * math.pi) - math.pi  # a yaw difference, wrapped
    return (d / UNITS).astype(np.float32)


def store_labels(tcp_pose: np.ndarray, episode_ends: np.ndarray, success: np.ndarray,
                 socket_pose: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Labels of every committed step of a store: ((T_total, 3) float32, (T_total,) bool valid).
    ``tcp_pose`` (T_total, 4); ``episode_ends`` (E,) exclusive ends; ``success`` (E,) bool;
    ``socket_pose`` (T_total, 4) or None: a found socket (module docstring), NaN where none was."""
    labels = np.zeros((len(tcp_pose), POSE_DIM), np.float32)
    valid = np.zeros(len(tcp_pose), bool)
    start = 0
    for end, ok in zip(np.asarray(episode_ends, np.int64), np.asarray(success, bool)):
        found = None if socket_pose is None or end <= start else socket_pose[end - 1]
        found = found if found is not None and np.isfinite(found).all() else None
        if (ok or found is not None) and end > start and np.isfinite(tcp_pose[start:end]).all():
            labels[start:end] = episode_labels(tcp_pose[start:end], found)
            valid[start:end] = True
        start = int(end)
    return labels, valid


__all__ = ["POSE_DIM", "UNITS", "episode_labels", "store_labels"]
