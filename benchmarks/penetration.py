"""Contact stability of the twin: the deepest penetration and any instability, per connector.

Runs the blind push (always in contact, jams on the chamfer or the walls) and the human-like
expert (inserts, with wiggle and back-offs) from random start poses, and reports the maximum
penetration against the clearance, MuJoCo's solver warnings and the peak wrist speed.

    python benchmarks/penetration.py [--episodes 20]
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from connector_bc.connectors import available_connectors  # noqa: E402
from connector_bc.demos.expert import HumanLikeExpert  # noqa: E402
from connector_bc.sim.env import ConnectorInsertionEnv  # noqa: E402
from connector_bc.sim.scripted import BlindController  # noqa: E402


def run(name: str, setup: str, episodes: int) -> dict:
    env = ConnectorInsertionEnv(name, setup, image_size=16)
    env._render_gray = lambda: np.zeros((16, 16), np.uint8)  # the camera plays no part here
    spec = env.spec_connector
    max_pen, peak_speed, steps, contact_steps = 0.0, 0.0, 0, 0
    for controller in (BlindController(spec), HumanLikeExpert(spec, seed=0)):
        for ep in range(episodes):
            obs, info = env.reset(seed=ep)
            controller.reset()
            done = False
            while not done:
                obs, _, terminated, truncated, info = env.step(controller.select_action(obs, info))
                done = terminated or truncated
                steps += 1
                contact_steps += info["privileged"]["in_contact"]
                peak_speed = max(peak_speed, float(np.abs(env.data.qvel[:3]).max()))
            max_pen = max(max_pen, info["privileged"]["max_penetration"])
    warnings = int(sum(w.number for w in env.data.warning))
    bad = int(env.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number)
    return {"connector": name, "setup": setup, "clearance_mm": spec.socket.clearance * 1e3,
            "max_pen_mm": max_pen * 1e3, "ratio": max_pen / spec.socket.clearance,
            "contact_steps": contact_steps, "steps": steps, "warnings": warnings, "badqacc": bad,
            "peak_speed_mm_s": peak_speed * 1e3}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20, help="per controller (blind, expert)")
    args = parser.parse_args()
    print(f"{args.episodes} blind + {args.episodes} human-like expert episodes per row")
    print(f"{'connector':<10}{'setup':<13}{'clear. mm':>10}{'max pen. mm':>13}{'pen/clear':>11}"
          f"{'contact steps':>15}{'warnings':>10}{'bad qacc':>10}{'peak mm/s':>11}")
    for name in available_connectors():
        for setup in ("car_door", "positioning"):
            r = run(name, setup, args.episodes)
            print(f"{r['connector']:<10}{r['setup']:<13}{r['clearance_mm']:>10.2f}{r['max_pen_mm']:>13.4f}"
                  f"{r['ratio']:>11.3f}{r['contact_steps']:>15}{r['warnings']:>10}{r['badqacc']:>10}"
                  f"{r['peak_speed_mm_s']:>11.1f}")


if __name__ == "__main__":
    main()
