"""Scales of a study: the paper's exact protocol, and documented reductions of it.

A :class:`Scale` holds every number a study takes from the protocol (image size, backbones,
grids, N, J, seeds, epochs, sweeps). ``reductions`` lists, in words, each place where a scale
departs from the paper; the report prints them in its header, so nobody mistakes one scale for
another.

| scale   | vision                                   | px  | seeds | J  | epochs | demos (108 / 300) | for                |
|---------|------------------------------------------|-----|-------|----|--------|-------------------|--------------------|
| `paper` | regnet_x_3_2gf (Table I: all 25)         | 224 | 0,1,2 | 30 | 10     | 3x6x6 / 3x10x10   | a GPU / Ray cluster |
| `cpu`   | small_cnn, spatial-softmax (`cpu` preset) | 96  | 0,1,2 | 30 | 10     | 3x6x6 / 3x10x10   | a 2-core CPU        |
| `tiny`  | small_cnn 8-8 (`tiny` preset), connector D | 32  | 0     | 2  | 1      | 3 / 3             | tests               |

``cpu`` backbones (Table I): torchvision models train at 37-57 samples/s at 96 px on the 2-core dev
box versus ~350-500 for small_cnn (policy/presets.py), so the 25-model sweep (75 cells of hours
each) is out of reach. The ``cpu`` table compares the three small_cnn readouts (spatial_softmax,
flatten, gap) and :data:`TABLE1_SUBSET`, six torchvision CNNs of different families with the lowest
FLOPs (issue 15), at 64 px (about 2.25x fewer FLOPs than at 96 px) on their own 64 px dataset. All
other protocol numbers (seeds, J, N, epochs, lr, batch, val-MSE selection, grids, k and h of each
study) are the paper's.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field


TABLE1_SUBSET: tuple[str, ...] = ("mobilenet_v3_small", "shufflenet_v2_x0_5", "squeezenet1_1", "mnasnet0_5",
                                   "regnet_x_400mf", "resnet18")
"""The ``cpu`` scale's torchvision rows of Table I (issue 15): the lowest-FLOP model of six families."""


@dataclass(frozen=True)
class Backbone:
    """One row of the backbones study: a registered vision backbone, with an image size when it
    differs from the scale's and a readout for small_cnn."""

    vision: str
    readout: str | None = None
    image_size: int | None = None
    pretrained: str | None = None
    """A custom backbone's own weights (efficientnet_lite0: IMAGENET); torchvision rows take the scale's."""
    frozen: bool = False

    @property
    def label(self) -> str:
        parts = [self.vision] + ([self.readout] if self.readout else [])
        if self.pretrained or self.frozen:
            parts.append(f"{self.pretrained or 'random init'}" + (" frozen" if self.frozen else ""))
        if self.image_size:
            parts.append(f"{self.image_size}px")
        return " / ".join(parts)


def _torchvision_backbones() -> tuple[Backbone, ...]:
    from connector_bc.policy.vision import TORCHVISION_BACKBONES

    return tuple(Backbone(name) for name in TORCHVISION_BACKBONES)


