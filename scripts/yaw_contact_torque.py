"""Contact torque against yaw error for a centred plug pushed in at 5 N (`ideal` twin, no camera):
how much of a yaw error the F/T reading shows, against the `hardware` noise (σ 0.05 N·m).

    MUJOCO_GL=egl .venv/bin/python scripts/yaw_contact_torque.py [--connector car_door]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from connector_bc.sim.env import ConnectorInsertionEnv


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--connector", default="car_door")
    parser.add_argument("--yaws", default="0,0.5,1,2,3,-2", help="start yaw errors, degrees")
    args = parser.parse_args()
    env = ConnectorInsertionEnv(args.connector, image_size=16, realism="ideal")
    print("dyaw_deg  inserted  depth_mm  tz_contact_mean  tz_contact_std  fz_mean")
    for dyaw in (float(y) for y in args.yaws.split(",")):
        obs, info = env.reset(seed=0, options={"start_pose": [0.0, 0.0, 0.003, math.radians(dyaw)]})
        tz, fz = [], []
        for _ in range(120):
            obs, _, term, trunc, info = env.step(np.array([0, 0, 0.5, 0, 0, 0], np.float32))  # +5 N in
            if info["privileged"]["in_contact"]:
                tz.append(obs["wrench"][5])
                fz.append(obs["wrench"][2])
            if term or trunc:
                break
        last = np.array(tz[-20:]) if tz else np.zeros(1)  # the last second in contact
        print(f"{dyaw:8.1f}  {bool(info['is_success'])!s:8}  {info['insertion_depth'] * 1e3:8.2f}  "
              f"{last.mean():15.4f}  {last.std():14.4f}  {np.mean(fz[-20:]) if fz else 0.0:7.2f}")


if __name__ == "__main__":
    main()
