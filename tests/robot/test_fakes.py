"""The fake RTDE pair has the real ur_rtde methods' names, parameter counts and defaults."""

from __future__ import annotations

import inspect
import re

import pytest

from connector_bc.robot.fakes import FakeRTDEControl, FakeRTDEReceive

import rtde_control  # pinned (ur-rtde): a broken install must fail, not skip (issue 19 #11)
import rtde_receive

SIG = re.compile(r"^(?:\d+\. )?(\w+)\(self: [\w.]+(?:, )?(.*)\) -> .*$")


def _real_signatures(cls, name: str) -> list[list[tuple[str, str | None]]]:
    """Every overload of a pybind11 method as [(param name, default or None)], from its docstring."""
    out = []
    for line in (getattr(cls, name).__doc__ or "").splitlines():
        m = SIG.match(line.strip())
        if m and m.group(1) == name:
            params = []
            for part in filter(None, re.split(r", (?=\w+: )", m.group(2))):
                pname, _, rest = part.partition(": ")
                default = rest.split(" = ", 1)[1] if " = " in rest else None
                params.append((pname, default))
            out.append(params)
    return out


def _fake_params(cls, name: str) -> list[inspect.Parameter]:
    return [p for p in inspect.signature(getattr(cls, name)).parameters.values()
            if p.name != "self" and p.kind is not inspect.Parameter.KEYWORD_ONLY]


@pytest.mark.parametrize(("fake", "real"), [(FakeRTDEControl, rtde_control.RTDEControlInterface),
                                            (FakeRTDEReceive, rtde_receive.RTDEReceiveInterface)])
def test_fake_methods_match_ur_rtde(fake, real):
    names = [n for n, v in vars(fake).items() if callable(v) and (not n.startswith("_") or n == "__init__")]
    assert len(names) >= 8
    for name in names:
        assert hasattr(real, name), f"{real.__name__} has no {name}"
        overloads = _real_signatures(real, name)
        assert overloads, f"cannot read the signature of {real.__name__}.{name}"
        fake_params = _fake_params(fake, name)
        ok = False
        for params in overloads:
            if len(params) != len(fake_params):
                continue
            names_ok = all(r.startswith("arg") or r == f.name for (r, _), f in zip(params, fake_params))
            defaults_ok = all((d is None) == (f.default is inspect.Parameter.empty)
                              for (_, d), f in zip(params, fake_params))
            ok = ok or (names_ok and defaults_ok)
        assert ok, f"{fake.__name__}.{name}{inspect.signature(getattr(fake, name))} vs {overloads}"
