"""Inference latency of the policy presets, batch 1, one control step at a time.

For each preset it times ``BCPolicy.select_action`` (normalise, roll the k-step history, forward,
clip the first action) in torch, and the same step with the network exported to ONNX and run by
onnxruntime, and prints median, p99 and worst-case latency in ms. Networks are randomly
initialised (latency does not depend on the weights). torch's intra-op threads and onnxruntime's
``intra_op_num_threads`` are both set to ``--threads`` and printed.

    python benchmarks/inference_latency.py                       # cpu + paper, 1,000 steps each
    python benchmarks/inference_latency.py --steps 200 --paper-steps 50

ACT and Diffusion Policy (issue 18; ``--kinds``): the same step for ``train --policy act`` and
``--policy diffusion`` at each preset, in torch (no ONNX export: DDIM is a loop). Every step plans
(receding horizon), so the numbers are the worst case of any execution mode: with ``--execute n:8``
only one step in eight plans. Diffusion Policy is timed at each DDIM step count of
``--ddim-steps``, and the script says which counts hold the 50 ms deadline (the worst step below it).

    python benchmarks/inference_latency.py --presets cpu --kinds act diffusion --backends torch --steps 200
"""

from __future__ import annotations

import platform
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tyro


@dataclass
class Args:
    presets: tuple[str, ...] = ("cpu", "paper")
    """Presets to time."""
    steps: int = 1000
    """Timed steps per preset and backend."""
    paper_steps: int | None = None
    """Timed steps for the paper preset (default: --steps); it costs ~0.2 s a step on 2 CPU cores."""
    warmup: int = 20
    """Untimed steps first."""
    threads: int = 1
    """torch.set_num_threads and onnxruntime intra_op_num_threads. 1 by default: on the shared 2-core
    machines one thread gave lower median and worst case than 2 for both presets."""
    backends: tuple[str, ...] = ("torch", "onnxruntime")
    """torch | onnxruntime (onnxruntime for bc only)."""
    kinds: tuple[str, ...] = ("bc", "act", "diffusion")
    """Policy kinds (train --policy) to time."""
    ddim_steps: tuple[int, ...] = (4, 8, 10, 16)
    """diffusion only: DDIM inference step counts to time."""
    deadline_ms: float = 50.0
    """The control deadline (20 Hz): which DDIM step counts keep the worst step below it."""


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


class OnnxStep:
    """select_action with the network in onnxruntime: same normalisation and history as BCPolicy."""

    def __init__(self, policy, path: Path, threads: int) -> None:
        from connector_bc.policy.export import onnx_session

        c, s = policy.config, policy.stats
        self.session = onnx_session(path, threads)
        self.images = np.zeros((1, c.history, c.image_size, c.image_size), np.float32)
        self.wrench = np.zeros((1, c.history, 6), np.float32)
        self.w_mean, self.w_std = np.asarray(s.wrench_mean, np.float32), np.asarray(s.wrench_std, np.float32)
        self.i_mean, self.i_std = np.float32(s.image_mean), np.float32(s.image_std)

    def __call__(self, obs: dict) -> np.ndarray:
        self.images[0, :-1] = self.images[0, 1:]
        self.images[0, -1] = (obs["image"].astype(np.float32) - self.i_mean) / self.i_std
        self.wrench[0, :-1] = self.wrench[0, 1:]
        self.wrench[0, -1] = (obs["wrench"] - self.w_mean) / self.w_std
        chunk = self.session.run(None, {"images": self.images, "wrench": self.wrench})[0]  # (1, h, 6)
        return np.clip(chunk[0, 0], -1.0, 1.0)


def time_steps(step, observations: list[dict], steps: int, warmup: int) -> np.ndarray:
    for i in range(warmup):
        step(observations[i % len(observations)])
    out = np.empty(steps)
    for i in range(steps):
        obs = observations[i % len(observations)]
        t0 = time.perf_counter()
        step(obs)
        out[i] = time.perf_counter() - t0
    return out * 1e3  # ms


