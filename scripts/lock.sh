#!/usr/bin/env bash
# Writes requirements.lock: every package that the bootstrap installs (the runtime, every extra
# in pyproject.toml, the tools `make test` runs, and the bootstrap's own pip, setuptools and uv),
# at exact versions with the sha256 of every file the registry serves for them.
#
# The resolution is made against the registry as it stood at one instant (uv's
# --exclude-newer), the "snapshot" line of the lock itself, so that re-running this on an
# unchanged pyproject.toml writes the same file, byte for byte. Upgrading is a deliberate step:
#   scripts/lock.sh                     re-resolve at the lock's own snapshot (pyproject changes)
#   SNAPSHOT=now scripts/lock.sh        move the snapshot to this instant (an upgrade)
#   SNAPSHOT=2027-01-15T00:00:00Z ...   move it to a chosen instant
#   LOCK_PYTHON=3.12 scripts/lock.sh    resolve for another Python minor version
# With OUT=FILE and SNAPSHOT=latest it writes an unlocked resolution of the newest versions
# instead (make test-latest uses that).
set -euo pipefail
cd "$(dirname "$0")/.."
LOCK=requirements.lock
OUT=${OUT:-$LOCK}
# The Python minor version the lock is for: the lock's own, unless LOCK_PYTHON moves it.
PYTHON_LOCK=${LOCK_PYTHON:-$(sed -n 's/^# python: //p' "$LOCK" 2>/dev/null || true)}
PYTHON_LOCK=${PYTHON_LOCK:-3.11}
PLATFORM=x86_64-unknown-linux-gnu

UV=${UV:-.venv/bin/uv}
if [ ! -x "$UV" ]; then
  bash scripts/bootstrap.sh
fi

snapshot=${SNAPSHOT:-$(sed -n 's/^# snapshot: //p' "$LOCK" 2>/dev/null || true)}
if [ -z "$snapshot" ]; then
  echo "lock: $LOCK names no snapshot; give one (SNAPSHOT=now or SNAPSHOT=2026-12-24T00:00:00Z)" >&2
  exit 2
fi
[ "$snapshot" = now ] && snapshot=$(date -u +%Y-%m-%dT%H:%M:%SZ)
newer=(--exclude-newer "$snapshot")
if [ "$snapshot" = latest ]; then
  newer=()
  snapshot="latest, resolved at $(date -u +%Y-%m-%dT%H:%M:%SZ)"
fi

tmp=$(mktemp)
trap 'rm -f "$tmp"' EXIT
"$UV" pip compile pyproject.toml scripts/lock-tools.in --all-extras --generate-hashes \
    --python-version "$PYTHON_LOCK" --python-platform "$PLATFORM" ${newer[@]+"${newer[@]}"} \
    --no-header --quiet --no-config -o "$tmp"
{
  echo "# krr-assistant's lock: what the bootstrap installs, exact versions with hashes."
  echo "# Written by scripts/lock.sh (make lock) from pyproject.toml and scripts/lock-tools.in;"
  echo "# never edit it by hand. docs/development.md says how to upgrade."
  echo "# python: $PYTHON_LOCK"
  echo "# platform: $PLATFORM"
  echo "# snapshot: $snapshot"
  cat "$tmp"
} > "$OUT.tmp"
mv "$OUT.tmp" "$OUT"
echo "lock: wrote $OUT ($(grep -c '^[a-z0-9]' "$OUT") packages, Python $PYTHON_LOCK, registry as of $snapshot)" >&2
