"""Demonstrations: the start-pose planner, the recorder, teleoperation and ``connector-bc collect``.

- :mod:`.planner`    training grid / validation / test start poses (paper §III-C)
- :mod:`.recorder`   :func:`record_episode` (one env episode driven by a Controller)
- :mod:`.collection` :func:`collect_demos` (poses -> store, retries, resume, graceful stop)
- :mod:`.teleop`     SpaceMouse and keyboard adapters, the MuJoCo viewer
- :mod:`.expert`     the human-like scripted expert
"""
