"""Typed connector specs read from TOML.

Files give sizes in mm and angles in degrees, because that is how datasheets state them; the
dataclasses convert to SI (m, rad, kg) once, so the rest of the code never sees mm.

Every error names the file, the field and the value, e.g.
``my.toml: socket.clearance = -0.1 mm: must be > 0``.
"""

from __future__ import annotations

import dataclasses
import hashlib

import math
import tomllib
from dataclasses import dataclass, fields
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

MM = 1e-3


class SpecError(ValueError):
    """A connector spec file is invalid; the message names the file, field and value."""


@dataclass(frozen=True)
class PlugSpec:
    width: float  # m, along the plug's x (long side)
    height: float  # m, along the plug's y (short side)
    length: float  # m, along the insertion axis
    mass: float  # kg


@dataclass(frozen=True)
class SocketSpec:
    clearance: float  # m, total (cavity = plug + clearance in x and in y)
    depth: float  # m, full insertion depth d
    wall: float  # m, wall thickness
    chamfer: float  # m, 45° mouth chamfer (horizontal = vertical size)


@dataclass(frozen=True)
class KeySpec:
    """A rib on the plug's +y face and the matching slot in the socket's +y wall.

    The rib sits off-centre (``offset`` along x) so that a plug turned by 180° cannot enter, and
    starts ``setback`` behind the plug tip, so the housing has aligned before the rib meets the mouth.
    """

    width: float  # m, along x
    height: float  # m, protrusion along y
    offset: float  # m, rib centre along x from the plug centre
    setback: float  # m, from the plug tip to the rib's start


@dataclass(frozen=True)
class ToleranceSpec:
    """The start-pose region. Ranges are full widths: lateral 20 mm means ±10 mm in x and in y."""

    lateral_range: float  # m
    axial_min: float  # m, lowest start height of the plug tip above the mouth
    axial_range: float  # m, start heights span [axial_min, axial_min + axial_range]
    yaw_range: float  # rad, ±yaw_range/2 about the insertion axis

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """One uniform random start pose (dx, dy, dz, dyaw) in m and rad."""
        half = self.lateral_range / 2
        return np.array([
            rng.uniform(-half, half),
            rng.uniform(-half, half),
            self.axial_min + rng.uniform(0.0, self.axial_range),
            rng.uniform(-self.yaw_range / 2, self.yaw_range / 2),
        ])


@dataclass(frozen=True)
class ConnectorSpec:
    name: str
    description: str
    plug: PlugSpec
    socket: SocketSpec
    key: KeySpec
    tolerance: ToleranceSpec
    friction: float
    source: str  # the file it came from
    toml: str = dataclasses.field(default="", compare=False, repr=False)
    """The TOML text it was parsed from: stores and runs embed it, so they are self-contained."""

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.toml.encode()).hexdigest()

    @property
    def success_depth(self) -> float:
        """d̃ = 0.8·d, the paper's success threshold (the gripper fingers stop the car-door plug at 80 %)."""
        return 0.8 * self.socket.depth

    @property
    def cavity(self) -> tuple[float, float]:
        """Inner width and height of the socket cavity in m."""
        c = self.socket.clearance
        return self.plug.width + c, self.plug.height + c

    def summary_row(self) -> dict[str, Any]:
        t = self.tolerance
        return {
            "name": self.name,
            "plug (mm)": f"{self.plug.width / MM:g}×{self.plug.height / MM:g}×{self.plug.length / MM:g}",
            "clearance (mm)": f"{self.socket.clearance / MM:g}",
            "depth d (mm)": f"{self.socket.depth / MM:g}",
            "chamfer (mm)": f"{self.socket.chamfer / MM:g}",
            "tolerance": f"±{t.lateral_range / 2 / MM:g} mm, ±{math.degrees(t.yaw_range) / 2:g}°",
            "friction": f"{self.friction:g}",
            "description": self.description,
        }


