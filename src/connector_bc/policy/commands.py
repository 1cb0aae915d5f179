"""CLI commands of the policy package: ``model-info`` and ``export-onnx``.

Heavy modules (torch, torchvision, onnx) are imported inside the functions.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import tyro


@dataclass
class ModelInfoArgs:
    """Parameter count, feature sizes and FLOPs per step of a policy network (no weights needed)."""

    preset: str = "cpu"
    """Base preset (cpu | paper | tiny); the flags below override its fields."""
    vision: str | None = None
    """Vision backbone name (a torchvision name or small_cnn)."""
    sensor: str | None = None
    """Sensor backbone: feedforward | lstm | cnn1d | rocket."""
    head: str | None = None
    """Action head: feedforward | transformer_encoder | transformer_full."""
    history: int | None = None
    """k, history length."""
    horizon: int | None = None
    """h, prediction horizon."""
    image_size: int | None = None
    """Image side in px."""
    readout: str | None = None
    """small_cnn readout: spatial_softmax | flatten | gap."""
    flops: bool = True
    """Count FLOPs of one forward pass at batch 1."""
    json: bool = False
    """Print one JSON object instead of text."""


def info_config(args: ModelInfoArgs):
    """The PolicyConfig that ``args`` describe."""
    import dataclasses

    from connector_bc.policy.presets import get_preset

    cfg = get_preset(args.preset)
    vision = cfg.vision
    if args.vision is not None:
        vision = dataclasses.replace(vision, name=args.vision)
    if args.readout is not None:
        vision = dataclasses.replace(vision, readout=args.readout)
    top = {k: v for k, v in (("history", args.history), ("horizon", args.horizon), ("image_size", args.image_size)) if v is not None}
    return dataclasses.replace(
        cfg,
        vision=vision,
        sensor=dataclasses.replace(cfg.sensor, name=args.sensor) if args.sensor else cfg.sensor,
        head=dataclasses.replace(cfg.head, name=args.head) if args.head else cfg.head,
        **top,
    )


def model_summary(config, flops: bool = True) -> dict:
    """Parameter counts (total and per part), feature sizes and FLOPs per step of ``config``."""
    from connector_bc.policy.model import build_meta_network, count_parameters, flops_per_step

    net = build_meta_network(config)
    summary = {
        "config": config.to_dict(),
        "parameters": count_parameters(net),
        "trainable_parameters": count_parameters(net, trainable_only=True),
        "parameters_by_part": {part: count_parameters(getattr(net, part)) for part in ("vision", "sensor", "head")},
        "features": net.feature_sizes(),
    }
    if flops:
        summary["flops_per_step"] = flops_per_step(net)
    return summary


def model_info(argv: list[str], prog: str) -> int:
    import json

    args = tyro.cli(ModelInfoArgs, args=argv, prog=prog)
    try:
        config = info_config(args)
    except ValueError as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return 2
    summary = model_summary(config, flops=args.flops)
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    c, f, parts = config, summary["features"], summary["parameters_by_part"]
    lines = [
        f"policy: vision={c.vision.name} sensor={c.sensor.name} head={c.head.name} "
        f"k={c.history} h={c.horizon} image={c.image_size}px",
        f"parameters: {summary['parameters']:,}",
        f"  vision {parts['vision']:>13,}   features {f['vision']}",
        f"  sensor {parts['sensor']:>13,}   features {f['sensor']}",
        f"  head   {parts['head']:>13,}   {f['feature']} -> {c.horizon} x 6",
    ]
    if "flops_per_step" in summary:
        lines.append(f"FLOPs per step: {summary['flops_per_step'] / 1e9:.3f} G (batch 1; 2 FLOPs per multiply-add)")
    print("\n".join(lines))
    return 0


@dataclass
class ExportOnnxArgs:
    """Export a trained run's policy network to ONNX (inputs: normalised images (1, k, H, W) and
    wrench (1, k, 6); output: actions (1, h, 6))."""

    run: Annotated[Path, tyro.conf.Positional]
    """A checkpoint directory (config.json + model.safetensors) or a run directory holding one."""
    out: Path | None = None
    """Output .onnx path (default: <checkpoint>/policy.onnx)."""
    check: bool = True
    """Compare onnxruntime against torch on a random input."""


def export_onnx(argv: list[str], prog: str) -> int:
    args = tyro.cli(ExportOnnxArgs, args=argv, prog=prog)
    import numpy as np
    import torch

    from connector_bc.policy.checkpoint import CheckpointError, load_network, resolve_checkpoint
    from connector_bc.policy.export import INPUT_NAMES, export_onnx as export, onnx_session

    try:
        ckpt = resolve_checkpoint(args.run)
        _, _, network = load_network(ckpt)
    except CheckpointError as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return 2
    path = export(network, args.out or ckpt / "policy.onnx")
    print(f"wrote {path}")
    if args.check:
        gen = torch.Generator().manual_seed(0)
        inputs = [torch.randn(x.shape, generator=gen) for x in network.example_inputs(1)]
        with torch.no_grad():
            ref = network.eval()(*inputs).numpy()
        out = onnx_session(path).run(None, {n: x.numpy() for n, x in zip(INPUT_NAMES, inputs)})[0]
        err = float(np.abs(out - ref).max())
        print(f"onnxruntime vs torch: max abs difference {err:.2e}")
        if err > 1e-4:
            print(f"{prog}: ONNX output differs from torch by {err:.2e} > 1e-4", file=sys.stderr)
            return 1
    return 0


__all__ = ["ExportOnnxArgs", "ModelInfoArgs", "export_onnx", "info_config", "model_info", "model_summary"]
