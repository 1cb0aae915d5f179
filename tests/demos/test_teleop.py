import time
import types

import numpy as np
import pytest

from connector_bc.demos import teleop
from connector_bc.demos.recorder import EpisodeAborted


class FakeState:
    def __init__(self, buttons=(0, 0), **axes):
        for name in ("x", "y", "z", "roll", "pitch", "yaw"):
            setattr(self, name, axes.get(name, 0.0))
        self.buttons = list(buttons)


def fake_pyspacemouse(states, connected=("SpaceMouse Compact",)):
    opened = {}

    class Device:
        def read(self):
            return states.pop(0) if len(states) > 1 else states[0]

        def close(self):
            opened["closed"] = True

    def open_(**kwargs):
        opened.update(kwargs)
        return Device()

    return types.SimpleNamespace(
        get_connected_devices=lambda: list(connected),
        open=open_,
        AxisConvention=types.SimpleNamespace(HID_Z_UP="hid_z_up"),
        opened=opened,
    )


def test_spacemouse_axis_table_and_dead_zone():
    states = [
        FakeState(x=0.5, y=0.5, z=-1.0, roll=0.3, pitch=0.3, yaw=0.3),
        FakeState(x=0.04, z=0.02),
        FakeState(buttons=(0, 1)),
    ]
    sm = fake_pyspacemouse(states)
    ctrl = teleop.SpaceMouseController(teleop.SpaceMouseConfig(deadzone=0.05), module=sm)
    assert sm.opened["axis_convention"] == "hid_z_up" and sm.opened["nonblocking"] is True
    a = ctrl.select_action({}, {})
    dz = lambda v: (v - 0.05) / 0.95  # noqa: E731
    np.testing.assert_allclose(a, [dz(0.5), -dz(0.5), 1.0, dz(0.3), -dz(0.3), -dz(0.3)], rtol=1e-6)
    assert a.dtype == np.float32
    np.testing.assert_array_equal(ctrl.select_action({}, {}), np.zeros(6))  # inside the dead zone
    with pytest.raises(EpisodeAborted):
        ctrl.select_action({}, {})
    ctrl.close()
    assert sm.opened["closed"]


def test_pyspacemouse_monkeypatched_at_the_module(monkeypatch):
    import pyspacemouse

    monkeypatch.setattr(pyspacemouse, "get_connected_devices", lambda: [])
    with pytest.raises(teleop.TeleopUnavailable, match="no SpaceMouse connected"):
        teleop.SpaceMouseController()

    def boom():
        raise RuntimeError("HID API is probably not installed.")

    monkeypatch.setattr(pyspacemouse, "get_connected_devices", boom)
    with pytest.raises(teleop.TeleopUnavailable, match="HID API"):
        teleop.SpaceMouseController()


def test_keyboard_holds_a_press_and_zeroes():
    kb = teleop.KeyboardController(teleop.KeyboardConfig(level=0.5, hold_s=0.1, control_hz=20))  # 2 steps
    kb.reset()
    kb.key_callback(ord("F"))
    kb.key_callback(ord("Q"))
    np.testing.assert_allclose(kb.select_action({}, {}), [0, 0, 0.5, 0, 0, -0.5])
    np.testing.assert_allclose(kb.select_action({}, {}), [0, 0, 0.5, 0, 0, -0.5])
    np.testing.assert_allclose(kb.select_action({}, {}), np.zeros(6))  # released
    kb.key_callback(ord("D"))
    kb.key_callback(teleop.KEY_SPACE)
    np.testing.assert_allclose(kb.select_action({}, {}), np.zeros(6))
    kb.key_callback(teleop.KEY_BACKSPACE)
    with pytest.raises(EpisodeAborted):
        kb.select_action({}, {})


def test_no_display_fails_at_once(monkeypatch):
    with pytest.raises(teleop.TeleopUnavailable, match="DISPLAY"):
        teleop.require_display(environ={}, platform="linux")
    teleop.require_display(environ={"DISPLAY": ":0"}, platform="linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if not teleop.sys.platform.startswith("linux"):
        pytest.skip("display check is Linux-only")
    t0 = time.perf_counter()
    with pytest.raises(teleop.TeleopUnavailable):
        teleop.open_viewer(None, None, launcher=lambda *a, **k: pytest.fail("must not launch"))
    assert time.perf_counter() - t0 < 1.0


def test_viewer_that_never_opens_times_out(monkeypatch):
    monkeypatch.setenv("DISPLAY", ":99")
    t0 = time.perf_counter()
    with pytest.raises(teleop.TeleopUnavailable, match="did not open"):
        teleop.open_viewer(None, None, timeout_s=0.2, launcher=lambda *a, **k: time.sleep(5))
    assert time.perf_counter() - t0 < 2.0
    handle = object()
    assert teleop.open_viewer(None, None, launcher=lambda *a, **k: handle) is handle


def test_collect_with_teleop_and_no_display_exits_before_doing_anything(monkeypatch, tmp_path, capsys):
    from connector_bc.demos.commands import collect

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(teleop.sys, "platform", "linux")
    rc = collect(["--connector", "car_door", "--grid", "1,1,1", "--out", str(tmp_path / "s"), "--teleop", "keyboard"], prog="collect")
    assert rc == 2 and "DISPLAY" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()
