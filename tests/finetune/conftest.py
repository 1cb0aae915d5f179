"""A tiny BC run in about a second, for the residual RL tests.

The other end-to-end tests build a trained run with `collect` + `train` (tests/improve,
tests/training: ~15 s on a loaded 2-core box); these tests check the residual's mechanics, not
success, so the run is training/untrained.py's: a synthetic store labelled with connector D, the
positioning setup and the ideal profile, and an untrained, seeded `tiny` network as its best/.
"""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    from connector_bc.training.untrained import write_untrained_run

    return write_untrained_run(tmp_path_factory.mktemp("finetune") / "run", connector="D", setup="positioning")
