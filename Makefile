# Two commands do everything on a fresh machine:
#   make serve   -> installs what it needs, serves http://$(HOST):$(PORT)
#   make test    -> installs what it needs, runs lint, type checks and the whole test suite
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
LOCK := requirements-dev.lock
STAMP := $(VENV)/.installed-from-lock
# the VDA 5050 schema validators of the npm package vda-5050-lib (tests/app/test_exports.py)
NODE_DIR := tests/app/vda5050
NODE_STAMP := $(NODE_DIR)/node_modules/.installed-from-lock
HOST ?= 127.0.0.1
PORT ?= 8000

.PHONY: venv test lint typecheck pytest lock bench clean serve openapi image-test bench-http native

venv: $(STAMP)

# The virtual environment is (re)built from the lock file whenever the lock is newer than it.
$(STAMP): $(LOCK)
	rm -rf $(VENV)
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -r $(LOCK)
	touch $@

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

typecheck: $(STAMP)
	$(VENV)/bin/mypy model planners app tracking

$(NODE_STAMP): $(NODE_DIR)/package-lock.json
	cd $(NODE_DIR) && npm ci --no-audit --no-fund
	touch $@

pytest: $(STAMP) $(NODE_STAMP) native
	$(PY) -m pytest $(PYTEST_ARGS)

test: lint typecheck pytest

# Refresh the pins after changing dependencies in pyproject.toml (needs the `uv` tool:
# `pip install uv` in any environment). Commit both lock files.
lock:
	uv pip compile pyproject.toml --python-version 3.11 -o requirements.lock
	uv pip compile pyproject.toml --extra dev --python-version 3.11 -o requirements-dev.lock

# The HTTP service on http://$(HOST):$(PORT) (interactive docs at /docs): one uvicorn process
# with the solver worker pool inside; settings from SRM_* variables (see app/core/config.py).
serve: $(STAMP) native
	HOST=$(HOST) PORT=$(PORT) $(PY) -m app

# The planner's compiled C functions (model.native), every family set, where this machine's
# planner loads them: about 30 s on two cores the first time, 2 s once they are there (so
# that no request, test or bench compiles one on first use; no compiler: interpreted).
NATIVE_JOBS ?= $(shell nproc 2>/dev/null || echo 1)
native: $(STAMP)
	$(PY) -m planners.native_build --jobs $(NATIVE_JOBS) --optional

# Regenerate the committed OpenAPI document from the app (tests fail when it is stale).
openapi: $(STAMP)
	$(PY) -m app.api.openapi openapi/openapi.json

# Build the Docker image without a Docker daemon (buildah, chroot isolation) and check it.
image-test:
	bash deploy/test-image.sh

bench-http: $(STAMP)
	$(PY) bench/http_bench.py

bench: $(STAMP)
	PYTHONPATH=. $(PY) bench/planner_bench.py

clean:
	rm -rf $(VENV) .mypy_cache .ruff_cache .pytest_cache
