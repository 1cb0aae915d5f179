"""scripts/table4_variants.py's own main, driving one fake cell on the local pool, for
test_table4_variants_stop. The cell writes `started` with its pid, waits, and writes `interrupted`
when SIGINT reaches it; with SAVE=slow it then keeps going (a save that takes long), as a worker
that the driver's first stop would wait on."""

from __future__ import annotations

import importlib.util
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

SCRIPT = Path(__file__).parents[2] / "scripts" / "table4_variants.py"


@dataclass
class SlowSaveCell:
    key: str
    flags: str
    slow_save: bool
    seed: int = 0
    kind: str = "fake"

    def config(self) -> dict:
        return {}

    def run(self, ctx) -> dict:
        flags = Path(self.flags)
        (flags / "started").write_text(str(os.getpid()))
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                time.sleep(deadline - time.monotonic())
            except KeyboardInterrupt:
                (flags / "interrupted").write_text("yes")
                if not self.slow_save:
                    raise
        return {}


def main(flags: str, save: str) -> None:
    spec = importlib.util.spec_from_file_location("table4_variants", SCRIPT)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    script.variant_cell = lambda scale, connector, seed, variant: SlowSaveCell("k0", flags, save == "slow")
    script.main([str(Path(flags) / "out"), str(Path(flags) / "work"), "1", "D:0:base"])


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).parent))  # the spawned worker unpickles SlowSaveCell from here
    from table4_stop_driver import main as _main  # the cell's class must come from an importable module

    _main(sys.argv[1], sys.argv[2])
