"""The MuJoCo digital twin. Importing this package registers ``connector_bc/ConnectorInsertion-v0``."""

import os

# Offscreen rendering without a display: EGL is present here, osmesa is not. Set before mujoco loads.
os.environ.setdefault("MUJOCO_GL", "egl")

from connector_bc import ENV_ID, register_env  # noqa: E402

register_env()  # done by `import connector_bc` already; kept so this module's contract holds

__all__ = ["ENV_ID"]
