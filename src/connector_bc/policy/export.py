"""ONNX export of the policy network.

The ONNX graph is :class:`PolicyNetwork` alone: inputs ``images`` (1, k, H, W) float32 and
``wrench`` (1, k, 6) float32, both z-normalised (normalisation and the history buffer stay in
Python, see :mod:`connector_bc.policy.runtime`); output ``actions`` (1, h, 6), unclipped. Uses
torch's TorchScript-based exporter (``dynamo=False``; the dynamo exporter needs ``onnxscript``,
which is not a dependency).
"""

from __future__ import annotations

import copy
import warnings
from pathlib import Path

import torch

from connector_bc.policy.model import PolicyNetwork

INPUT_NAMES = ("images", "wrench")
OUTPUT_NAMES = ("actions",)
OPSET = 17


def export_onnx(network: PolicyNetwork, path: str | Path, opset: int = OPSET) -> Path:
    """Write ``network`` (eval mode, CPU copy) as ONNX to ``path``; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    net = copy.deepcopy(network).cpu().eval()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # deprecation / tracer warnings of the legacy exporter
        torch.onnx.export(
            net,
            net.example_inputs(1),
            str(path),
            input_names=list(INPUT_NAMES),
            output_names=list(OUTPUT_NAMES),
            opset_version=opset,
            dynamo=False,
        )
    return path


def onnx_session(path: str | Path, threads: int | None = None):
    """An onnxruntime CPU InferenceSession for an exported policy."""
    import onnxruntime as ort

    options = ort.SessionOptions()
    if threads is not None:
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
    return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])


def load_onnx_policy(run: str | Path, threads: int = 1):
    """A trained run as a Controller whose network runs in onnxruntime: the same history buffer,
    normalisation and clipping as the torch policy (:class:`BCPolicy`), only ``_run`` differs.
    Uses ``RUN/model.onnx`` when `export-onnx` wrote one, else exports next to the checkpoint."""
    import numpy as np

    from connector_bc.policy.checkpoint import resolve_checkpoint
    from connector_bc.policy.runtime import BCPolicy

    checkpoint = resolve_checkpoint(run)
    torch_policy = BCPolicy.load(checkpoint, "cpu")
    path = Path(run) / "model.onnx"
    if not path.is_file():
        path = export_onnx(torch_policy.network, Path(checkpoint) / "model.onnx")
    session = onnx_session(path, threads=threads)

    class OnnxPolicy(BCPolicy):
        def _run(self, images: torch.Tensor, wrench: torch.Tensor) -> torch.Tensor:
            feeds = {"images": images.cpu().numpy().astype(np.float32), "wrench": wrench.cpu().numpy().astype(np.float32)}
            return torch.from_numpy(session.run(list(OUTPUT_NAMES), feeds)[0])

    return OnnxPolicy(torch_policy.config, torch_policy.stats, torch_policy.network)


__all__ = ["INPUT_NAMES", "OPSET", "OUTPUT_NAMES", "export_onnx", "load_onnx_policy", "onnx_session"]
