# The two set-up commands on a fresh machine: `make demo` and `make test`.
# Both create .venv if missing, install hoic into it, and install the Debian packages for
# offscreen EGL rendering when running as root. Safe to repeat.

PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.hoic-installed

.PHONY: demo test test-slow lint format system-deps clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# PyTorch: the CPU build that these machines keep on disk (any torch >= 2.2 works; override
# with `make TORCH=torch test` for the newest release, a CUDA build of several GB).
TORCH ?= torch==2.13.0

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet '$(TORCH)'
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

system-deps:
	@sh scripts/install-system-deps.sh

demo: system-deps $(STAMP)
	MUJOCO_GL=egl $(BIN)/hoic demo --out demo-output

# The tests run in TEST_WORKERS processes (pytest-xdist). Python's bytecode caches are written
# even where PYTHONDONTWRITEBYTECODE is set: without them every test process (and every CLI or
# training subprocess a test starts) recompiles every module it imports.
TEST_WORKERS ?= 2
PYTEST := env -u PYTHONDONTWRITEBYTECODE MUJOCO_GL=egl $(BIN)/python -m pytest

test: system-deps $(STAMP)
	$(BIN)/ruff check src tests benchmarks scripts
	$(PYTEST) -n $(TEST_WORKERS) --dist worksteal

# The long tests (training runs, resumes, the long fuzzing, Ray): CI runs them after `make test`.
test-slow: system-deps $(STAMP)
	$(PYTEST) -n $(TEST_WORKERS) --dist worksteal -m slow

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks scripts
	$(BIN)/ruff format --check src tests benchmarks scripts

format: $(STAMP)
	$(BIN)/ruff format src tests benchmarks scripts
	$(BIN)/ruff check --fix src tests benchmarks scripts

clean:
	rm -rf $(VENV) demo-output .pytest_cache .ruff_cache