@dataclass(frozen=True)
class Scale:
    name: str
    preset: str
    """Policy preset (connector_bc.policy.presets) that every cell starts from."""
    image_size: int
    vision: str | None
    """The default vision backbone (None: the preset's)."""
    pretrained: str | None
    """torchvision Weights member for torchvision backbones (None: random init)."""
    backbones: tuple[Backbone, ...] | None
    """Table I rows; None = the 25 torchvision backbones."""
    seeds: tuple[int, ...] = (0, 1, 2)
    trials: int = 30
    """J test trials per cell (on the dataset's stored test poses)."""
    test_poses: int = 30
    """Test poses stored in every dataset (at least ``trials``), so --trials does not change the data."""
    epochs: int = 10
    select_by: str = "val-mse"
    car_door: str = "car_door"
    """The connector of the car-door studies (Table I-III, Figs. 3-4)."""
    connectors: tuple[str, ...] = ("A", "B", "C", "D")
    grid_108: str = "3,6,6"
    grid_300: str = "3,10,10"
    val_108: int = 10
    val_300: int = 30
    connectors_grid: str = "3,10,10"
    """Table IV's demo grid per connector (the paper: 300 demos, N = 30)."""
    connectors_val: int = 30
    history_values: tuple[int, ...] = (1, 3, 5, 7, 10)
    horizon_values: tuple[int, ...] = (1, 3, 5, 7, 10)
    demo_counts: tuple[int, ...] = (10, 25, 50, 75, 100, 200, 300)
    sensors: tuple[str, ...] = ("feedforward", "lstm", "rocket", "cnn1d")
    heads: tuple[str, ...] = ("feedforward", "transformer_full", "transformer_encoder")
    latency_steps: int = 200
    """Timed select_action steps per cell for t_inf,max (after 20 warm-up steps)."""
    cpus_per_cell: float = 1
    gpus_per_cell: float = 0
    """Ray resources per cell."""
    realism: str = "ideal"
    """The twin's realism profile for every cell (sim/realism.py); part of each dataset's key."""
    eval_poses: str = "fresh"
    """fresh: each seed's J test poses drawn from their own stream (seed FRESH_SEED + s, experiments/
    cells.py), shared by every row of that seed, so rows pair within a seed and seeds add poses;
    stored: the dataset's J stored test poses, one set for every seed and row (the mode every cell
    before issue 39 ran in, kept to re-read them)."""
    reductions: tuple[str, ...] = field(default=())
    """How this scale departs from the paper's protocol, one line each."""

    def backbone_rows(self) -> tuple[Backbone, ...]:
        return self.backbones if self.backbones is not None else _torchvision_backbones()

    def with_overrides(self, *, seeds: tuple[int, ...] | None = None, trials: int | None = None,
                       random_init: bool = False, realism: str | None = None,
                       backbones: tuple[str, ...] | None = None, eval_poses: str | None = None) -> Scale:
        """The scale with the command line's --seeds / --trials / --random-init / --backbones; each
        departure from the paper is added to ``reductions``."""
        changes: dict = {}
        notes = list(self.reductions)
        if backbones is not None:
            rows = self.backbone_rows()
            unknown = sorted(set(backbones) - {b.vision for b in rows})
            if unknown or not backbones:
                raise ValueError(f"--backbones {','.join(backbones)!r}: {', '.join(unknown) or 'none given'} not "
                                 f"in the scale's Table I rows; known: {', '.join(dict.fromkeys(b.vision for b in rows))}")
            kept = tuple(b for b in rows if b.vision in backbones)
            if len(kept) < len(rows):  # a compute budget, not the protocol: said in the header
                changes["backbones"] = kept
                left = [b.label for b in rows if b not in kept]
                notes.append(f"Table I: only {', '.join(b.label for b in kept)} run; not run: {', '.join(left)}")
        if seeds is not None and tuple(seeds) != self.seeds:
            changes["seeds"] = tuple(seeds)
            notes.append(f"seeds {','.join(map(str, seeds))} instead of {','.join(map(str, self.seeds))}")
        if trials is not None and trials != self.trials:
            changes["trials"] = trials
            notes.append(f"J = {trials} test trials per cell instead of {self.trials}")
        if realism is not None:
            from connector_bc.sim.realism import resolve_realism

            changes["realism"] = resolve_realism(realism).spec  # the twin, not a departure from the paper
        if eval_poses is not None:
            if eval_poses not in ("fresh", "stored"):
                raise ValueError(f"--eval-poses {eval_poses!r}: expected fresh or stored")
            changes["eval_poses"] = eval_poses  # how it is tested, said in the header
        if random_init and self.pretrained is not None:
            changes["pretrained"] = None
            notes.append("randomly initialised backbones instead of pretrained weights")
        return dataclasses.replace(self, **changes, reductions=tuple(notes)) if changes else self

    def header(self, trials: int | None = None) -> list[str]:
        """The lines the report prints above every table; ``trials``: the J every cell of the study
        ran with, where the study sets its own (the budget's 100 fresh poses)."""
        from connector_bc.policy.presets import get_preset

        vision = self.vision
        if vision is None:
            preset = get_preset(self.preset).vision
            vision = f"{preset.name} {'-'.join(map(str, preset.channels))} / {preset.readout}"
        init = f"pretrained {self.pretrained}" if self.pretrained else "random init"
        lines = [f"scale `{self.name}`: preset {self.preset}, {self.image_size} px, vision {vision} ({init}), "
                 f"seeds {','.join(map(str, self.seeds))}, J = {trials or self.trials} test trials per cell, epochs "
                 f"{self.epochs}, checkpoint selection by {self.select_by}, realism profile {self.realism}",
                 "test poses: " + ("fresh per seed (seed 1000 + s), shared by every row of a seed"
                                   if self.eval_poses == "fresh" else
                                   "the dataset's stored poses, one set for every seed and row")]
        if self.reductions:
            lines += ["reductions from the paper's protocol:"] + [f"- {r}" for r in self.reductions]
        else:
            lines.append("the paper's protocol, no reductions (the twin instead of the real robot)")
        return lines


