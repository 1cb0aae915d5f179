"""Env steps per second of residual RL (issue 17), at 1 and 2 processes.

| row | what one step is |
|---|---|
| twin + BC | the BC policy's select_action + one twin step (the run loop's work, as evaluate does it) |
| residual env | the same inside finetune/env.py's wrapper (BC features + action, the correction, the reward), random residual actions |
| PPO | SB3 PPO on that env (DummyVecEnv at 1, SubprocVecEnv at 2): collection and the updates, per env step |

At 2 processes the first two rows run one loop per spawned process and count their steps over the
common wall time; PPO's row is ``finetune-rl --envs 2``. The BC network is untrained
(training/untrained.py) unless ``--policy RUN``: its cost per step is that of a trained one.

    python benchmarks/residual_rl_speed.py [--policy RUN | --preset cpu] [--connector car_door]
        [--realism ideal] [--steps 1000] [--ppo-steps 2048] [--quick]

``--quick`` (the tiny preset, connector D, a few hundred steps) checks that it runs, in well under a
minute on an idle 2-core machine; its numbers are not measurements.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")


def _loop(kind: str, run: str, steps: int) -> tuple[int, float, float]:
    """One process: ``steps`` steps of ``kind`` after a warm-up; (steps, start, end) wall clock."""
    import numpy as np
    import torch

    torch.set_num_threads(1)
    from connector_bc.finetune.env import make_residual_env

    env = make_residual_env(run)
    rng = np.random.default_rng(0)
    if kind == "bc":
        bc, twin = env.inputs.bc, env.unwrapped

        def reset():
            bc.reset()
            return twin.reset()[0]

        def step(obs):
            obs, _, terminated, truncated, _ = twin.step(bc.select_action(obs))
            return obs, terminated or truncated
    else:
        def reset():
            return env.reset()[0]

        def step(obs):
            obs, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
            return obs, terminated or truncated

    env.reset(seed=0)
    obs = reset()
    for _ in range(10):  # warm-up: renderer, first inferences
        obs, done = step(obs)
        if done:
            obs = reset()
    start = time.perf_counter()
    for _ in range(steps):
        obs, done = step(obs)
        if done:
            obs = reset()
    end = time.perf_counter()
    env.close()
    return steps, start, end


def loop_rate(kind: str, run: str, steps: int, processes: int) -> float:
    if processes == 1:
        n, start, end = _loop(kind, run, steps)
        return n / (end - start)
    ctx = multiprocessing.get_context("spawn")  # no torch / EGL state forked
    with ctx.Pool(processes) as pool:
        results = pool.starmap(_loop, [(kind, run, steps // processes)] * processes)
    total = sum(r[0] for r in results)
    return total / (max(r[2] for r in results) - min(r[1] for r in results))


def ppo_rate(run: str, steps: int, processes: int) -> float:
    import torch
    from stable_baselines3 import PPO

    from connector_bc.finetune.train import EnvRecipe, FinetuneConfig, close_vec_env, make_vec_env
    from connector_bc.policy.runtime import load_policy

    torch.set_num_threads(1)
    cfg = FinetuneConfig(policy=Path(run), n_steps=max(steps // (2 * processes), 8))
    config = cfg.residual_config(int(load_policy(run).network.feature_dim))
    vec = make_vec_env(EnvRecipe(run, config, cfg.progress_weight, cfg.gamma), processes)
    try:
        model = PPO("MlpPolicy", vec, policy_kwargs=config.policy_kwargs(), seed=0, device="cpu", verbose=0,
                    **cfg.ppo_kwargs())
        model.learn(cfg.n_steps * processes)  # warm-up: one iteration (env start, first update)
        start = time.perf_counter()
        model.learn(steps, reset_num_timesteps=False)
        return (model.num_timesteps - cfg.n_steps * processes) / (time.perf_counter() - start)
    finally:
        close_vec_env(vec)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", help="a trained BC run (default: an untrained network of --preset)")
    parser.add_argument("--preset", default="cpu")
    parser.add_argument("--connector", default="car_door")
    parser.add_argument("--realism", default="ideal")
    parser.add_argument("--steps", type=int, default=1000, help="steps per loop row (over all processes)")
    parser.add_argument("--ppo-steps", type=int, default=2048, help="timed PPO env steps per row")
    parser.add_argument("--processes", default="1,2")
    parser.add_argument("--quick", action="store_true", help="tiny preset, connector D, a few hundred steps")
    args = parser.parse_args()
    if args.quick:
        args.preset, args.connector, args.steps, args.ppo_steps = "tiny", "D", 200, 256
    processes = [int(p) for p in args.processes.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        run = args.policy
        if run is None:
            from connector_bc.policy.presets import get_preset
            from connector_bc.training.untrained import write_untrained_run

            run = str(write_untrained_run(Path(tmp) / "run", get_preset(args.preset), connector=args.connector,
                                          realism=args.realism))
        rows = [("twin + BC", lambda p: loop_rate("bc", run, args.steps, p)),
                ("residual env", lambda p: loop_rate("residual", run, args.steps, p)),
                ("PPO (collect + update)", lambda p: ppo_rate(run, args.ppo_steps, p))]
        table = [(label, [fn(p) for p in processes]) for label, fn in rows]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    what = args.policy or f"untrained {args.preset} preset, {args.connector}, realism {args.realism}"
    print(f"{what}; {os.cpu_count()} CPUs, load average {load:.2f} at the end"
          + ("; --quick: a check that it runs, not a measurement" if args.quick else ""))
    header = "| row | " + " | ".join(f"{p} process{'es' if p > 1 else ''} (steps/s)" for p in processes) + " |"
    print(header)
    print("|---|" + "---:|" * len(processes))
    for label, rates in table:
        print(f"| {label} | " + " | ".join(f"{r:.1f}" for r in rates) + " |")


if __name__ == "__main__":
    main()
