#!/usr/bin/env bash
# make test-latest: the default test run in a throwaway environment built from the newest
# versions the registries serve today, so that drift is found on a day we choose. It resolves
# pyproject.toml's ranges afresh (scripts/lock.sh with SNAPSHOT=latest), prints every package
# whose newest version differs from requirements.lock, installs that resolution into
# .venv-latest/venv (hash-checked, like the bootstrap), runs scripts/test.sh there, and removes
# the environment afterwards (KEEP=1 keeps it). Arguments go to pytest.
set -uo pipefail
cd "$(dirname "$0")/.."
dir=.venv-latest
rm -rf "$dir" && mkdir -p "$dir"
[ "${KEEP:-0}" = 1 ] || trap 'rm -rf "$dir"' EXIT
[ -x .venv/bin/uv ] || bash scripts/bootstrap.sh || exit 1

OUT="$dir/latest.lock" SNAPSHOT=latest bash scripts/lock.sh || exit 1
pins() { grep -E '^[a-z0-9][^ ]*==' "$1" | sed 's/ .*//' | sort; }
echo "test-latest: what the newest versions change against requirements.lock:"
awk -F'==' 'FNR == NR {old[$1] = $2; next} {new[$1] = $2}
  END {
    for (k in old) if (old[k] != new[k]) printf "  %-24s %s -> %s\n", k, old[k], (k in new) ? new[k] : "(gone)"
    for (k in new) if (!(k in old)) printf "  %-24s (new) -> %s\n", k, new[k]
  }' <(pins requirements.lock) <(pins "$dir/latest.lock") | sort > "$dir/moved.txt"
if [ -s "$dir/moved.txt" ]; then cat "$dir/moved.txt"; else echo "  (nothing: the lock holds the newest versions)"; fi

KRR_VENV="$dir/venv" KRR_LOCK="$dir/latest.lock" bash scripts/bootstrap.sh || exit 1
KRR_VENV="$dir/venv" bash scripts/test.sh "$@"
rc=$?
echo "test-latest: exit $rc with the newest versions (resolved $(sed -n 's/^# snapshot: //p' "$dir/latest.lock"))"
exit "$rc"
