#!/usr/bin/env bash
# Make the project runnable on a fresh machine: a virtual environment in .venv with the project
# and its extras installed, and espeak-ng (for pyttsx3 and the tests' audio) through apt where we
# are root and it is missing; likewise the microphone path's sound stack (PortAudio, ALSA's
# PulseAudio plugin, PulseAudio itself for the tests' virtual room). Idempotent: a second run
# only checks.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
EXTRAS=${KRR_EXTRAS:-dev,vosk-test,bench,mic}
STAMP=.venv/.krr-installed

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

if [ ! -x .venv/bin/python ]; then
  echo "bootstrap: creating .venv with $($PY --version)" >&2
  "$PY" -m venv .venv
fi
want="$EXTRAS $(sha256sum pyproject.toml | cut -c1-16)"
if [ ! -f "$STAMP" ] || [ "$(cat "$STAMP")" != "$want" ]; then
  echo "bootstrap: installing krr-assistant[$EXTRAS] into .venv" >&2
  log=.venv/pip-install.log
  if ! { .venv/bin/python -m pip install --upgrade pip && .venv/bin/python -m pip install -e ".[$EXTRAS]"; } >"$log" 2>&1; then
    tail -n 30 "$log" >&2
    echo "bootstrap: pip install failed (full log: $log)" >&2
    exit 1
  fi
  echo "$want" > "$STAMP"
fi
