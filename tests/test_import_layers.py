"""The package's import contracts (issue 40, pyproject.toml's ``[tool.importlinter]``): the pipeline's
layers, the real robot independent of the twin, the baselines independent of the learned policies,
and no import cycles inside any package. ``make test`` runs ``lint-imports`` through this test, so a
broken contract fails the suite and its output names the import that broke it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_lint_imports_keeps_every_contract():
    lint = Path(sys.executable).parent / "lint-imports"
    assert lint.is_file(), f"{lint} not found: install the dev extras (pip install -e '.[dev]')"
    # --no-cache: no .import_linter_cache / .grimp_cache left in the checkout
    done = subprocess.run([str(lint), "--no-cache"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    output = done.stdout + done.stderr
    assert done.returncode == 0, f"lint-imports exited {done.returncode}:\n{output}"
    assert "0 broken" in output, output
