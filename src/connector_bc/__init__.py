"""connector-bc: behavioral cloning for robotic connector insertion.

The package layout follows the pipeline:
``connectors/ -> sim/ -> demos/ -> data/ -> policy/ -> training/ -> evaluation/ -> experiments/``,
plus ``baselines/`` (rule-based search) and ``robot/`` (real UR hardware).
"""

__version__ = "0.1.0"
