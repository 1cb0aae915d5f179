"""The real-robot path: a UR through ur_rtde force mode, an OpenCV camera and a SpaceMouse, behind
the same ``rollout.Robot`` interface and run loop as the twin (docs/real_robot.md).

Modules: ``config`` (URConfig, CameraConfig), ``frames`` (rotations), ``ur`` (URRobot),
``camera`` (Camera), ``runlog`` (per-step logs in the store format), ``record`` (teleop demos),
``commands`` (``connector-bc robot run | record | check``), ``fakes`` (test doubles). Nothing here
imports ur_rtde, OpenCV or torch at import time.
"""
