"""The real-robot path: a UR through ur_rtde force mode, an OpenCV camera and a SpaceMouse, behind
the same ``rollout.Robot`` interface and run loop as the twin (docs/real_robot.md).

Modules: ``config`` (URConfig, CameraConfig), ``frames`` (rotations), ``ur`` (URRobot),
``camera`` (Camera), ``runlog`` (per-step logs in the store format), ``record`` (teleop demos),
``fakes`` (test doubles). Nothing here imports ur_rtde, OpenCV or torch at import time, nor the
twin (``connector_bc.sim``) at all: the independence contract in pyproject.toml checks it. The
command line, ``connector-bc robot run | record | improve | check``, is
``connector_bc/robot_commands.py``, above the layers, since it joins this package with evaluation's
controllers and improve's loop.
"""
