"""Experiments behind the Table IV diagnosis (issue 13): why BC falls short on the small housings.

Each subcommand writes one JSON under --out and prints a table:

    demos STORE...               how long the demos are, how often they back off, and whether the
                                 lateral / yaw error shrinks between a back-off and the next push
    failures RUN [--trials 30]   roll a trained run out on its stored test poses and record, per
                                 failure, the lateral and yaw error while it pushed and stalled
    probe RUN                    linear probe of the features: R² and RMSE of the relative pose
    execution RUN --modes ...    success per chunk-execution mode (receding, chunk:N, ensemble)
    pixels CONNECTOR...          no policy: ridge regression from raw grey pixels to (dx, dy, dyaw)
                                 over random poses at the hover height, for an aliased render and
                                 2x / 4x supersampled ones (is the yaw in the image at all?)
    supervised STORE             no policy: train the cpu encoder on the pose itself (one frame), per
                                 conv strides (readout map 6 or 24 px), R² on the validation demos
    contact-yaw CONNECTOR...     no policy: a privileged lateral alignment reaches the mouth with the
                                 yaw aimed a fixed error beside the truth, then pushes with the yaw
                                 held on that aim or let go (tz = 0); success per error and mode

    MUJOCO_GL=egl .venv/bin/python scripts/diagnose_small_housings.py demos runs/.../D.zarr --out docs/results/table4/diagnosis
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

BACKOFF = -0.05  # normalised push below this: the demonstrator (or policy) is pulling back
AT_MOUTH = 0.3e-3  # m: a pull-back that starts with the tip this close above the mouth (or below) is a
# back-off from contact; higher up it is the approach holding its hover height


def _segments(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) runs of True."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return list(zip(edges[::2], edges[1::2], strict=True))


def backoff_stats(actions: np.ndarray, poses: np.ndarray) -> dict:
    """Back-offs of one episode and the pose error at each back-off's start and at the next push."""
    segs = [(a, b) for a, b in _segments(actions[:, 2] < BACKOFF) if poses[a, 2] < AT_MOUTH]
    out = []
    for start, stop in segs:
        nxt = stop + int(np.argmax(actions[stop:, 2] > 0.05)) if stop < len(actions) else len(actions) - 1
        nxt = min(nxt, len(poses) - 1)
        before, after = poses[start], poses[nxt]
        out.append({"lateral_before_mm": float(np.hypot(*before[:2]) * 1e3),
                    "lateral_after_mm": float(np.hypot(*after[:2]) * 1e3),
                    "yaw_before_deg": float(abs(math.degrees(before[3]))),
                    "yaw_after_deg": float(abs(math.degrees(after[3])))})
    return {"backoffs": out}


def overshoots(poses: np.ndarray, lateral_band: float = 0.1e-3, yaw_band: float = math.radians(0.2),
               axes: tuple[int, ...] = (0, 1, 3)) -> int:
    """Sign changes of dx, dy and dyaw (``axes``) beyond a small band before the tip first enters the
    mouth: how often the approach swings through the target (a well-damped approach crosses at most once)."""
    entered = np.flatnonzero(poses[:, 2] < 0)
    poses = poses[: entered[0]] if len(entered) else poses
    count = 0
    for axis in axes:
        band = yaw_band if axis == 3 else lateral_band
        signs = np.sign(poses[:, axis][np.abs(poses[:, axis]) > band])
        count += int((np.diff(signs) != 0).sum())
    return count


def yaw_path(poses: np.ndarray) -> dict:
    """Where the yaw went in one episode, degrees: the start, the largest excursion, and the swings
    through zero beyond ±1° before the tip enters the mouth (a policy that turns the plug away from
    an aligned start shows here)."""
    yaw = np.degrees(poses[:, 3])
    return {"yaw_start_deg": float(yaw[0]), "yaw_max_abs_deg": float(np.abs(yaw).max()),
            "yaw_swings_1deg": overshoots(poses, yaw_band=math.radians(1.0), axes=(3,))}


