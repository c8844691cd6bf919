#!/usr/bin/env bash
# The whole default test run: layering contract, lint, the docs' links, then pytest.
# pytest's exit 5 ("no tests collected") is a failure here, never a silent pass.
set -uo pipefail
cd "$(dirname "$0")/.."
VENV=${KRR_VENV:-.venv}
export PYTHONHASHSEED=0 PYTHONDONTWRITEBYTECODE=1 MPLBACKEND=Agg OPENBLAS_NUM_THREADS=1
out=$("$VENV"/bin/lint-imports --no-cache 2>&1) || { echo "$out" >&2; exit 1; }
echo "import contracts kept: $(echo "$out" | grep -c KEPT)"
"$VENV"/bin/ruff check --quiet . || exit 1
"$VENV"/bin/mypy --no-error-summary || exit 1
echo "ruff and mypy clean"
"$VENV"/bin/python scripts/check_links.py || exit 1
"$VENV"/bin/python -m pytest -q -m "not slow" -p no:cacheprovider "$@"
rc=$?
if [ "$rc" = 5 ]; then echo "test.sh: pytest collected no tests: failing" >&2; exit 1; fi
exit "$rc"
