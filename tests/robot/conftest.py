from __future__ import annotations

import math

import pytest

from connector_bc.connectors import load_connector
from connector_bc.robot.config import URConfig

# The taught mouth pose: tool z pointing down (180° about x), tip 0.2 m above the base plane.
SOCKET_TCP_POSE = (0.45, -0.1, 0.2, math.pi, 0.0, 0.0)


@pytest.fixture
def socket_pose():
    return SOCKET_TCP_POSE


@pytest.fixture
def spec():
    return load_connector("car_door")


@pytest.fixture
def make_config():
    def make(**overrides) -> URConfig:
        base = dict(robot_ip="192.0.2.1", socket_tcp_pose=SOCKET_TCP_POSE, payload_mass=0.4,
                    payload_cog=(0.0, 0.0, 0.05), settle_time=0.0)
        return URConfig(**{**base, **overrides})

    return make
