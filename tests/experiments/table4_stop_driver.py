"""scripts/table4_variants.py's own main, driving one fake cell (stop_helpers.WaitingCell) on the
local pool, for test_table4_variants_stop; with SAVE=slow the cell keeps going after SIGINT (a
save that takes long), as a worker that the driver's first stop would wait on."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))  # the spawned worker unpickles WaitingCell from here
from stop_helpers import WaitingCell  # noqa: E402  (the cell's class must come from an importable module)

SCRIPT = Path(__file__).parents[2] / "scripts" / "table4_variants.py"


def main(flags: str, save: str) -> None:
    spec = importlib.util.spec_from_file_location("table4_variants", SCRIPT)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    script.variant_cell = lambda scale, connector, seed, variant: WaitingCell("k0", flags, slow_save=save == "slow")
    script.main([str(Path(flags) / "out"), str(Path(flags) / "work"), "1", "D:0:base"])


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
