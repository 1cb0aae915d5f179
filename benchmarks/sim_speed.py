"""Control steps per second of the twin on one core: physics only and with grayscale rendering.

Target (issue 2): >= 300 steps/s with 96 px rendering, i.e. 15x real time at 20 Hz.
Targets (issue 14), under the ``hardware`` realism profile: >= 300 steps/s with its 96 px render
(the crop's field of view, supersampled 2x and area-resized; "1x" without supersampling) and >= 150 when rendering the full VGA
frame and resizing (``render = "vga"``).
Each control step is 25 physics ticks of 2 ms with the force controller in Python.

    python benchmarks/sim_speed.py [--steps 600] [--connector car_door]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from connector_bc.sim.env import ConnectorInsertionEnv  # noqa: E402
from connector_bc.sim.realism import PROFILES  # noqa: E402
from connector_bc.sim.scripted import BlindController, ExpertController  # noqa: E402

_HW = PROFILES["hardware"]
VGA = dataclasses.replace(_HW, camera=dataclasses.replace(_HW.camera, render="vga"))
ALIASED = dataclasses.replace(_HW, camera=dataclasses.replace(_HW.camera, supersample=1))


def measure(connector: str, setup: str, image_size: int | None, steps: int, controller=ExpertController,
            realism=None) -> tuple[float, float]:
    env = ConnectorInsertionEnv(connector, setup, image_size=image_size or 16, realism=realism)
    if image_size is None:
        env._render_gray = lambda: np.zeros((16, 16), np.uint8)  # physics only: skip the camera
    expert = controller(env.spec_connector)
    done_steps, episode, contact_steps = 0, 0, 0
    start = time.perf_counter()
    while done_steps < steps:
        obs, info = env.reset(seed=episode)
        expert.reset()
        episode += 1
        done = False
        while not done and done_steps < steps:
            obs, _, terminated, truncated, info = env.step(expert.select_action(obs, info))
            done = terminated or truncated
            done_steps += 1
            contact_steps += info["privileged"]["in_contact"]
    elapsed = time.perf_counter() - start
    env.close()
    return done_steps / elapsed, contact_steps / done_steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--connector", default="car_door")
    parser.add_argument("--setup", default="car_door")
    parser.add_argument("--repeats", type=int, default=1, help="interleaved repeats; the best rate of each row is kept")
    args = parser.parse_args()
    rows = []
    cases = [("physics only", None, ExpertController), ("physics, blind", None, BlindController),
             ("+ 64 px gray", 64, ExpertController), ("+ 96 px gray", 96, ExpertController),
             ("+ 96 px, blind", 96, BlindController), ("+ 224 px gray", 224, ExpertController),
             ("hardware 96 px", 96, ExpertController, "hardware"),
             ("hw 96 px, 1x", 96, ExpertController, ALIASED),
             ("hardware VGA", 96, ExpertController, VGA)]
    best: dict[str, tuple[float, float]] = {}
    for _ in range(args.repeats):  # interleaved, best of N: on a shared box the fastest run is the least disturbed
        for label, size, controller, *realism in cases:
            rate, contact = measure(args.connector, args.setup, size, args.steps, controller, *realism)
            if rate > best.get(label, (0.0, 0.0))[0]:
                best[label] = (rate, contact)
    for label, *_ in cases:
        rate, contact = best[label]
        rows.append((label, rate, rate / 20.0, contact))
    print(f"connector={args.connector} setup={args.setup} steps={args.steps} repeats={args.repeats} "
          "(expert or blind episodes, one process; best of the repeats)")
    print(f"{'mode':<16}{'steps/s':>10}{'x real time':>14}{'in contact':>12}{'vs ideal 96 px':>16}")
    base = dict((label, rate) for label, rate, _, _ in rows)["+ 96 px gray"]
    for label, rate, rt, contact in rows:
        print(f"{label:<16}{rate:>10.0f}{rt:>14.1f}{100 * contact:>11.0f}%{rate / base:>15.2f}x")


if __name__ == "__main__":
    main()