def main(args: Args) -> None:
    import onnxruntime
    import torch

    from connector_bc.policy.export import export_onnx
    from connector_bc.policy.presets import get_preset
    from connector_bc.policy.runtime import BCPolicy

    torch.set_num_threads(args.threads)
    print(f"machine: {cpu_name()}, {__import__('os').cpu_count()} logical cores, no GPU")
    print(
        f"torch {torch.__version__} (torch.set_num_threads({args.threads})), "
        f"onnxruntime {onnxruntime.__version__} (intra_op_num_threads={args.threads}); batch 1"
    )
    rows = []
    for name in args.presets:
        if "bc" not in args.kinds:
            break
        torch.manual_seed(0)
        policy = BCPolicy(get_preset(name)).eval()
        size = policy.config.image_size
        rng = np.random.default_rng(0)
        observations = [
            {"image": rng.integers(0, 256, (size, size), dtype=np.uint8), "wrench": rng.normal(size=6).astype(np.float32)}
            for _ in range(32)
        ]
        steps = args.paper_steps if (name == "paper" and args.paper_steps) else args.steps
        for backend in args.backends:
            if backend == "torch":
                policy.reset()
                ms = time_steps(policy.select_action, observations, steps, args.warmup)
            elif backend == "onnxruntime":
                with tempfile.TemporaryDirectory() as tmp:
                    path = export_onnx(policy.network, Path(tmp) / "policy.onnx")
                    ms = time_steps(OnnxStep(policy, path, args.threads), observations, steps, args.warmup)
            else:
                raise SystemExit(f"unknown backend {backend!r}; known: torch, onnxruntime")
            rows.append((name, "bc", backend, steps, np.median(ms), np.percentile(ms, 99), ms.max()))
    rows += kind_rows(args)
    print()
    print("| preset | policy | backend | steps | median (ms) | p99 (ms) | worst (ms) | parameters |")
    print("|---|---|---|---|---|---|---|---|")
    for name, kind, backend, steps, med, p99, worst, *params in rows:
        print(f"| {name} | {kind} | {backend} | {steps} | {med:.2f} | {p99:.2f} | {worst:.2f} | "
              f"{f'{params[0]:,}' if params else '—'} |")
    for name in args.presets:
        ddim = [(int(kind.split()[-1]), worst) for n, kind, _, _, _, _, worst, *_ in rows
                if n == name and kind.startswith("diffusion")]
        if ddim:
            held = [s for s, worst in ddim if worst < args.deadline_ms]
            print(f"\n{name}: Diffusion Policy holds the {args.deadline_ms:g} ms deadline (worst step) at DDIM steps "
                  f"{', '.join(map(str, held)) or 'none of ' + ', '.join(str(s) for s, _ in ddim)}")


def kind_rows(args: Args) -> list[tuple]:
    """ACT and Diffusion Policy rows (torch): (preset, policy, backend, steps, median, p99, worst, params)."""
    import torch

    from connector_bc.policy.model import count_parameters
    from connector_bc.policy.presets import get_preset
    from connector_bc.policy.runtime import BCPolicy

    rows = []
    for name in args.presets:
        for kind in (k for k in args.kinds if k != "bc"):
            torch.manual_seed(0)
            policy = BCPolicy(get_preset(name, kind=kind)).eval()
            size = policy.config.image_size
            rng = np.random.default_rng(0)
            observations = [{"image": rng.integers(0, 256, (size, size), dtype=np.uint8),
                             "wrench": rng.normal(size=6).astype(np.float32)} for _ in range(32)]
            steps = args.paper_steps if (name == "paper" and args.paper_steps) else args.steps
            variants = [(f"act h={policy.config.horizon}", None)] if kind == "act" else \
                [(f"diffusion h={policy.config.horizon} DDIM {s}", s) for s in args.ddim_steps]
            for label, ddim in variants:
                if ddim is not None:
                    policy.network.set_inference_steps(ddim)
                policy.reset()
                ms = time_steps(policy.select_action, observations, steps, args.warmup)
                rows.append((name, label, "torch", steps, np.median(ms), np.percentile(ms, 99), ms.max(),
                             count_parameters(policy.network)))
    return rows


if __name__ == "__main__":
    main(tyro.cli(Args))
