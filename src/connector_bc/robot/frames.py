"""Rotations and the frames of the real robot (pure numpy, no ur_rtde).

UR poses are ``(x, y, z, rx, ry, rz)``: a position in m and an axis-angle rotation vector in rad,
both in the **base** frame. ``getActualTCPForce()`` is the wrench at the TCP but expressed in the
base orientation; the policy was trained on the wrench in the **tool** frame (docs/ARCHITECTURE.md),
so :func:`base_to_tool_wrench` rotates it: ``f_tool = Rᵀ f_base``, ``τ_tool = Rᵀ τ_base`` with
``R = R_base←tool`` of the TCP pose. The reference point (the TCP) does not change, so no lever-arm
term is needed.

The socket frame (z up, out of the socket) is fixed by ``socket_tcp_pose``: the TCP pose, base frame,
with the plug tip at the centre of the socket mouth and the plug aligned (relative pose zero). At
that pose the tool frame is the socket frame turned 180° about x (tool z = into the socket, tool x =
plug x; ``sim/frames.py``). A relative pose ``(dx, dy, dz, dyaw)`` is the tip position in the socket
frame and the plug's yaw about the socket's z, as in the twin.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

RX_PI = np.diag([1.0, -1.0, -1.0])  # 180° about x: socket <-> tool at zero yaw


def rotvec_to_matrix(rotvec: Sequence[float]) -> np.ndarray:
    """Rodrigues: the (3, 3) rotation matrix of an axis-angle vector (rad)."""
    r = np.asarray(rotvec, dtype=np.float64).reshape(3)
    angle = float(np.linalg.norm(r))
    if angle < 1e-12:
        return np.eye(3)
    k = r / angle
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * (kx @ kx)


def matrix_to_rotvec(matrix: np.ndarray) -> np.ndarray:
    """The axis-angle vector (3,) of a rotation matrix, angle in [0, π]."""
    m = np.asarray(matrix, dtype=np.float64)
    cos = float(np.clip((np.trace(m) - 1.0) / 2.0, -1.0, 1.0))
    angle = math.acos(cos)
    if angle < 1e-12:
        return np.zeros(3)
    if math.pi - angle < 1e-6:  # near π: the axis from the diagonal (sin ~ 0)
        axis = np.sqrt(np.maximum((np.diag(m) + 1.0) / 2.0, 0.0))
        i = int(np.argmax(axis))
        for j in range(3):  # signs relative to the largest component
            if j != i:
                axis[j] = math.copysign(axis[j], m[i, j] + m[j, i])
        return axis / np.linalg.norm(axis) * angle
    axis = np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]]) / (2.0 * math.sin(angle))
    return axis * angle


def base_to_tool_wrench(wrench_base: Sequence[float], tcp_pose: Sequence[float]) -> np.ndarray:
    """A (6,) wrench at the TCP from the base orientation into the tool frame of ``tcp_pose``."""
    w = np.asarray(wrench_base, dtype=np.float64).reshape(6)
    rot_t = rotvec_to_matrix(np.asarray(tcp_pose, dtype=np.float64)[3:6]).T
    return np.concatenate([rot_t @ w[:3], rot_t @ w[3:]])


def _yaw(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def socket_rotation(socket_tcp_pose: Sequence[float]) -> np.ndarray:
    """R_base←socket from the taught TCP pose at the mouth (tool = socket · Rx(π))."""
    return rotvec_to_matrix(np.asarray(socket_tcp_pose)[3:6]) @ RX_PI


def tcp_pose_from_relative(relative: Sequence[float], socket_tcp_pose: Sequence[float]) -> np.ndarray:
    """The UR TCP pose (6,), base frame, that puts the tip at ``(dx, dy, dz, dyaw)`` of the socket."""
    dx, dy, dz, dyaw = (float(v) for v in relative)
    base = np.asarray(socket_tcp_pose, dtype=np.float64)
    r_bs = socket_rotation(base)
    position = base[:3] + r_bs @ np.array([dx, dy, dz])
    rotation = r_bs @ _yaw(dyaw) @ RX_PI
    return np.concatenate([position, matrix_to_rotvec(rotation)])


def relative_from_tcp_pose(tcp_pose: Sequence[float], socket_tcp_pose: Sequence[float]) -> np.ndarray:
    """The tip's ``(dx, dy, dz, dyaw)`` in the socket frame from a UR TCP pose (inverse of the above).

    The yaw is the rotation about the socket's z; tilt (a rotation about x or y) is not part of it.
    """
    pose = np.asarray(tcp_pose, dtype=np.float64)
    base = np.asarray(socket_tcp_pose, dtype=np.float64)
    r_bs = socket_rotation(base)
    p = r_bs.T @ (pose[:3] - base[:3])
    r_plug = r_bs.T @ rotvec_to_matrix(pose[3:6]) @ RX_PI  # socket <- plug
    return np.array([p[0], p[1], p[2], math.atan2(r_plug[1, 0], r_plug[0, 0])])


def tilt_from_tcp_pose(tcp_pose: Sequence[float], socket_tcp_pose: Sequence[float]) -> float:
    """The angle (rad) between the plug's insertion axis and the socket's (0 when aligned)."""
    r_bs = socket_rotation(socket_tcp_pose)
    z_tool = rotvec_to_matrix(np.asarray(tcp_pose)[3:6])[:, 2]
    return math.acos(float(np.clip(-z_tool @ r_bs[:, 2], -1.0, 1.0)))
