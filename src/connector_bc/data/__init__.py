"""The dataset layer: a zarr ReplayBuffer-style store of demonstrations and the training sampler.

- :mod:`.schema`   keys, dtypes, shapes and the format version of the store
- :mod:`.store`    :class:`DemoStore` (append-safe writer/reader)
- :mod:`.validate` :func:`validate_store` (every integrity problem, not just the first)
- :mod:`.info`     :func:`summarize_store` (what ``connector-bc dataset info`` prints)
- :mod:`.dataset`  :class:`DemoDataset` (history/horizon sampler, paper eqs. 2-4)

Heavy imports (torch) load only with :mod:`.dataset`.
"""

from connector_bc.data.schema import FORMAT_VERSION
from connector_bc.data.store import DemoStore, EpisodeMeta, FailedAttempt

__all__ = ["FORMAT_VERSION", "DemoStore", "EpisodeMeta", "FailedAttempt"]