def cmd_demos(args) -> dict:
    from connector_bc.data.store import DemoStore

    rows = {}
    for path in args.stores:
        store = DemoStore.open(path)
        train = store.split_indices("train")
        lengths, n_backoff, ratios_lat, ratios_yaw, lat_b, yaw_b, swings, yaw_swings = [], [], [], [], [], [], [], []
        for e in train:
            ep = store.episode(int(e), ("action", "privileged_pose"))
            stats = backoff_stats(ep["action"], ep["privileged_pose"])
            lengths.append(len(ep["action"]))
            swings.append(overshoots(ep["privileged_pose"]))
            yaw_swings.append(yaw_path(ep["privileged_pose"])["yaw_swings_1deg"])
            n_backoff.append(len(stats["backoffs"]))
            for b in stats["backoffs"]:
                lat_b.append(b["lateral_before_mm"])
                yaw_b.append(b["yaw_before_deg"])
                ratios_lat.append(b["lateral_after_mm"] / max(b["lateral_before_mm"], 1e-6))
                ratios_yaw.append(b["yaw_after_deg"] / max(b["yaw_before_deg"], 1e-6))
        connector = f"{store.attrs.get('connector', '?')} ({Path(path).name})"
        rows[connector] = {
            "store": str(path), "demos": len(train), "steps_mean": float(np.mean(lengths)),
            "steps_p90": float(np.percentile(lengths, 90)),
            "overshoots_per_demo": float(np.mean(swings)),
            "yaw_swings_1deg_per_demo": float(np.mean(yaw_swings)),
            "demos_with_backoff_pct": 100.0 * float(np.mean(np.array(n_backoff) > 0)),
            "backoffs_per_demo": float(np.mean(n_backoff)),
            "lateral_at_backoff_mm_median": float(np.median(lat_b)) if lat_b else None,
            "yaw_at_backoff_deg_median": float(np.median(yaw_b)) if yaw_b else None,
            "lateral_after_over_before_median": float(np.median(ratios_lat)) if ratios_lat else None,
            "yaw_after_over_before_median": float(np.median(ratios_yaw)) if ratios_yaw else None,
        }
    print("| connector | demos | steps mean | p90 | overshoots / demo | yaw swings (±1°) / demo | demos with a back-off % | back-offs / demo | lateral at back-off (mm) | "
          "yaw at back-off (deg) | lateral after / before | yaw after / before |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for c, r in rows.items():
        print(f"| {c} | {r['demos']} | {r['steps_mean']:.1f} | {r['steps_p90']:.0f} | {r['overshoots_per_demo']:.1f} | {r['yaw_swings_1deg_per_demo']:.1f} | {r['demos_with_backoff_pct']:.1f} | "
              f"{r['backoffs_per_demo']:.2f} | {_f(r['lateral_at_backoff_mm_median'])} | {_f(r['yaw_at_backoff_deg_median'])} | "
              f"{_f(r['lateral_after_over_before_median'])} | {_f(r['yaw_after_over_before_median'])} |")
    return rows


def _f(v, digits: int = 2) -> str:
    return "—" if v is None else f"{v:.{digits}f}"


def _rollouts(run: Path, trials: int, execution: str = "receding") -> list[dict]:
    from connector_bc.connectors import load_connector
    from connector_bc.evaluation.runs import run_dataset
    from connector_bc.policy.execution import ExecutionConfig, with_execution
    from connector_bc.policy.runtime import load_policy
    from connector_bc.rollout import run_episode
    from connector_bc.sim.env import ConnectorInsertionEnv
    from connector_bc.sim.robot import SimRobot

    store, record = run_dataset(run)
    spec = load_connector(record["attrs"]["connector"])
    setup = record["attrs"]["setup"]
    policy = load_policy(run)
    controller = with_execution(policy, ExecutionConfig.parse(execution))
    env = ConnectorInsertionEnv(spec, setup, image_size=policy.config.image_size)
    robot = SimRobot(env, seed=0)
    episodes = []
    try:
        for pose in store.start_poses()["test"][:trials]:
            trace: list[tuple[np.ndarray, np.ndarray]] = []
            result = run_episode(robot, controller, pose, max_steps=env.max_steps,
                                 on_step=lambda t, obs, a, info: trace.append(
                                     (np.asarray(a, float), np.asarray(info["privileged"]["relative_pose"], float))))
            actions = np.stack([a for a, _ in trace])
            poses = np.stack([p for _, p in trace])
            in_mouth = -poses[:, 2] > 0  # below the mouth plane
            pushing = actions[:, 2] > 0.05
            contact = pushing & (poses[:, 2] < AT_MOUTH)  # pushing with the tip at the mouth or in it
            episodes.append({
                "success": bool(result.success), "failure": result.failure, "steps": int(result.steps),
                "backoffs": len(backoff_stats(actions, poses)["backoffs"]),
                "pushing_pct": 100.0 * float(pushing.mean()),
                "final_lateral_mm": float(np.hypot(*poses[-1, :2]) * 1e3),
                "final_yaw_deg": float(abs(math.degrees(poses[-1, 3]))),
                "median_lateral_last50_mm": float(np.median(np.hypot(poses[-50:, 0], poses[-50:, 1])) * 1e3),
                "median_yaw_last50_deg": float(np.median(np.abs(np.degrees(poses[-50:, 3])))),
                "ever_below_mouth": bool(in_mouth.any()),
                **yaw_path(poses),
                # the yaw torque the policy asks for while it pushes at the mouth (1 = 1 N·m): a
                # demonstrator that lets go of the twist there asks for the wiggle only
                "tz_in_contact_mean_abs": float(np.abs(actions[contact, 5]).mean()) if contact.any() else None,
            })
    finally:
        env.close()
    return episodes


def cmd_failures(args) -> dict:
    from connector_bc.connectors import load_connector
    from connector_bc.evaluation.runs import run_dataset

    out = {}
    for run in args.runs:
        _, record = run_dataset(Path(run))
        spec = load_connector(record["attrs"]["connector"])
        episodes = _rollouts(Path(run), args.trials)
        fails = [e for e in episodes if not e["success"]]
        capture = (spec.socket.chamfer + spec.socket.clearance / 2) * 1e3
        yaw_tol = math.degrees(spec.socket.clearance / spec.plug.width)
        summary = {
            "connector": spec.name, "successes": len(episodes) - len(fails), "trials": len(episodes),
            "capture_range_mm": capture, "yaw_tolerance_deg_approx": yaw_tol,
            "failures": {k: sum(e["failure"] == k for e in fails) for k in {e["failure"] for e in fails}},
            "fail_lateral_last50_mm_median": float(np.median([e["median_lateral_last50_mm"] for e in fails])) if fails else None,
            "fail_yaw_last50_deg_median": float(np.median([e["median_yaw_last50_deg"] for e in fails])) if fails else None,
            "fail_lateral_beyond_capture": sum(e["median_lateral_last50_mm"] > capture for e in fails),
            "fail_yaw_beyond_tolerance": sum(e["median_yaw_last50_deg"] > yaw_tol for e in fails),
            "fail_backoffs_mean": float(np.mean([e["backoffs"] for e in fails])) if fails else None,
            "success_backoffs_mean": float(np.mean([e["backoffs"] for e in episodes if e["success"]] or [0])),
            "fail_tz_in_contact_mean_abs": float(np.mean([e["tz_in_contact_mean_abs"] for e in fails
                                                          if e["tz_in_contact_mean_abs"] is not None] or [np.nan])),
            # failures whose start yaw was already inside the tolerance: the policy turned the plug away
            "fail_started_within_yaw_tolerance": sum(abs(e["yaw_start_deg"]) < yaw_tol for e in fails),
            "fail_yaw_max_abs_deg_median": float(np.median([e["yaw_max_abs_deg"] for e in fails])) if fails else None,
            "yaw_swings_1deg_mean": {"failures": float(np.mean([e["yaw_swings_1deg"] for e in fails] or [np.nan])),
                                     "successes": float(np.mean([e["yaw_swings_1deg"] for e in episodes if e["success"]] or [np.nan]))},
            "episodes": episodes,
        }
        out[str(run)] = summary
        print(f"{run}: {summary['successes']}/{summary['trials']} {summary['failures']}; failures: lateral (last 50 "
              f"steps, median) {_f(summary['fail_lateral_last50_mm_median'])} mm vs capture {capture:.2f} mm "
              f"({summary['fail_lateral_beyond_capture']} beyond), yaw {_f(summary['fail_yaw_last50_deg_median'])} deg "
              f"vs ~{yaw_tol:.2f} ({summary['fail_yaw_beyond_tolerance']} beyond); back-offs per failure "
              f"{_f(summary['fail_backoffs_mean'], 1)}, per success {summary['success_backoffs_mean']:.1f}; |tz| in contact "
              f"{summary['fail_tz_in_contact_mean_abs']:.3f}; {summary['fail_started_within_yaw_tolerance']} failures "
              f"started inside the yaw tolerance, largest |yaw| (median) {_f(summary['fail_yaw_max_abs_deg_median'], 1)} deg, "
              f"yaw swings per failure {summary['yaw_swings_1deg_mean']['failures']:.1f}, per success "
              f"{summary['yaw_swings_1deg_mean']['successes']:.1f}")
    return out


def cmd_probe(args) -> dict:
    from connector_bc.evaluation.probe import POSE_AXES, probe_run

    out = {}
    for run in args.runs:
        r = probe_run(run)
        out[str(run)] = r
        print(f"{run} ({r['connector']}; capture range {r['capture_range_mm']:.2f} mm; val pose std "
              + ", ".join(f"{a} {r['pose_std_val'][a]:.2f}" for a in POSE_AXES) + ")")
        for label, probes in (("all", r["probes"]), (f"approach ({r['approach_frames_val']} frames, yaw σ "
                                                    f"{r['pose_std_val_approach']['dyaw']:.2f}°)", r["probes_approach"])):
            print(f"  {label}")
            for name, p in probes.items():
                print(f"    {name:6s} R² " + " ".join(f"{a} {p['r2'][a]:.3f}" for a in POSE_AXES)
                      + " | RMSE " + " ".join(f"{a} {p['rmse'][a]:.3f}" for a in POSE_AXES))
        print("  action R² " + " ".join(f"{a} {v:.3f}" for a, v in r["action_r2"].items()))
    return out


def cmd_execution(args) -> dict:
    out = {}
    for run in args.runs:
        out[str(run)] = {}
        for mode in args.modes.split(","):
            episodes = _rollouts(Path(run), args.trials, mode)
            n = sum(e["success"] for e in episodes)
            fails = [e["failure"] for e in episodes if not e["success"]]
            out[str(run)][mode] = {"successes": n, "trials": len(episodes),
                                   "failures": {k: fails.count(k) for k in set(fails)},
                                   "mean_steps_success": float(np.mean([e["steps"] for e in episodes if e["success"]] or [np.nan]))}
            print(f"{run} {mode}: {n}/{len(episodes)} {out[str(run)][mode]['failures']}", flush=True)
    return out


def _push_turned(env, pose, yaw_error: float, mode: str) -> tuple[bool, int, float]:
    """One trial of ``contact-yaw``: (inserted, steps, final yaw error in degrees). ``mode`` is
    ``hold`` (4 N push, the yaw servo stays on its aim, as the demonstrators did), ``release``
    (4 N, tz = 0 in contact) or ``release-8N``."""
    from connector_bc.sim.scripted import TurnedPushController

    controller = TurnedPushController(yaw_error, release=mode != "hold", push=0.8 if mode == "release-8N" else 0.4)
    obs, info = env.reset(seed=0, options={"start_pose": pose})
    for t in range(300):
        obs, _, terminated, truncated, info = env.step(controller.select_action(obs, info))
        if terminated or truncated:
            break
    return bool(info["is_success"]), t + 1, math.degrees(float(info["privileged"]["relative_pose"][3]))


def _ridge_holdout(x: np.ndarray, y: np.ndarray, train: int, alphas: np.ndarray = np.logspace(0, 5, 11)) -> np.ndarray:
    """Predictions for the held-out rows ``x[train:]`` of a dual-form ridge fitted on the first
    ``train`` rows (standardised on them), with the alpha of ``alphas`` that does best on the last
    fifth of the training rows. ``y`` may hold one target or several (one alpha for all)."""
    mean, std = x[:train].mean(0), x[:train].std(0) + 1e-3
    x = (x - mean) / std

    def fit(rows: int, alpha: float) -> np.ndarray:
        c = np.linalg.solve(x[:rows] @ x[:rows].T + alpha * np.eye(rows), y[:rows] - y[:rows].mean(0))
        return x[:rows].T @ c

    fit_rows = int(0.8 * train)
    alpha = min(alphas, key=lambda a: float(
        ((x[fit_rows:train] @ fit(fit_rows, a) + y[:fit_rows].mean(0) - y[fit_rows:train]) ** 2).mean()))
    return x[train:] @ fit(train, alpha) + y[:train].mean(0)


def _ridge_r2(x: np.ndarray, y: np.ndarray, train: int) -> tuple[float, float]:
    """(R², RMSE) on the held-out rows of :func:`_ridge_holdout`."""
    pred, test = _ridge_holdout(x, y, train), y[train:]
    return 1 - float(((pred - test) ** 2).sum() / ((test - test.mean()) ** 2).sum()), float(np.sqrt(((pred - test) ** 2).mean()))


def cmd_pixels(args) -> dict:
    import cv2
    import mujoco

    from connector_bc.sim.env import ConnectorInsertionEnv
    from connector_bc.sim.webcam import to_gray

    out = {}
    for name in args.connectors:
        env = ConnectorInsertionEnv(name, "car_door" if name == "car_door" else "positioning", image_size=args.size,
                                    realism="ideal")
        renderers = {f: mujoco.Renderer(env.model, args.size * f, args.size * f) for f in (1, 2, 4)}
        rng = np.random.default_rng(0)
        lateral, yaw = env.spec_connector.tolerance.lateral_range / 2, env.spec_connector.tolerance.yaw_range / 2  # m, rad
        pixels: dict[int, list[np.ndarray]] = {f: [] for f in renderers}
        poses = []
        for i in range(args.poses):
            pose = [rng.uniform(-lateral, lateral), rng.uniform(-lateral, lateral), 0.0, rng.uniform(-yaw, yaw)]
            _, info = env.reset(seed=i, options={"start_pose": pose})
            for f, r in renderers.items():
                r.update_scene(env.data, camera="cam")
                gray = to_gray(r.render())
                pixels[f].append(cv2.resize(gray, (args.size, args.size), interpolation=cv2.INTER_AREA).ravel()
                                 if f > 1 else gray.ravel())
            poses.append(np.asarray(info["privileged"]["relative_pose"])[[0, 1, 3]])
        y, train = np.array(poses), int(0.7 * args.poses)
        out[name] = {}
        for f, rows in pixels.items():
            label = "aliased" if f == 1 else f"supersampled {f}x"
            x = np.array(rows, dtype=np.float64)
            fits = {axis: _ridge_r2(x, y[:, j], train) for j, axis in enumerate(("dx", "dy", "dyaw"))}
            out[name][label] = {a: {"r2": r2, "rmse": rmse * (math.degrees(1) if a == "dyaw" else 1e3)}
                                for a, (r2, rmse) in fits.items()}
            print(f"{name} {label:15s} " + " | ".join(f"{a} R² {v['r2']:.2f} RMSE {v['rmse']:.2f}"
                                                     for a, v in out[name][label].items()), flush=True)
        for r in renderers.values():
            r.close()
        env.close()
    return out


def _split_rows(store, split: str) -> np.ndarray:
    return np.concatenate([np.arange(store.episode_slice(int(e)).start, store.episode_slice(int(e)).stop)
                           for e in store.split_indices(split)])


def cmd_supervised(args) -> dict:
    """Can the cpu encoder read the pose at all? Train it (one frame, its own MLP) on (dx, dy, dyaw)
    itself, not on actions, for each conv ``strides`` (the readout's map size), and score R² on the
    validation demos after each epoch: on all their frames, and on those with the tip above the
    mouth (the approach, where the yaw must be corrected). Beside it, ridge from raw pixels."""
    import torch
    from torch import nn

    from connector_bc.data.store import DemoStore
    from connector_bc.evaluation.probe import r2_per_axis
    from connector_bc.policy.vision import SmallCNN

    store = DemoStore.open(args.store)
    images = store.step_data("image")
    full_pose = store.step_data("privileged_pose").astype(np.float64)
    pose = full_pose[:, [0, 1, 3]]
    train, val = _split_rows(store, "train"), _split_rows(store, "val")
    subsets = {"all": np.ones(len(val), bool), "above the mouth": full_pose[val, 2] > AT_MOUTH}
    mean, std = pose[train].mean(0), pose[train].std(0)
    x = torch.tensor(images, dtype=torch.float32).unsqueeze(1) / 255.0
    x = (x - x[train].mean()) / x[train].std()
    y = (pose - mean) / std
    units = std * np.array([1e3, 1e3, math.degrees(1.0)])  # normalised -> mm, mm, deg

    def scores(pred: np.ndarray) -> dict:
        out = {}
        for name, mask in subsets.items():
            target = y[val][mask]
            r2 = r2_per_axis(target, pred[mask])
            rmse = np.sqrt(((pred[mask] - target) ** 2).mean(0)) * units
            out[name] = {"frames": int(mask.sum()), "yaw_std_deg": float(target[:, 2].std() * units[2]),
                         "r2": dict(zip(("dx", "dy", "dyaw"), r2.tolist())),
                         "rmse": dict(zip(("dx_mm", "dy_mm", "dyaw_deg"), rmse.tolist()))}
        return out

    def show(label: str, s: dict) -> None:
        print(label + " | ".join(f"{name} ({v['frames']} frames, yaw σ {v['yaw_std_deg']:.2f}°): R² dx {v['r2']['dx']:.3f} "
                                 f"dy {v['r2']['dy']:.3f} dyaw {v['r2']['dyaw']:.3f}, yaw RMSE {v['rmse']['dyaw_deg']:.2f}°"
                                 for name, v in s.items()), flush=True)

    flat = images.reshape(len(images), -1).astype(np.float64)
    sub = np.random.default_rng(0).choice(train, size=min(3000, len(train)), replace=False)
    pixels_pred = _ridge_holdout(np.concatenate([flat[sub], flat[val]]), np.concatenate([y[sub], y[val]]), len(sub),
                                 np.logspace(1, 5, 9))
    out: dict = {"store": str(args.store), "frames": {"train": len(train), "val": len(val)},
                 "raw_pixels_ridge": scores(pixels_pred), "encoder": {}}
    show("raw pixels, ridge: ", out["raw_pixels_ridge"])
    for strides in args.strides.split(","):
        torch.manual_seed(0)
        cnn = SmallCNN(1, (32, 64, 64, 64), "spatial_softmax", images.shape[1], tuple(int(c) for c in strides))
        net = nn.Sequential(cnn, nn.Linear(cnn.out_features, 256), nn.ReLU(), nn.Linear(256, 3))
        opt = torch.optim.Adam(net.parameters(), 1e-3)
        target = torch.tensor(y, dtype=torch.float32)
        epochs = out["encoder"][strides] = []
        for epoch in range(args.epochs):
            net.train()
            order = train[np.random.default_rng(epoch).permutation(len(train))]
            for lo in range(0, len(order), 32):
                batch = order[lo:lo + 32]
                loss = ((net(x[batch]) - target[batch]) ** 2).mean()
                opt.zero_grad()
                loss.backward()
                opt.step()
            net.eval()
            with torch.no_grad():
                pred = torch.cat([net(x[val[i:i + 256]]) for i in range(0, len(val), 256)]).numpy()
            epochs.append(scores(pred))
            show(f"encoder strides {strides}, epoch {epoch + 1}: ", epochs[-1])
    return out


def cmd_contact_yaw(args) -> dict:
    from connector_bc.connectors import load_connector
    from connector_bc.evaluation.runner import random_start_poses
    from connector_bc.sim.env import ConnectorInsertionEnv

    out = {}
    for name in args.connectors:
        spec = load_connector(name)
        env = ConnectorInsertionEnv(spec, "car_door" if name == "car_door" else "positioning", image_size=16,
                                    realism="ideal")
        poses = random_start_poses(spec, args.trials, seed=11)
        out[name] = {}
        for mode in args.modes.split(","):
            for error in (float(e) for e in args.errors.split(",")):
                trials = [_push_turned(env, p, math.radians(error) * (-1) ** i, mode) for i, p in enumerate(poses)]
                ok = [t for t in trials if t[0]]
                out[name][f"{mode} {error:g}"] = {
                    "successes": len(ok), "trials": len(trials),
                    "mean_steps_success": float(np.mean([t[1] for t in ok])) if ok else None,
                    "final_abs_yaw_deg": float(np.median([abs(t[2]) for t in trials]))}
                print(f"{name} {mode:10s} {error:4g}°: {len(ok)}/{len(trials)}", flush=True)
        env.close()
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("docs/results/table4/diagnosis"))
    parser.add_argument("--name", default=None, help="output file stem (default: the subcommand)")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("demos")
    p.add_argument("stores", nargs="+", type=Path)
    for name in ("failures", "probe", "execution"):
        p = sub.add_parser(name)
        p.add_argument("runs", nargs="+", type=Path)
        p.add_argument("--trials", type=int, default=30)
        if name == "execution":
            p.add_argument("--modes", default="receding,chunk:3,chunk:5,ensemble")
    p = sub.add_parser("pixels")
    p.add_argument("connectors", nargs="+")
    p.add_argument("--poses", type=int, default=600)
    p.add_argument("--size", type=int, default=96)
    p = sub.add_parser("supervised")
    p.add_argument("store", type=Path)
    p.add_argument("--strides", default="2222,2211", help="comma-separated conv strides of the cpu encoder")
    p.add_argument("--epochs", type=int, default=3)
    p = sub.add_parser("contact-yaw")
    p.add_argument("connectors", nargs="+")
    p.add_argument("--trials", type=int, default=6)
    p.add_argument("--errors", default="1,1.5,2,3,4", help="yaw errors at the mouth, degrees")
    p.add_argument("--modes", default="hold,release,release-8N")
    args = parser.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    result = {"demos": cmd_demos, "failures": cmd_failures, "probe": cmd_probe, "execution": cmd_execution,
              "contact-yaw": cmd_contact_yaw, "pixels": cmd_pixels, "supervised": cmd_supervised}[args.command](args)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"{args.name or args.command}.json"
    path.write_text(json.dumps({"argv": sys.argv, "result": result}, indent=2, default=float) + "\n")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
