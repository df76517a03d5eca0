# Sourced by scripts/serve.sh and scripts/test.sh: make sure .venv (in the repository) exists and
# activate it.  A system Python such as Debian's or Ubuntu's refuses `pip install` outside a
# virtual environment (PEP 668, "externally-managed-environment"), so everything is installed
# into .venv.  On a pristine Debian/Ubuntu `python3 -m venv` fails until the python3-venv
# package is installed ("ensurepip is not available"): then it is installed with apt-get (as
# root, or through sudo) and the venv created again.  PYTHON picks the interpreter (default
# python3).
PYTHON="${PYTHON:-python3}"
VENV="${VENV:-.venv}"

_sudo() { if [ "$(id -u)" = 0 ]; then "$@"; else sudo "$@"; fi; }

if [ ! -x "$VENV/bin/python" ]; then
  echo "creating the virtual environment $VENV with $($PYTHON -c 'import sys; print(sys.executable)')..." >&2
  if ! "$PYTHON" -m venv "$VENV"; then
    rm -rf "$VENV"
    if ! command -v apt-get >/dev/null 2>&1; then
      echo "error: '$PYTHON -m venv' failed and apt-get is not available; install your Python's venv module" >&2
      exit 1
    fi
    pkg="python3-venv"
    ver="$("$PYTHON" -c 'import sys; print(f"{sys.version_info[0]}.{sys.version_info[1]}")')"
    # Debian/Ubuntu name the package per version too (python3.11-venv); take that one when known
    if apt-cache show "python${ver}-venv" >/dev/null 2>&1; then pkg="python${ver}-venv"; fi
    echo "'$PYTHON -m venv' failed; installing $pkg with apt-get..." >&2
    _sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive _sudo apt-get install -y -qq "$pkg" >/dev/null
    "$PYTHON" -m venv "$VENV"
  fi
fi
# shellcheck disable=SC1091
. "$VENV/bin/activate"
