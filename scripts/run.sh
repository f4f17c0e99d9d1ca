#!/usr/bin/env bash
# One entry point for a fresh Linux machine: install everything into .venv, then run a job.
#   bash scripts/run.sh train [hydra overrides...]   # the default training: Sarsa(0.98), dutch traces
#   bash scripts/run.sh test  [pytest args...]       # the test suite (what .ci/run calls)
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
PYTHON=${PYTHON:-python3}

install_system_deps() {
  # MuJoCo renders headless through EGL (Mesa, on the CPU when there is no GPU).
  if ldconfig -p 2>/dev/null | grep -q 'libEGL.so.1' && ldconfig -p | grep -q 'libGL.so.1'; then
    return
  fi
  local pkgs="libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri"
  if command -v apt-get >/dev/null && [ "$(id -u)" = 0 ]; then
    echo "installing the OpenGL/EGL runtime for headless MuJoCo: $pkgs"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $pkgs
  else
    echo "warning: no EGL/OpenGL runtime found; install it with: sudo apt-get install -y $pkgs" >&2
  fi
}

install_python_deps() {
  local stamp="$VENV/.installed"
  if [ -f "$stamp" ] && [ "$stamp" -nt pyproject.toml ] && [ "$stamp" -nt requirements/ci.txt ]; then
    return
  fi
  [ -x "$VENV/bin/python" ] || "$PYTHON" -m venv "$VENV"
  # torch first and pinned: an unpinned torch would pull a multi-GB CUDA build.
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check -r requirements/ci.txt
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check -e ".[test]"
  touch "$stamp"
}

job=${1:-}
shift || true
case "$job" in
  train) install_system_deps; install_python_deps; exec "$VENV/bin/homing-train" "$@" ;;
  test) install_system_deps; install_python_deps; exec "$VENV/bin/python" -m pytest "$@" ;;
  install) install_system_deps; install_python_deps ;;
  *) echo "usage: bash scripts/run.sh {train|test|install} [args...]" >&2; exit 2 ;;
esac
