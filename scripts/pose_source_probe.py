"""What a pose-input policy does with a perfect estimate (issue 37): its own estimate or the twin's truth.

The budget's ``hindsight pose input`` row feeds the pose head's estimate to the action head and
inserts 61 % of D, where the ``oracle exact`` row, trained and run on the true pose, inserts 79 %.
Either the estimate's errors on new poses are the difference, or the action head trained on
in-sample estimates does not act on a pose as the oracle's does. This probe re-runs a trained
``--pose-head input`` run on the same fresh poses as its cell twice: with its own estimate (which
must give the cell's result again, pose by pose) and with the twin's true (dx, dy, dyaw) in the
estimate's place (``PolicyNetwork.pose_override``; the twin's privileged pose, so analysis only).

    .venv/bin/python scripts/pose_source_probe.py RUN --seed 1000 --trials 100 --json OUT.json

The labels the head learned are in the world frame and the truth is in the socket frame; they
differ by the socket's yaw tolerance, a few per cent of an offset (data/hindsight.py).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from connector_bc.data.inputs import oracle_channels
from connector_bc.evaluation.runs import evaluate_run
from connector_bc.evaluation.stats import mcnemar, wilson

NO_NOISE = (0.0, 0.0)


class TruePoseController:
    """The run's controller, with the twin's true pose in place of the pose head's estimate."""

    def __init__(self, controller, network) -> None:
        self.controller, self.network = controller, network
        self._rng = np.random.default_rng(0)  # unused: no noise

    def reset(self) -> None:
        self.controller.reset()

    def select_action(self, obs, info=None):
        relative = np.asarray(info["privileged"]["relative_pose"], np.float64).reshape(4)
        truth = oracle_channels(relative, NO_NOISE, self._rng)  # mm, mm, deg: the labels' units
        self.network.pose_override = torch.as_tensor(truth, dtype=torch.float32)[None]
        try:
            return self.controller.select_action(obs, info)
        finally:
            self.network.pose_override = None


class EstimateErrorRecorder:
    """The run's controller unchanged, recording at every step its pose estimate's error against the
    twin's truth (mm, mm, deg): how precisely the head sees on the states the policy itself visits."""

    def __init__(self, controller, network) -> None:
        self.controller, self.episodes = controller, []
        self._last = None
        self._rng = np.random.default_rng(0)
        network.pose.register_forward_hook(lambda _m, _i, out: setattr(self, "_last", out.detach()))

    def reset(self) -> None:
        self.controller.reset()
        self.episodes.append([])

    def select_action(self, obs, info=None):
        self._last = None
        action = self.controller.select_action(obs, info)
        if self._last is not None:
            relative = np.asarray(info["privileged"]["relative_pose"], np.float64).reshape(4)
            truth = oracle_channels(relative, NO_NOISE, self._rng)
            self.episodes[-1].append(self._last[0].numpy() - truth)
        return action


def estimate_errors(recorder: EstimateErrorRecorder, episodes: list[dict]) -> dict[str, dict[str, float]]:
    """RMSE per channel over every step, the successful episodes' steps and the failed episodes' steps."""
    out = {}
    for name, keep in (("all", lambda ok: True), ("successes", lambda ok: ok), ("failures", lambda ok: not ok)):
        steps = [np.stack(errs) for errs, e in zip(recorder.episodes, episodes) if errs and keep(e["success"])]
        if steps:
            rmse = np.sqrt((np.concatenate(steps) ** 2).mean(0))
            out[name] = {"dx_mm": float(rmse[0]), "dy_mm": float(rmse[1]), "dyaw_deg": float(rmse[2]),
                         "steps": int(sum(len(s) for s in steps))}
    return out


def _network(controller):
    """The run's PolicyNetwork: the controller is the BCPolicy itself under the paper's receding
    horizon, the only mode this probe runs (evaluate_run without an execution mode or residual)."""
    network = getattr(controller, "network", None)
    if network is None:
        raise ValueError(f"{type(controller).__name__}: not a BC policy, so there is no pose estimate to override")
    return network


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--seed", type=int, required=True, help="the fresh poses' seed (a budget cell's: 1000 + s)")
    parser.add_argument("--trials", type=int, default=100)
    parser.add_argument("--json", type=Path, required=True)
    parser.add_argument("--estimate-only", action="store_true",
                        help="only the pass on its own estimate, with the estimate's errors (no truth pass)")
    args = parser.parse_args()
    torch.set_num_threads(1)

    runs, recorders = {}, []

    def record(controller, _name):
        recorders.append(EstimateErrorRecorder(controller, _network(controller)))
        return recorders[-1]

    for source in ("estimate",) if args.estimate_only else ("estimate", "truth"):
        wrap = record if source == "estimate" else (lambda c, _name: TruePoseController(c, _network(c)))
        runs[source] = evaluate_run(args.run, args.trials, seed=args.seed, progress=True, wrap=wrap)
        print(f"{source}: {runs[source]['successes']}/{runs[source]['trials']}, failures {runs[source]['failures']}",
              flush=True)
    errors = estimate_errors(recorders[0], runs["estimate"]["episodes"])
    print(f"the estimate's RMSE on its own rollouts: {json.dumps(errors)}", flush=True)
    if args.estimate_only:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"run": str(args.run), "seed": args.seed, "estimate_errors": errors,
                                         "episodes": {"estimate": runs["estimate"]["episodes"]}}, indent=1))
        return
    test = mcnemar([e["success"] for e in runs["truth"]["episodes"]], [e["success"] for e in runs["estimate"]["episodes"]])
    summary = {source: {"sr": 100 * r["successes"] / r["trials"], "ci95": [100 * v for v in wilson(r["successes"], r["trials"])],
                        "successes": r["successes"], "trials": r["trials"], "failures": r["failures"]}
               for source, r in runs.items()}
    summary["truth - estimate"] = {"points": summary["truth"]["sr"] - summary["estimate"]["sr"],
                                   "only_truth": test.only_a, "only_estimate": test.only_b, "p": test.p_value}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"run": str(args.run), "seed": args.seed, "summary": summary,
                                     "estimate_errors": errors,
                                     "episodes": {s: r["episodes"] for s, r in runs.items()}}, indent=1))
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
