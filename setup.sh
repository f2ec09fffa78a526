#!/usr/bin/env bash
# Set up kinotamp on a fresh machine and run the default example.
#   bash setup.sh            install into .venv, then run the default example
#   bash setup.sh --no-demo  install only
set -euo pipefail
cd "$(dirname "$0")"
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e '.[test,ray,docs]'
if [ "${1:-}" != "--no-demo" ]; then
  .venv/bin/kinotamp solve blocksworld --report --out out/example
fi
