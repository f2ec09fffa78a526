#!/usr/bin/env bash
# Lint, format check, type check and the docs build, as CI runs them (.ci/run, after set-up, before
# the tests). Configuration: [tool.ruff] and [tool.mypy] in pyproject.toml, mkdocs.yml. Run from anywhere:
#   bash scripts/lint.sh          check
#   bash scripts/lint.sh --fix    apply ruff's safe fixes and format first, then check
set -euo pipefail
cd "$(dirname "$0")/.."
bin=.venv/bin
[ -x "$bin/ruff" ] || bin="$(dirname "$(command -v python)")"
paths=(src tests benchmarks scripts)
if [ "${1:-}" = "--fix" ]; then
  "$bin/ruff" check --fix "${paths[@]}" || true
  "$bin/ruff" format "${paths[@]}"
fi
status=0
echo "ruff check" >&2
"$bin/ruff" check "${paths[@]}" || status=1
echo "ruff format --check" >&2
"$bin/ruff" format --check "${paths[@]}" || status=1
echo "mypy (src/)" >&2
"$bin/mypy" || status=1
# the docs in strict mode: a page missing from the nav, a broken link or anchor, or a link to a
# repository file that does not exist fails (mkdocs.yml, scripts/mkdocs_hooks.py)
echo "mkdocs build --strict" >&2
site=$(mktemp -d)
"$bin/mkdocs" build --strict --quiet --site-dir "$site" || status=1
rm -rf "$site"
exit "$status"
