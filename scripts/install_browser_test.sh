#!/usr/bin/env bash
# What the browser test (tests/browser/test_studio_live.py) needs, from the package registries
# only, idempotent (a second run only checks):
#   - Debian's chromium (apt, as root): the browser; nothing downloads one of its own;
#   - playwright in .venv (the `browser` extra, from requirements.lock): its driver only;
#   - the npm packages of tests/browser/host (package-lock.json): @foxglove/studio-base 1.48.0,
#     the last open-source Foxglove Studio, with react and react-dom 17.0.2, into the ignored
#     tests/browser/host/node_modules. The host page (index.html, host.js) loads their UMD
#     bundles as classic scripts, so there is nothing to bundle or build.
# Without these the browser test skips, saying what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
HOST=tests/browser/host

if ! command -v chromium >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "install_browser_test: installing chromium through apt" >&2
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium >/dev/null
  else
    echo "install_browser_test: chromium is missing; install it (e.g. 'sudo apt-get install chromium')" >&2
    exit 1
  fi
fi

# playwright (the driver only; no `playwright install`: the test drives Debian's chromium) is
# in requirements.lock, which the bootstrap installs.
bash scripts/bootstrap.sh
if ! command -v npm >/dev/null 2>&1; then
  echo "install_browser_test: npm is missing; install Node.js 20 and npm" >&2
  exit 1
fi
stamp="$HOST/node_modules/.krr-installed"
want=$(sha256sum "$HOST/package-lock.json" | cut -c1-16)
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  echo "install_browser_test: npm ci in $HOST (@foxglove/studio-base 1.48.0, react 17)" >&2
  (cd "$HOST" && npm ci --no-audit --no-fund --loglevel=error)
  echo "$want" > "$stamp"
fi
echo "install_browser_test: chromium $(chromium --version | awk '{print $2}'), playwright" \
     "$(.venv/bin/python -c 'from importlib.metadata import version; print(version("playwright"))'), studio-base" \
     "$(node -p 'require("./'"$HOST"'/node_modules/@foxglove/studio-base/package.json").version')" >&2
