"""Issue 38's comparison, ``connector-bc study pretrained``: the ImageNet EfficientNet-Lite0 of its
PyPI package (policy/lite0.py) against the same network from random init and the ``cpu``
preset, on the car door and D under ``hardware``, k = h = 10, 100 fresh poses per seed shared by
every row of a seed (the error budget's poses: its reference row *is* the ``cpu preset`` row here,
one cell for both).

| row | vision | px | trained | scales |
|---|---|---|---|---|
| cpu preset | small_cnn, spatial softmax | 96 | all | every |
| Lite0 ImageNet frozen | efficientnet_lite0, IMAGENET | 224 | the per-frame projection | every |
| Lite0 random init frozen | efficientnet_lite0, random | 224 | the per-frame projection | every |
| Lite0 ImageNet fine-tuned | efficientnet_lite0, IMAGENET, stem re-initialised | 224 | all | paper |
| Lite0 ImageNet fine-tuned, RGB-mean stem | the same, stem from the RGB mean | 224 | all | paper |
| Lite0 random init fine-tuned | efficientnet_lite0, random | 224 | all | paper |
| budget's best: pose head input | the cpu preset with ``--pose-head input`` | 96 | all | every |

Fine-tuning at 224 px costs about 3,500-3,900 s per epoch on one CPU thread of the 2-core VM
(benchmarks/lite0_cost.py, 16-33x the small CNN's), about 10 h per 10-epoch cell, so those rows
run at the ``paper`` scale (a GPU) only; the frozen rows are the affordable ones on a CPU (the
issue's own fallback). Lite0 is not in the paper's Table I (its EfficientNets are V2-S, 84.4 %,
and V2-M, 78.9 %). The error budget's best rows read the true pose (the oracle), which no robot
gives; the fourth row is its best admissible one, the hindsight pose head fed to the action head
(issue 37: +12 points on D over 3 seeds, level on the car door). It is the budget's own cell, on
the same poses, so it costs nothing here.
"""

from __future__ import annotations

from dataclasses import dataclass

PRETRAINED_IMAGE_SIZE = 224


@dataclass(frozen=True)
class PretrainedRow:
    label: str
    vision: str = "efficientnet_lite0"
    pretrained: str | None = "IMAGENET"
    frozen: bool = True
    stem_init: str = "reinit"
    image_size: int | None = PRETRAINED_IMAGE_SIZE
    """None: the scale's (the cpu preset's 96 px)."""
    gpu_only: bool = False
    """Planned at the paper scale only (module docstring)."""
    pose_head: str = "off"
    """``train --pose-head``: the budget's hindsight pose head (policy/pose_head.py)."""


PRETRAINED_ROWS: tuple[PretrainedRow, ...] = (
    PretrainedRow("cpu preset", vision="small_cnn", pretrained=None, frozen=False, image_size=None),
    PretrainedRow("Lite0 ImageNet frozen"),
    PretrainedRow("Lite0 random init frozen", pretrained=None),
    PretrainedRow("Lite0 ImageNet fine-tuned", frozen=False, gpu_only=True),
    PretrainedRow("Lite0 ImageNet fine-tuned, RGB-mean stem", frozen=False, stem_init="rgb_mean", gpu_only=True),
    PretrainedRow("Lite0 random init fine-tuned", pretrained=None, frozen=False, gpu_only=True),
    PretrainedRow("budget's best: pose head input", vision="small_cnn", pretrained=None, frozen=False, image_size=None,
                  pose_head="input"),
)
REFERENCE_ROW = "cpu preset"

__all__ = ["PRETRAINED_IMAGE_SIZE", "PRETRAINED_ROWS", "REFERENCE_ROW", "PretrainedRow"]
