#!/usr/bin/env bash
# Does LeRobot itself read our LeRobot export? Not part of CI: lerobot needs Python >= 3.12 (ours is
# 3.11) and pulls torch again, several GB, so it lives in a side venv outside the repo.
#
#   scripts/check_lerobot.sh [STORE]
#
# 1. builds (once) a venv with pyenv's Python 3.12 and lerobot[dataset]==$LEROBOT_VERSION;
# 2. exports STORE (default: a small synthetic store made here) with `connector-bc dataset export`
#    and dumps the reference values from the store with our own venv;
# 3. in the side venv: LeRobotDataset loads the export, a torch DataLoader reads a few batches,
#    and shapes, episode counts and values are compared against the store (scripts/check_lerobot.py).
#
# Environment: LEROBOT_VENV (default ~/.cache/connector-bc/lerobot-venv), PYTHON312 (default
# pyenv's 3.12), PYTHON (our venv's python, default .venv/bin/python), LEROBOT_VIDEO_BACKEND
# (default: LeRobot's own choice, torchcodec where it loads, else pyav).
set -euo pipefail
cd "$(dirname "$0")/.."
LEROBOT_VERSION=0.7.1
LEROBOT_VENV=${LEROBOT_VENV:-$HOME/.cache/connector-bc/lerobot-venv}
PYTHON=${PYTHON:-.venv/bin/python}
if [[ -z "${PYTHON312:-}" ]]; then
    PYTHON312=$(pyenv prefix "$(pyenv versions --bare | grep -E '^3\.12(\.|$)' | tail -1)")/bin/python
fi

if ! "$LEROBOT_VENV/bin/python" -c "import lerobot, sys; sys.exit(lerobot.__version__ != '$LEROBOT_VERSION')" 2>/dev/null; then
    echo "== building $LEROBOT_VENV with $("$PYTHON312" -V) and lerobot[dataset]==$LEROBOT_VERSION"
    "$PYTHON312" -m venv "$LEROBOT_VENV"
    "$LEROBOT_VENV/bin/pip" install -q "lerobot[dataset]==$LEROBOT_VERSION"
fi

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
store=${1:-}
if [[ -z "$store" ]]; then
    store=$work/store.zarr
    PYTHONPATH=src "$PYTHON" -c "
from connector_bc.data.synthetic import write_synthetic_store
write_synthetic_store('$store', n_train=6, n_val=2, image_size=64, steps=(20, 60), seed=0)"
fi
echo "== export $store"
PYTHONPATH=src "$PYTHON" -m connector_bc.cli dataset export "$store" --format lerobot --out "$work/lerobot"
PYTHONPATH=src "$PYTHON" -c "
import numpy as np
from connector_bc.data.store import DemoStore
s = DemoStore.open('$store')
np.savez('$work/reference.npz', episode_ends=s.episode_ends, **{k: s.step_data(k) for k in ('image', 'wrench', 'action', 'privileged_pose', 'time')})"
echo "== LeRobot reads it"
"$LEROBOT_VENV/bin/python" scripts/check_lerobot.py "$work/lerobot" "$work/reference.npz"