# field name -> (unit factor to SI, lower bound (exclusive) or None for >= 0)
_SECTIONS: dict[str, tuple[type, dict[str, float]]] = {
    "plug": (PlugSpec, {"width": MM, "height": MM, "length": MM, "mass": 1e-3}),
    "socket": (SocketSpec, {"clearance": MM, "depth": MM, "wall": MM, "chamfer": MM}),
    "key": (KeySpec, {"width": MM, "height": MM, "offset": MM, "setback": MM}),
    "tolerance": (
        ToleranceSpec,
        {"lateral_range": MM, "axial_min": MM, "axial_range": MM, "yaw_range": math.pi / 180},
    ),
}
_UNITS = {"plug": {"mass": "g"}, "tolerance": {"yaw_range": "deg"}}
_SIGNED = {("key", "offset")}  # a position, either side of the centre
_MAY_BE_ZERO = {("tolerance", "axial_range"), ("tolerance", "axial_min")}
_TOP_LEVEL = {"name", "description", "friction", *_SECTIONS}


def _unit(section: str, key: str) -> str:
    return _UNITS.get(section, {}).get(key, "mm")


def _parse_section(raw: dict[str, Any], section: str, where: str) -> Any:
    cls, factors = _SECTIONS[section]
    table = raw.get(section)
    if not isinstance(table, dict):
        raise SpecError(f"{where}: missing table [{section}] with fields {', '.join(factors)}")
    unknown = sorted(set(table) - set(factors))
    if unknown:
        raise SpecError(f"{where}: unknown field {section}.{unknown[0]}; known: {', '.join(factors)}")
    values = {}
    for f in fields(cls):
        if f.name not in table:
            raise SpecError(f"{where}: missing field {section}.{f.name} ({_unit(section, f.name)})")
        value = table[f.name]
        if not isinstance(value, int | float) or isinstance(value, bool) or not math.isfinite(value):
            raise SpecError(f"{where}: {section}.{f.name} = {value!r}: must be a finite number")
        allowed_zero = (section, f.name) in _MAY_BE_ZERO
        too_small = (value < 0) if allowed_zero else (value <= 0)
        if too_small and (section, f.name) not in _SIGNED:
            bound = ">= 0" if allowed_zero else "> 0"
            raise SpecError(f"{where}: {section}.{f.name} = {value} {_unit(section, f.name)}: must be {bound}")
        values[f.name] = float(value) * factors[f.name]
    return cls(**values)


def _check_consistency(spec: ConnectorSpec, where: str) -> None:
    p, s, k, t = spec.plug, spec.socket, spec.key, spec.tolerance

    def fail(field: str, value: float, why: str) -> None:
        raise SpecError(f"{where}: {field} = {value / MM:g} mm: {why}")

    if s.clearance > 0.25 * min(p.width, p.height):
        fail("socket.clearance", s.clearance, f"larger than a quarter of the plug height ({p.height / MM:g} mm); "
             "a cavity that loose is no connector")
    if s.depth >= p.length:
        fail("socket.depth", s.depth, f"must be shorter than plug.length ({p.length / MM:g} mm), "
             "or the gripper would hit the socket")
    if s.chamfer >= s.wall:
        fail("socket.chamfer", s.chamfer, f"must be smaller than socket.wall ({s.wall / MM:g} mm)")
    if k.height + s.clearance >= s.wall:
        fail("key.height", k.height, f"rib plus clearance must fit in socket.wall ({s.wall / MM:g} mm)")
    if abs(k.offset) + k.width / 2 + s.chamfer >= p.width / 2:
        fail("key.offset", k.offset, f"rib must lie on the plug face, away from the corners "
             f"(plug.width {p.width / MM:g} mm, key.width {k.width / MM:g} mm)")
    if k.offset == 0:
        fail("key.offset", k.offset, "a centred rib lets a plug turned by 180° fit; move it off-centre")
    if k.setback >= s.depth:
        fail("key.setback", k.setback, f"must be less than socket.depth ({s.depth / MM:g} mm), or the key never engages")
    if t.yaw_range >= math.pi:
        raise SpecError(f"{where}: tolerance.yaw_range = {math.degrees(t.yaw_range):g} deg: must be < 180")
    if not 0.0 < spec.friction < 2.0:
        raise SpecError(f"{where}: friction = {spec.friction}: must be in (0, 2)")


