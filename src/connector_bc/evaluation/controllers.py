"""Resolve ``--policy`` to a controller: a scripted name, a baseline name, or a trained run."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from pathlib import Path

from connector_bc.connectors import ConnectorSpec
from connector_bc.rollout import Controller

# name -> (module, attribute); the attribute is called with the connector spec
_NAMED: dict[str, tuple[str, str]] = {
    "expert": ("connector_bc.sim.scripted", "ExpertController"),
    "blind": ("connector_bc.sim.scripted", "BlindController"),
    "stride": ("connector_bc.baselines", "StrideSearch"),
    "spiral": ("connector_bc.baselines", "SpiralSearch"),
}


def known_policies() -> list[str]:
    return [*_NAMED, "stride-tuned", "PATH (a training run or checkpoint directory)"]


def is_run_path(policy: str) -> bool:
    return policy not in _NAMED and Path(policy).exists()


def _tuned_stride(setup: str, realism: str | None) -> Callable[[ConnectorSpec], Controller]:
    from connector_bc.baselines import StrideSearch
    from connector_bc.baselines.tuning import tuned_path
    from connector_bc.sim.realism import resolve_realism

    profile = resolve_realism(realism)

    def factory(spec: ConnectorSpec) -> Controller:
        path = tuned_path("stride", spec.name, setup, realism=profile.spec)
        if not path.is_file():
            raise FileNotFoundError(f"--policy stride-tuned: no tuned config {path} under --realism {profile.spec}; run "
                                    f"`connector-bc tune-baseline stride --connector {spec.name} --setup {setup} "
                                    f"--realism {profile.spec}`")
        return StrideSearch.from_json(path, spec)

    return factory


def controller_factory(policy: str, setup: str = "positioning", residual: str | None = None,
                       realism: str | None = None) -> Callable[[ConnectorSpec], Controller]:
    """A factory ``spec -> Controller``; ``setup`` and ``realism`` (default ideal) pick a tuned
    baseline's config, which is tuned per profile (baselines/tuning.tuned_path). Unknown names
    list the known ones. ``residual`` (a trained run only): auto | none | PATH, as ``evaluate
    --residual`` (policy/residual.py); the factory's ``residual`` attribute is the directory used."""
    if residual not in (None, "auto", "none") and not Path(policy).exists():
        raise ValueError(f"--residual {residual}: only for a trained run, not --policy {policy}")
    if policy == "stride-tuned":
        return _tuned_stride(setup, realism)
    if policy in _NAMED:
        module, attr = _NAMED[policy]
        cls = getattr(importlib.import_module(module), attr)
        return lambda spec: cls(spec)
    if Path(policy).exists():
        from connector_bc.policy.residual import resolve_residual, run_controller
        from connector_bc.policy.runtime import load_policy

        loaded = load_policy(Path(policy))
        residual_path = resolve_residual(policy, residual)
        controller = run_controller(loaded, policy, None, residual_path)

        def factory(spec: ConnectorSpec) -> Controller:
            return controller

        factory.image_size = loaded.config.image_size  # the camera size the policy was trained on
        factory.inputs = loaded.config.inputs  # what it reads (data/inputs.py): `robot run` refuses the twin's alone
        factory.residual = residual_path
        return factory
    raise ValueError(f"--policy {policy!r}: not a known policy or an existing path; known: "
                     f"{', '.join(known_policies())}")
