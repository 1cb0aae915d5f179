"""The MuJoCo digital twin. ``import connector_bc`` registers ``connector_bc/ConnectorInsertion-v0``;
importing this package registers it too (the same registration, kept here so the contract holds
for code that imports only ``connector_bc.sim``)."""

import os

# Offscreen rendering without a display: EGL is present here, osmesa is not. Set before mujoco loads.
os.environ.setdefault("MUJOCO_GL", "egl")
# Mesa's software rasterizer (llvmpipe, what EGL gives without a GPU) starts one thread per core by
# default. Our frames are small (192 px to VGA) and the cores are already taken by the simulator,
# the model and the other workers, so its threads only contend: on the 2-core dev VM, loaded, a
# 192 px frame took 3.1-3.7 ms by default and 1.8-2.7 ms with one thread. The pixels do not
# depend on it (tests/sim/test_sim_speed_equivalence.py). Set before the first GL context.
os.environ.setdefault("LP_NUM_THREADS", "1")

import gymnasium  # noqa: E402

ENV_ID = "connector_bc/ConnectorInsertion-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="connector_bc.sim.env:ConnectorInsertionEnv", max_episode_steps=300,
                       disable_env_checker=True)

__all__ = ["ENV_ID"]
