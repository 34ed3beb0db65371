# Two commands do everything on a fresh machine:
#   make reproduce   set up .venv, then run the main job (lcil reproduce, quick preset)
#   make test        set up .venv, then run the test suite
VENV   ?= .venv
PY     := $(VENV)/bin/python
# torch 2.13.0 (CPU) lies on this kind of machine's disk; any torch the user already
# has in the venv is kept.
TORCH  ?= torch==2.13.0
OUT    ?= runs/quick

.PHONY: setup reproduce test bench clean

setup: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -c "import torch" 2>/dev/null || $(PY) -m pip install -q "$(TORCH)"
	$(PY) -m pip install -q -e ".[dev]"
	touch $@

reproduce: setup
	$(VENV)/bin/lcil reproduce --out $(OUT)

test: setup
	$(PY) -m pytest -q -n 2

bench: setup
	$(PY) -m pip install -q -e ".[bench]"
	for f in benchmarks/bench_*.py; do $(PY) $$f || exit 1; done

clean:
	rm -rf $(VENV) runs
