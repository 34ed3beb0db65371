# Two commands do everything on a fresh machine:
#   make reproduce   set up .venv, then run the main job (lcil reproduce, quick preset)
#   make test        set up .venv, run `make lint`, build the docs (strict), then the whole test suite; then the env
#                    tests again on the lowest supported gymnasium (GYM_LOW), in .venv-gym-low
# While working on the code:
#   make test-fast   every test not marked `slow` (no training beyond a few steps, no
#                    reproduce, no fault matrix, no Ray/Optuna/MLflow/browser): after each change
#   make lint        ruff (lint and format) and mypy, with the settings in pyproject.toml
#   make docs        the documentation site (MkDocs) into site/
VENV   ?= .venv
PY     := $(VENV)/bin/python
# torch 2.13.0 (CPU) lies on this kind of machine's disk; any torch the user already
# has in the venv is kept.
TORCH  ?= torch==2.13.0
OUT    ?= runs/quick
# The lowest gymnasium lcil supports (pyproject.toml: gymnasium>=0.29.1); .venv has the newest.
GYM_LOW ?= gymnasium==0.29.1
VENV_LOW ?= .venv-gym-low
PY_LOW := $(VENV_LOW)/bin/python

.PHONY: setup reproduce lint test test-fast test-gym-low bench docs clean

# What ruff checks and formats (mypy's files are in pyproject.toml).
LINTED := src tests benchmarks examples
# Two workers: the machines this is run on have two cores. The 25 slowest tests are printed
# so that a test growing slow shows.
PYTEST := $(PY) -m pytest -q -n 2 --durations=25

setup: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -c "import torch" 2>/dev/null || $(PY) -m pip install -q "$(TORCH)"
	$(PY) -m pip install -q -e ".[dev]"
	touch $@

reproduce: setup
	$(VENV)/bin/lcil reproduce --out $(OUT)

# The fault suite (tests/faults: kills, interrupts, damaged files) is part of the one run;
# its slow cells are marked `slow`, so `make test-fast` leaves them out.
test: setup lint
	$(VENV)/bin/mkdocs build --strict --quiet
	$(PYTEST)
	$(MAKE) test-gym-low

test-fast: setup
	$(PYTEST) -m "not slow"

lint: setup
	$(PY) -m ruff check $(LINTED)
	$(PY) -m ruff format --check $(LINTED)
	$(PY) -m mypy

# tests/envs (the env, its wrappers, SB3) on the lowest supported gymnasium.
test-gym-low: $(VENV_LOW)/.installed
	$(PY_LOW) -m pytest -q -n 2 -p no:cacheprovider tests/envs

$(VENV_LOW)/.installed: pyproject.toml
	test -x $(PY_LOW) || python3 -m venv $(VENV_LOW)
	$(PY_LOW) -c "import torch" 2>/dev/null || $(PY_LOW) -m pip install -q "$(TORCH)"
	$(PY_LOW) -m pip install -q -e ".[sb3,render]" "pytest>=8" "pytest-xdist>=3.5" "pytest-timeout>=2.3" "filelock>=3.12" "$(GYM_LOW)"
	$(PY_LOW) -c "import gymnasium; assert gymnasium.__version__ == '$(GYM_LOW)'.split('==')[1], gymnasium.__version__"
	touch $@

# The documentation site, into site/ (its pages' results tables: python docs/render_results.py).
docs: setup
	$(VENV)/bin/mkdocs build --strict

bench: setup
	$(PY) -m pip install -q -e ".[bench]"
	for f in benchmarks/bench_*.py; do $(PY) $$f || exit 1; done

clean:
	rm -rf $(VENV) $(VENV_LOW) runs site
