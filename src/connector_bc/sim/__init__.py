"""The MuJoCo digital twin. ``import connector_bc`` registers ``connector_bc/ConnectorInsertion-v0``;
importing this package registers it too (the same registration, kept here so the contract holds
for code that imports only ``connector_bc.sim``)."""

import os

# Offscreen rendering without a display: EGL is present here, osmesa is not. Set before mujoco loads.
os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium  # noqa: E402

ENV_ID = "connector_bc/ConnectorInsertion-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="connector_bc.sim.env:ConnectorInsertionEnv", max_episode_steps=300,
                       disable_env_checker=True)

__all__ = ["ENV_ID"]
