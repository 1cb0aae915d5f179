"""Rule-based baselines: stride search with wiggle and spiral search.

Both know the socket's nominal pose (straight below where the plug starts) and the connector spec, read only
``obs["wrench"]`` and the robot's own ``info["tcp_pose"]``, and run through the same force
controller and step limit as BC. ``connector-bc evaluate --policy stride|spiral`` builds them with
their default config; ``connector-bc tune-baseline`` tunes one on validation poses and saves the
config as JSON, which ``StrideSearch.from_json(path, spec)`` loads.
"""

from connector_bc.baselines.drop import DropConfig, DropDetector
from connector_bc.baselines.search import SearchConfig, SearchController
from connector_bc.baselines.spiral import SpiralConfig, SpiralSearch
from connector_bc.baselines.stride import StrideConfig, StrideSearch

BASELINES: dict[str, type[SearchController]] = {"stride": StrideSearch, "spiral": SpiralSearch}

__all__ = ["BASELINES", "DropConfig", "DropDetector", "SearchConfig", "SearchController", "SpiralConfig",
           "SpiralSearch", "StrideConfig", "StrideSearch"]
