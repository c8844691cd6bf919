# The two commands a newcomer needs: `make run` (the main job on embedded defaults) and
# `make test` (the whole default test suite). Both bootstrap .venv themselves.
.PHONY: run test test-all test-latest lock lint bench clean bootstrap browser-deps

VENV := .venv/bin

bootstrap:
	@bash scripts/bootstrap.sh

run: bootstrap
	$(VENV)/krr-assistant run

test: bootstrap
	@bash scripts/test.sh

# The slow tests too, the browser test among them (it skips, saying why, if what
# scripts/install_browser_test.sh installs could not be installed).
test-all: bootstrap browser-deps
	@bash scripts/test.sh -m "slow or not slow"

# Re-resolve requirements.lock from pyproject.toml at the lock's own registry snapshot (an
# unchanged pyproject.toml gives the same file); `make lock SNAPSHOT=now` upgrades everything,
# `make lock LOCK_PYTHON=3.12` re-resolves for another Python.
lock: bootstrap
	@SNAPSHOT=$(SNAPSHOT) LOCK_PYTHON=$(LOCK_PYTHON) bash scripts/lock.sh

# The default suite in a throwaway environment of the newest versions the registries serve.
test-latest: bootstrap
	@bash scripts/test_latest.sh

browser-deps: bootstrap
	-@bash scripts/install_browser_test.sh

lint: bootstrap
	$(VENV)/ruff check .
	$(VENV)/lint-imports
	$(VENV)/mypy

clean:
	rm -rf .venv .venv-latest build *.egg-info .pytest_cache .mypy_cache .ruff_cache
