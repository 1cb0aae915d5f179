"""Start-pose planner (paper §III-C): the training grid, the validation and the test poses.

A pose is ``(dx, dy, dz, dyaw)`` of the plug tip relative to the socket mouth, socket frame, m and
rad (docs/ARCHITECTURE.md). The tolerance region comes from the connector spec, read duck-typed
from ``spec.tolerance`` (or a tolerance object itself) with the fields

| field           | meaning                                                   | pose range                 |
|-----------------|-----------------------------------------------------------|----------------------------|
| `lateral_range` | full lateral range, m                                     | dx, dy in ±lateral_range/2  |
| `axial_min`     | lowest start height above the mouth, m                    | dz in [axial_min,           |
| `axial_range`   | full range along the insertion axis, m                    |        axial_min + axial_range] |
| `yaw_range`     | full rotation range about the insertion axis, rad         | dyaw in ±yaw_range/2        |

**Grid order.** ``grid=(m_axial, m_x, m_y)`` follows the paper, whose car-door "x" is the insertion
axis (our dz): "3,6,6" is 3 heights x 6 x 6 lateral = 108, "3,10,10" = 300. Each axis is
``linspace`` over its full range, end points included (one point: the centre).

**Rotations** (``rotations``):
- ``paired`` (the paper's default): M = m_axial·m_x·m_y equidistant yaws over the range
  (end points included), assigned to the grid positions by a seeded permutation.
- ``independent``: one uniform random yaw per grid position.
- ``per-cell``: R yaws per grid position (M = R·cells): R·cells equidistant yaws, permuted and
  dealt R per cell, so each position is seen at R different yaws.
``demos=M`` instead of a grid gives M uniform random training poses.

**Order.** The training poses are stored in a seeded random order (``order_seed``), so the first m
training episodes of a store are a spread-out subset (the number-of-demos study uses prefixes).

**Validation / test.** N and J poses uniform in the region from separate seeded streams (changing J
does not change the validation poses). *Disjoint* means every test pose differs from every training
and validation pose by more than ``min_separation`` in at least one coordinate, measured in units of
that coordinate's full range (L∞ distance in the normalised region); candidates closer than that are
rejected and redrawn. Validation poses are random, so they are disjoint from the grid almost surely
(not enforced).
"""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass
from typing import Any, Literal, Protocol

import numpy as np

RotationMode = Literal["paired", "independent", "per-cell"]
ROTATION_MODES: tuple[str, ...] = ("paired", "independent", "per-cell")

# Named grids (m_axial, m_x, m_y).
GRIDS: dict[str, tuple[int, int, int]] = {
    "paper-108": (3, 6, 6),
    "paper-300": (3, 10, 10),
}


class ToleranceLike(Protocol):
    lateral_range: float
    axial_min: float
    axial_range: float
    yaw_range: float


