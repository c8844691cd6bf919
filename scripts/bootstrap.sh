#!/usr/bin/env bash
# Make the project runnable on a fresh machine: a virtual environment in .venv with the project
# and its extras installed, and espeak-ng (for pyttsx3 and the tests' audio) through apt where we
# are root and it is missing; likewise the microphone path's sound stack (PortAudio, ALSA's
# PulseAudio plugin, PulseAudio itself for the tests' virtual room). Idempotent: a second run
# only checks.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
# The environment and the lock it is installed from; make test-latest points both elsewhere.
VENV=${KRR_VENV:-.venv}
LOCK=${KRR_LOCK:-requirements.lock}
STAMP=$VENV/.krr-installed

# The lock was resolved for one Python minor version: refuse any other before building anything.
lock_py=$(sed -n 's/^# python: //p' "$LOCK")
py_of() { "$1" -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null || echo "none"; }
for candidate in "$PY" "$VENV/bin/python"; do
  [ "$candidate" = "$VENV/bin/python" ] && [ ! -x "$candidate" ] && continue
  have=$(py_of "$candidate")
  if [ "$have" != "$lock_py" ]; then
    echo "bootstrap: $LOCK was made for Python $lock_py, but $candidate is Python $have;" \
         "set PYTHON=python$lock_py (and remove $VENV), or re-lock: make lock LOCK_PYTHON=$have" >&2
    exit 2
  fi
done

if ! command -v espeak-ng >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "bootstrap: installing espeak-ng and sox through apt" >&2
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq espeak-ng sox) >/dev/null \
      || echo "bootstrap: apt could not install espeak-ng; speech output will be text only" >&2
  else
    echo "bootstrap: espeak-ng is missing; install it (e.g. 'sudo apt-get install espeak-ng') for spoken output" >&2
  fi
fi

# The microphone path (`run --mic`, `devices`, the virtual-room tests): PortAudio for sounddevice,
# ALSA's PulseAudio plugin so PortAudio's default device is PulseAudio's, and PulseAudio.
MIC_DEBS="pulseaudio pulseaudio-utils libportaudio2 libasound2-plugins"
missing=""
if command -v dpkg-query >/dev/null 2>&1; then
  for deb in $MIC_DEBS; do
    dpkg-query -W -f='${Status}' "$deb" 2>/dev/null | grep -q "ok installed" || missing="$missing $deb"
  done
fi
if [ -n "$missing" ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "bootstrap: installing$missing through apt" >&2
    # shellcheck disable=SC2086  # the list is word-split on purpose
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $missing) >/dev/null \
      || echo "bootstrap: apt could not install$missing; run --mic will read typed input" >&2
  else
    echo "bootstrap: for the microphone install$missing (e.g. 'sudo apt-get install$missing')" >&2
  fi
fi

if [ ! -x "$VENV/bin/python" ]; then
  echo "bootstrap: creating $VENV with $($PY --version)" >&2
  "$PY" -m venv "$VENV"
fi
# Everything comes from the lock, hash-checked and without resolving anything: first pip itself
# and setuptools, then every other package, then the project as an editable install built with
# the locked setuptools (no build isolation, so no build backend is fetched unpinned).
lock_id="$LOCK sha256:$(sha256sum "$LOCK" | cut -c1-12) (Python $lock_py, registry as of $(sed -n 's/^# snapshot: //p' "$LOCK"))"
want="$lock_id $(sha256sum pyproject.toml | cut -c1-16)"
if [ ! -f "$STAMP" ] || [ "$(cat "$STAMP")" != "$want" ]; then
  echo "bootstrap: installing from $lock_id into $VENV" >&2
  log=$VENV/pip-install.log
  pip=("$VENV/bin/python" -m pip install --disable-pip-version-check --no-input)
  tools=$(mktemp)
  trap 'rm -f "$tools"' EXIT
  awk '/^(pip|setuptools)==/{keep=1} /^[a-z0-9]/ && !/^(pip|setuptools)==/{keep=0} keep' "$LOCK" > "$tools"
  if ! { "${pip[@]}" --require-hashes --no-deps -r "$tools" \
         && "${pip[@]}" --require-hashes --no-deps -r "$LOCK" \
         && "${pip[@]}" --no-deps --no-build-isolation -e . \
         && "$VENV/bin/python" -m pip check; } >"$log" 2>&1; then
    tail -n 30 "$log" >&2
    echo "bootstrap: pip install failed (full log: $log)" >&2
    exit 1
  fi
  echo "$want" > "$STAMP"
fi
echo "bootstrap: $VENV holds $lock_id" >&2
