import math

import pytest

from connector_bc.connectors import SpecError, available_connectors, load_connector

PAPER_TOLERANCE_MM = {"car_door": 20, "A": 10, "B": 10, "C": 8, "D": 4}

VALID = """
name = "mine"
description = "a test connector"
friction = 0.3
[plug]
width = 20.0
height = 10.0
length = 20.0
mass = 8.0
[socket]
clearance = 0.3
depth = 10.0
wall = 3.0
chamfer = 1.0
[key]
width = 2.5
height = 1.2
offset = 5.0
setback = 2.0
[tolerance]
lateral_range = 10.0
axial_min = 3.0
axial_range = 5.0
yaw_range = 10.0
"""


def test_the_papers_five_connectors_ship_with_their_tolerances():
    assert available_connectors() == ["car_door", "A", "B", "C", "D"]
    for name, tol_mm in PAPER_TOLERANCE_MM.items():
        spec = load_connector(name)
        assert spec.tolerance.lateral_range == pytest.approx(tol_mm * 1e-3)
        assert math.degrees(spec.tolerance.yaw_range) == pytest.approx(10.0)
        # the paper defines the tolerance as 50 % of the housing width
        assert spec.tolerance.lateral_range == pytest.approx(0.5 * spec.plug.width, rel=0.05)
        assert 0 < spec.socket.clearance <= 0.5e-3
        assert spec.success_depth == pytest.approx(0.8 * spec.socket.depth)
    clearances = [load_connector(n).socket.clearance for n in ("A", "C", "D")]
    assert clearances == sorted(clearances, reverse=True), "smaller connectors get tighter clearance"


def test_a_users_spec_file_loads(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(VALID)
    spec = load_connector(path)
    assert spec.name == "mine" and spec.cavity == pytest.approx((20.3e-3, 10.3e-3))


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("friction = 0.3", "friction = 0.3\ncolour = 'red'"), "unknown field 'colour'"),
        (("chamfer = 1.0\n", ""), "missing field socket.chamfer"),
        (("clearance = 0.3", "clearance = -0.1"), "socket.clearance = -0.1 mm: must be > 0"),
        (("clearance = 0.3", "clearance = 5.0"), "socket.clearance = 5 mm"),
        (("depth = 10.0", "depth = 25.0"), "socket.depth = 25 mm"),
        (("offset = 5.0", "offset = 0.0"), "key.offset = 0 mm"),
        (("width = 2.5", "width = 2.5\nradius = 1"), "unknown field key.radius"),
        (("mass = 8.0", "mass = 'heavy'"), "plug.mass = 'heavy'"),
    ],
)
def test_invalid_specs_name_the_file_field_and_value(tmp_path, edit, message):
    path = tmp_path / "bad.toml"
    old, new = edit
    assert old in VALID
    path.write_text(VALID.replace(old, new, 1))
    with pytest.raises(SpecError) as err:
        load_connector(path)
    assert message in str(err.value)
    assert str(path) in str(err.value)


def test_unknown_name_lists_the_known_ones():
    with pytest.raises(SpecError, match="known: car_door, A, B, C, D"):
        load_connector("usb_c")


def test_check_prints_the_section_name_literally(tmp_path, capsys):
    """Issue 19 #9: rich ate `[plug]` as markup, so the message read 'missing table  with fields'."""
    from connector_bc.cli import main

    path = tmp_path / "noplug.toml"
    start, end = VALID.index("[plug]"), VALID.index("[socket]")
    path.write_text(VALID[:start] + VALID[end:])
    assert main(["connectors", "--check", str(path)]) == 2
    err = " ".join(capsys.readouterr().err.split())  # rich may wrap a long line
    assert "missing table [plug] with fields" in err
