# The two commands a newcomer needs: `make run` (the main job on embedded defaults) and
# `make test` (the whole default test suite). Both bootstrap .venv themselves.
.PHONY: run test test-all lint bench clean bootstrap

VENV := .venv/bin

bootstrap:
	@bash scripts/bootstrap.sh

run: bootstrap
	$(VENV)/krr-assistant run

test: bootstrap
	@bash scripts/test.sh

test-all: bootstrap
	@bash scripts/test.sh -m "slow or not slow"

lint: bootstrap
	$(VENV)/ruff check .
	$(VENV)/lint-imports
	$(VENV)/mypy

clean:
	rm -rf .venv build *.egg-info .pytest_cache .mypy_cache .ruff_cache
