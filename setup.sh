#!/usr/bin/env bash
# Installs twosr-drake into ./.venv (Graphviz from Debian's packages when we may install it),
# then simulates the default scenario and writes its report to out/open_floor/.
# Usage: ./setup.sh            install and run the default scenario
#        ./setup.sh --no-run   install only (what .ci/run does)
set -euo pipefail
cd "$(dirname "$0")"

if ! command -v dot >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "setup: installing graphviz (diagram SVGs)"
    apt-get update -qq >/dev/null && apt-get install -y -qq graphviz >/dev/null
  else
    echo "setup: graphviz 'dot' not found and cannot apt-get it; reports will hold diagram.dot instead of SVG"
  fi
fi

PYTHON=${PYTHON:-python3.11}
command -v "$PYTHON" >/dev/null 2>&1 || PYTHON=python3
[ -x .venv/bin/python ] || "$PYTHON" -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip >/dev/null
# setuptools' editable install of a project whose packages are not all under one source
# folder (pyproject's package-dir maps systems/, diagrams/, ... into twosr_drake) goes through
# an import hook and says so in an informational "Editable installation." UserWarning, which
# pip prints as a BuildBackendWarning though nothing is wrong. Only that notice is silenced;
# every other warning of the build still shows.
PYTHONWARNINGS="ignore:Editable installation:UserWarning" \
  .venv/bin/python -m pip install --quiet -e ".[test,hardware]"

if [ "${1:-}" != "--no-run" ]; then
  .venv/bin/twosr simulate scenarios/open_floor.yaml --out out/open_floor
fi