SCALES: dict[str, Scale] = {
    "paper": Scale(
        name="paper", preset="paper", image_size=224, vision="regnet_x_3_2gf", pretrained="DEFAULT",
        backbones=None, cpus_per_cell=4, gpus_per_cell=1,
    ),
    "cpu": Scale(
        name="cpu", preset="cpu", image_size=96, vision=None, pretrained=None,
        backbones=(Backbone("small_cnn", "spatial_softmax"), Backbone("small_cnn", "flatten"),
                   Backbone("small_cnn", "gap"), *(Backbone(name, image_size=64) for name in TABLE1_SUBSET),
                   # not in the paper's list: the one ImageNet checkpoint that installs offline (issue 38)
                   Backbone("efficientnet_lite0", image_size=64, pretrained="IMAGENET", frozen=True)),
        reductions=(
            "vision backbone small_cnn 32-64-64-64 with a spatial-softmax readout (the `cpu` preset) "
            "instead of regnet_x_3_2gf, randomly initialised",
            "96 x 96 px images instead of 224 x 224",
            "Table I: small_cnn with its three readouts (spatial_softmax, flatten, gap) and a subset of six "
            "low-FLOP torchvision backbones of different families (" + ", ".join(TABLE1_SUBSET) + ") at 64 px, "
            "randomly initialised (no weights can be downloaded), instead of the 25 pretrained backbones at 224 px; "
            "and, not from the paper's list, efficientnet_lite0 with its PyPI package's ImageNet weights, frozen, "
            "at 64 px",
        ),
        # Table IV keeps the paper's 300 demos (3x10x10, N = 30): the error budget's `300 demos` row
        # beat the 108-demo reduction on every connector under `hardware` (issue 37, README)
    ),
    "tiny": Scale(
        name="tiny", preset="tiny", image_size=32, vision=None, pretrained=None,
        backbones=(Backbone("small_cnn", "spatial_softmax"), Backbone("small_cnn", "gap")),
        seeds=(0,), trials=2, test_poses=2, epochs=1, car_door="D", connectors=("D",),
        grid_108="1,1,3", grid_300="1,1,3", val_108=1, val_300=1,
        connectors_grid="1,1,3", connectors_val=1,
        history_values=(1, 2), horizon_values=(1, 2), demo_counts=(1, 3),
        sensors=("feedforward", "lstm"), heads=("feedforward", "transformer_encoder"), latency_steps=5,
        reductions=(
            "a smoke test, not a result: connector D instead of the car door, 3 demos, N = 1, the `tiny` "
            "preset (small_cnn 8-8, 32 px), 1 epoch, 1 seed, J = 2, shortened sweeps",
        ),
    ),
}


def get_scale(name: str) -> Scale:
    try:
        return SCALES[name]
    except KeyError:
        raise ValueError(f"unknown scale {name!r}; known: {', '.join(SCALES)}") from None


__all__ = ["SCALES", "Backbone", "Scale", "get_scale"]
