"""connector-bc: behavioral cloning for robotic connector insertion.

The package layout follows the pipeline:
``connectors/ -> sim/ -> demos/ -> data/ -> policy/ -> training/ -> evaluation/ -> experiments/``,
plus ``baselines/`` (rule-based search) and ``robot/`` (real UR hardware).
"""

__version__ = "0.1.0"


def _hide_triton() -> None:
    """Mesa's EGL (MuJoCo's offscreen renderer) and triton's bundled LLVM crash one process when
    both load: importing triton after an EGL context exists segfaults in ``triton/knobs.py``, and
    ``torch.optim.Adam`` imports it through ``torch._dynamo``. connector-bc never uses
    ``torch.compile``, so triton is hidden before torch can look for it; torch then runs as if it
    were not installed. Set CONNECTOR_BC_ALLOW_TRITON=1 to keep it (e.g. to try torch.compile on a GPU
    without rendering in the same process)."""
    import os
    import sys

    if os.environ.get("CONNECTOR_BC_ALLOW_TRITON") != "1" and "triton" not in sys.modules:
        sys.modules["triton"] = None  # `import triton` now raises ImportError


ENV_ID = "connector_bc/ConnectorInsertion-v0"


def register_env() -> None:
    """Register the twin with Gymnasium. The entry point is a string, so this loads neither MuJoCo
    nor the env module: ``import connector_bc`` stays cheap and
    ``gymnasium.make("connector_bc/ConnectorInsertion-v0")`` works right after it."""
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="connector_bc.sim.env:ConnectorInsertionEnv",
                           max_episode_steps=300, disable_env_checker=True)


_hide_triton()
register_env()
