#!/usr/bin/env bash
# Set pypack up (gfortran, a virtual environment in .venv, an editable build) and run
#   ./scripts/setup.sh demo   the main job on a small default scene (writes out/demo.nc, out/demo.png)
#   ./scripts/setup.sh test   the whole test suite: Fortran unit tests (meson test) and pytest
# Idempotent: a second run reuses what the first one made.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v gfortran >/dev/null 2>&1; then
  if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
    echo "setup: installing gfortran from Debian's packages"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq gfortran >/dev/null
  else
    echo "setup: gfortran (GNU Fortran, with OpenMP) is missing; install it first," >&2
    echo "       e.g. 'sudo apt-get install gfortran', then run this command again." >&2
    exit 1
  fi
fi

PYTHON=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PYTHON" -m venv .venv
fi
export PATH="$PWD/.venv/bin:$PATH"
stamp=.venv/.pypack-deps
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  python -m pip install -q --upgrade pip
  python -m pip install -q "meson-python>=0.15" "meson>=1.1" ninja "numpy>=2.0"
  python -m pip install -q --no-build-isolation -Cbuild-dir=build/editable -e ".[test,dask]"
  touch "$stamp"
fi
python -c "import pypack" # (re)builds the compiled core when a source changed

case "${1:-}" in
  demo)
    mkdir -p out
    pypack pack workflows/demo.toml --seed 1 -o out/demo.nc --plot out/demo.png
    ;;
  test)
    meson test -C build/editable --suite fortran --print-errorlogs
    python -m pytest -q
    ;;
  *)
    echo "usage: ./scripts/setup.sh demo|test" >&2
    exit 2
    ;;
esac