@dataclass(frozen=True)
class ToleranceRegion:
    """The start-pose region (see the module docstring for the field meanings), m and rad."""

    lateral_range: float
    axial_min: float
    axial_range: float
    yaw_range: float

    def __post_init__(self) -> None:
        for name in ("lateral_range", "axial_range", "yaw_range"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"tolerance.{name} must be >= 0, got {getattr(self, name)!r}")

    @classmethod
    def from_spec(cls, spec: Any) -> ToleranceRegion:
        """From a connector spec (``spec.tolerance``) or any object with the four fields."""
        tol = getattr(spec, "tolerance", spec)
        try:
            return cls(*(float(getattr(tol, f)) for f in ("lateral_range", "axial_min", "axial_range", "yaw_range")))
        except AttributeError as exc:
            raise TypeError(f"{type(tol).__name__} has no tolerance field: {exc}") from exc

    @property
    def low(self) -> np.ndarray:
        return np.array([-self.lateral_range / 2, -self.lateral_range / 2, self.axial_min, -self.yaw_range / 2])

    @property
    def span(self) -> np.ndarray:
        return np.array([self.lateral_range, self.lateral_range, self.axial_range, self.yaw_range])

    def uniform(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """(n, 4) uniform poses."""
        return self.low + rng.random((n, 4)) * self.span


def parse_grid(value: str | tuple[int, int, int]) -> tuple[int, int, int]:
    """``"3,6,6"``, ``"3x6x6"`` or a name of :data:`GRIDS` -> (m_axial, m_x, m_y)."""
    if isinstance(value, tuple):
        grid = value
    elif value in GRIDS:
        grid = GRIDS[value]
    else:
        parts = re.split(r"[,x× ]+", value.strip())
        if len(parts) != 3 or not all(p.isdigit() for p in parts):
            raise ValueError(f"grid must be 'm_axial,m_x,m_y' (e.g. 3,6,6) or one of {sorted(GRIDS)}, got {value!r}")
        grid = tuple(int(p) for p in parts)
    if len(grid) != 3 or min(grid) < 1:
        raise ValueError(f"grid needs three counts >= 1, got {grid!r}")
    return grid  # type: ignore[return-value]


@dataclass(frozen=True)
class PlannerConfig:
    """What :func:`plan_start_poses` draws; saved with the dataset (``meta/start_poses`` attrs)."""

    grid: tuple[int, int, int] | None = (3, 6, 6)
    """(m_axial, m_x, m_y); None with ``demos`` = M uniform random training poses."""
    demos: int | None = None
    rotations: RotationMode = "paired"
    rotations_per_cell: int = 2
    """R for ``rotations="per-cell"``."""
    n_val: int = 10
    n_test: int = 30
    seed: int = 0
    min_separation: float = 1e-3
    """Test poses are at least this far (L∞, units of each coordinate's range) from train/val."""

    def __post_init__(self) -> None:
        if (self.grid is None) == (self.demos is None):
            raise ValueError("give exactly one of grid (e.g. (3, 6, 6)) or demos (a number of random poses)")
        if self.grid is not None:
            object.__setattr__(self, "grid", parse_grid(tuple(self.grid)))
        if self.demos is not None and self.demos < 1:
            raise ValueError(f"demos must be >= 1, got {self.demos}")
        if self.rotations not in ROTATION_MODES:
            raise ValueError(f"rotations must be one of {ROTATION_MODES}, got {self.rotations!r}")
        if self.rotations_per_cell < 1:
            raise ValueError(f"rotations_per_cell must be >= 1, got {self.rotations_per_cell}")
        if self.demos is not None and self.rotations != "paired":
            raise ValueError("rotations applies to a grid; random training poses (demos=M) draw yaw uniformly")
        if self.n_val < 0 or self.n_test < 0:
            raise ValueError(f"n_val and n_test must be >= 0, got {self.n_val}, {self.n_test}")
        if not 0 <= self.min_separation < 0.5:
            raise ValueError(f"min_separation must be in [0, 0.5), got {self.min_separation}")

    @property
    def n_train(self) -> int:
        if self.grid is None:
            return int(self.demos)  # type: ignore[arg-type]
        cells = int(np.prod(self.grid))
        return cells * (self.rotations_per_cell if self.rotations == "per-cell" else 1)

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["grid"] = list(self.grid) if self.grid is not None else None
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PlannerConfig:
        d = dict(d)
        if d.get("grid") is not None:
            d["grid"] = tuple(d["grid"])
        return cls(**d)


@dataclass(frozen=True)
class StartPoses:
    """The three planned sets, each (n, 4) float64 ``(dx, dy, dz, dyaw)``."""

    train: np.ndarray
    val: np.ndarray
    test: np.ndarray

    def as_dict(self) -> dict[str, np.ndarray]:
        return {"train": self.train, "val": self.val, "test": self.test}


def grid_positions(region: ToleranceRegion, grid: tuple[int, int, int]) -> np.ndarray:
    """(cells, 3) equidistant (dx, dy, dz), end points included; dz varies slowest."""
    m_axial, m_x, m_y = grid
    low, span = region.low, region.span

    def axis(i: int, m: int) -> np.ndarray:
        return np.array([low[i] + span[i] / 2]) if m == 1 else np.linspace(low[i], low[i] + span[i], m)

    dz, dx, dy = np.meshgrid(axis(2, m_axial), axis(0, m_x), axis(1, m_y), indexing="ij")
    return np.stack([dx.ravel(), dy.ravel(), dz.ravel()], axis=1)


def equidistant_yaws(region: ToleranceRegion, m: int) -> np.ndarray:
    low, span = region.low[3], region.span[3]
    return np.array([low + span / 2]) if m == 1 else np.linspace(low, low + span, m)


def plan_start_poses(region: ToleranceRegion | Any, config: PlannerConfig) -> StartPoses:
    """Draw the train/val/test start poses; the same (region, config) gives the same poses."""
    if not isinstance(region, ToleranceRegion):
        region = ToleranceRegion.from_spec(region)
    rot_rng, order_rng, val_rng, test_rng, rand_rng = (
        np.random.default_rng(s) for s in np.random.SeedSequence(config.seed).spawn(5)
    )
    if config.grid is None:
        train = region.uniform(rand_rng, config.n_train)
    else:
        positions = grid_positions(region, config.grid)
        cells = len(positions)
        if config.rotations == "paired":
            yaws = equidistant_yaws(region, cells)[rot_rng.permutation(cells)]
        elif config.rotations == "independent":
            yaws = region.low[3] + rot_rng.random(cells) * region.span[3]
        else:  # per-cell
            r = config.rotations_per_cell
            positions = np.repeat(positions, r, axis=0)
            yaws = equidistant_yaws(region, cells * r)[rot_rng.permutation(cells * r)]
        train = np.concatenate([positions, yaws[:, None]], axis=1)
    train = train[order_rng.permutation(len(train))]
    val = region.uniform(val_rng, config.n_val)
    test = _disjoint_uniform(region, test_rng, config.n_test, np.concatenate([train, val]), config.min_separation)
    return StartPoses(train=train, val=val, test=test)


def _disjoint_uniform(
    region: ToleranceRegion, rng: np.random.Generator, n: int, avoid: np.ndarray, min_sep: float
) -> np.ndarray:
    span = np.where(region.span > 0, region.span, 1.0)
    out: list[np.ndarray] = []
    for _ in range(1000):
        if len(out) >= n:
            break
        cand = region.uniform(rng, n - len(out))
        if len(avoid):
            dist = np.abs((cand[:, None, :] - avoid[None, :, :]) / span).max(axis=2)  # (c, avoid) L∞
            cand = cand[dist.min(axis=1) > min_sep]
        out.extend(cand)
    if len(out) < n:
        raise RuntimeError(f"could not draw {n} test poses {min_sep} apart from the train/val poses")
    return np.stack(out[:n]) if n else np.zeros((0, 4))
