"""Conversions between the socket frame (z up, where the privileged pose lives) and the tool
frame (z along the insertion direction, where actions and wrenches live)."""

from __future__ import annotations

import math

import numpy as np


def socket_to_tool_action(force_socket_xy: tuple[float, float], push: float, yaw_torque_socket: float,
                          plug_yaw: float) -> np.ndarray:
    """A tool-frame action from lateral forces in the socket frame, a push along the insertion axis
    (+ pushes in) and a torque about the socket's z (up). ``plug_yaw`` is the plug's yaw relative to
    the socket. All values stay in the action's normalised units."""
    c, s = math.cos(plug_yaw), math.sin(plug_yaw)
    fx, fy = force_socket_xy
    # tool x = plug x = (c, s) in the socket frame; tool y = -(plug y) = (s, -c); tool z = -up
    return np.array([fx * c + fy * s, fx * s - fy * c, push, 0.0, 0.0, -yaw_torque_socket], dtype=np.float32)