def parse_connector(raw: dict[str, Any], where: str, text: str = "") -> ConnectorSpec:
    unknown = sorted(set(raw) - _TOP_LEVEL)
    if unknown:
        raise SpecError(f"{where}: unknown field {unknown[0]!r}; known: {', '.join(sorted(_TOP_LEVEL))}")
    for key in ("name", "description"):
        if not isinstance(raw.get(key), str) or not raw[key]:
            raise SpecError(f"{where}: missing field {key} (a non-empty string)")
    if "friction" not in raw:
        raise SpecError(f"{where}: missing field friction (sliding friction coefficient)")
    friction = raw["friction"]
    if not isinstance(friction, int | float) or isinstance(friction, bool):
        raise SpecError(f"{where}: friction = {friction!r}: must be a number")
    spec = ConnectorSpec(
        name=raw["name"],
        description=raw["description"],
        plug=_parse_section(raw, "plug", where),
        socket=_parse_section(raw, "socket", where),
        key=_parse_section(raw, "key", where),
        tolerance=_parse_section(raw, "tolerance", where),
        friction=float(friction),
        source=where,
        toml=text,
    )
    _check_consistency(spec, where)
    return spec


def default_setup(connector_name: str) -> str:
    """The paper's setup of a connector: the car door on its panel, A-D on the positioning stage."""
    return "car_door" if connector_name == "car_door" else "positioning"


def _specs_dir():
    return resources.files("connector_bc.connectors") / "specs"


def available_connectors() -> list[str]:
    """Names of the shipped specs, in the paper's order (car door first, then A–D)."""
    names = sorted(p.name.removesuffix(".toml") for p in _specs_dir().iterdir() if p.name.endswith(".toml"))
    return sorted(names, key=lambda n: (n != "car_door", n))


def load_connector(name_or_path: str | Path) -> ConnectorSpec:
    """Load a shipped spec by name (``car_door``, ``A``..``D``) or a user's TOML file by path."""
    text_path = str(name_or_path)
    if text_path.endswith(".toml") or Path(text_path).exists():
        path = Path(text_path)
        if not path.is_file():
            raise SpecError(f"{path}: connector spec file not found")
        where, text = str(path), path.read_text()
    else:
        resource = _specs_dir() / f"{text_path}.toml"
        if not resource.is_file():
            raise SpecError(
                f"unknown connector {text_path!r}; known: {', '.join(available_connectors())} "
                "(or pass a path to a .toml spec)"
            )
        where, text = f"connectors/specs/{text_path}.toml", resource.read_text()
    return connector_from_toml(text, where)


def connector_from_toml(text: str, where: str) -> ConnectorSpec:
    """A spec from its TOML text (``where`` names it in errors)."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SpecError(f"{where}: not valid TOML: {err}") from err
    return parse_connector(raw, where, text)


SPEC_ATTR, SPEC_SHA_ATTR = "connector_spec_toml", "connector_spec_sha256"


def spec_attrs(spec: ConnectorSpec) -> dict[str, str]:
    """What a store (and through its record, a run) embeds of its connector."""
    return {SPEC_ATTR: spec.toml, SPEC_SHA_ATTR: spec.sha256}


def spec_from_attrs(attrs: dict[str, Any], where: str) -> ConnectorSpec:
    """The connector a store or run was made with: its embedded spec, else (stores from before
    specs were embedded) the shipped spec of its name."""
    if attrs.get(SPEC_ATTR):
        return connector_from_toml(attrs[SPEC_ATTR], f"{where} (embedded connector spec)")
    return load_connector(attrs.get("connector", "car_door"))
