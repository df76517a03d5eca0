#!/usr/bin/env bash
# Install hypoid into .venv (created when missing, see scripts/venv.sh) and serve the dashboard.
# Extra arguments go to `hypoid serve` (e.g. --port 5007).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/venv.sh
python -m pip install -q --disable-pip-version-check -e .
exec hypoid serve "$@"
