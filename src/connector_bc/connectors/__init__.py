"""Connector specs: the plug and socket geometry, clearance, keying, depth, friction and the
tolerance region, loaded from TOML files (the five of the paper ship in ``specs/``)."""

from connector_bc.connectors.spec import (
    ConnectorSpec,
    KeySpec,
    PlugSpec,
    SocketSpec,
    SpecError,
    ToleranceSpec,
    available_connectors,
    connector_from_toml,
    default_setup,
    load_connector,
    spec_attrs,
    spec_from_attrs,
)

__all__ = [
    "ConnectorSpec",
    "KeySpec",
    "PlugSpec",
    "SocketSpec",
    "SpecError",
    "ToleranceSpec",
    "available_connectors",
    "connector_from_toml",
    "default_setup",
    "load_connector",
    "spec_attrs",
    "spec_from_attrs",
]
