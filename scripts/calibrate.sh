#!/usr/bin/env bash
# Remakes the shipped pocketsphinx calibration (speech/calibrations/pocketsphinx.json): the
# project's synthesised voice set (three espeak-ng voices), each file at three noise levels
# (white noise at 20, 10 and 5 dB SNR, seed 0), decoded by pocketsphinx under the question each
# file answers (docs/calibration.md).
set -euo pipefail
cd "$(dirname "$0")/.."
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
.venv/bin/krr-assistant speech-eval "$dir/voices-snr20-10-5" --make-recordings \
    --voices en-us,en-us+f3,en-gb --noise-snr 20,10,5 --seed 0
.venv/bin/krr-assistant speech-eval "$dir/voices-snr20-10-5" --asr pocketsphinx \
    --calibrate speech/calibrations/pocketsphinx.json
