"""Rotations: base -> tool wrench, rotation vectors, relative poses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from connector_bc.robot.frames import (
    base_to_tool_wrench,
    matrix_to_rotvec,
    relative_from_tcp_pose,
    rotvec_to_matrix,
    tcp_pose_from_relative,
)




def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def test_tool_turned_90_about_z_then_180_about_x():
    """R = Rz(90°)·Rx(180°): tool x = base y, tool y = base x, tool z = base -z (pointing down)."""
    rot = _rz(math.pi / 2) @ _rx(math.pi)
    np.testing.assert_allclose(rot[:, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(rot[:, 1], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(rot[:, 2], [0, 0, -1], atol=1e-12)
    pose = [0.3, 0.1, 0.2, *matrix_to_rotvec(rot)]
    np.testing.assert_allclose(rotvec_to_matrix(pose[3:]), rot, atol=1e-9)
    # base frame: 1 N along x, 2 N along y, -5 N along z (= +5 N along the downward tool z);
    # torques 0.1, 0.2, 0.3 N·m. Tool components are the projections on the tool axes.
    wrench_base = [1.0, 2.0, -5.0, 0.1, 0.2, 0.3]
    tool = base_to_tool_wrench(wrench_base, pose)
    np.testing.assert_allclose(tool, [2.0, 1.0, 5.0, 0.2, 0.1, -0.3], atol=1e-9)


def test_reaction_of_a_push_into_the_socket_reads_negative_fz():
    """Tool pointing down (180° about x): the socket pushes the plug up (+z base) -> Fz < 0 in the tool frame."""
    tool = base_to_tool_wrench([0, 0, 5.0, 0, 0, 0], [0, 0, 0, math.pi, 0, 0])
    np.testing.assert_allclose(tool, [0, 0, -5.0, 0, 0, 0], atol=1e-9)


@pytest.mark.parametrize("rotvec", [[0, 0, 0], [0.3, -0.2, 0.1], [math.pi, 0, 0], [0, math.pi, 0],
                                    [2.0, 1.0, -0.5], [math.pi / math.sqrt(2), math.pi / math.sqrt(2), 0]])
def test_rotvec_round_trip(rotvec):
    rot = rotvec_to_matrix(rotvec)
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(rotvec_to_matrix(matrix_to_rotvec(rot)), rot, atol=1e-9)


@pytest.mark.parametrize("rel", [(0, 0, 0, 0), (0.005, -0.003, 0.01, 0.1), (-0.01, 0.01, -0.004, -0.2)])
def test_relative_pose_round_trip(rel, socket_pose):
    pose = tcp_pose_from_relative(rel, socket_pose)
    np.testing.assert_allclose(relative_from_tcp_pose(pose, socket_pose), rel, atol=1e-9)


def test_relative_pose_axes(socket_pose):
    """Socket z is up (dz > 0 = above the mouth); the tool keeps pointing down."""
    pose = tcp_pose_from_relative((0.0, 0.0, 0.01, 0.0), socket_pose)
    np.testing.assert_allclose(pose[:3], [0.45, -0.1, 0.21], atol=1e-12)
    np.testing.assert_allclose(rotvec_to_matrix(pose[3:])[:, 2], [0, 0, -1], atol=1e-12)
