#!/usr/bin/env bash
# Install everything the test suite needs (Debian's Chromium via apt-get when missing, the
# package with its test extras into .venv, created when missing: see scripts/venv.sh), then
# run the whole suite. Extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v chromium >/dev/null 2>&1; then
  echo "installing Debian's chromium (browser tests)..." >&2
  if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium >/dev/null
fi
. scripts/venv.sh
python -m pip install -q --disable-pip-version-check -e ".[test]"
# two workers (this machine's cores; HYPOID_TEST_WORKERS to change, 0 for none): the real-client
# modules run on one of them, one after another (tests/conftest.py)
exec python -m pytest -n "${HYPOID_TEST_WORKERS:-2}" --dist loadgroup "$@"
