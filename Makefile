# gsdit: `make demo` and `make test` set everything up on a fresh machine, then run.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
# The CPU build of PyTorch; pinned here (not in pyproject) so GPU users can bring their own build.
TORCH  ?= torch==2.13.0

.PHONY: demo test lint format setup clean bench

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q "$(TORCH)"
	$(PY) -m pip install -q -e ".[dev]"
	touch $@

setup: $(VENV)/.installed

demo: setup
	$(VENV)/bin/gsdit demo --out outputs/demo

test: setup
	$(VENV)/bin/ruff check gsdit tests benchmarks
	$(VENV)/bin/ruff format --check gsdit tests benchmarks
	$(PY) -m pytest -q

lint:
	$(VENV)/bin/ruff check --fix gsdit tests benchmarks
	$(VENV)/bin/ruff format gsdit tests benchmarks

bench: setup
	$(PY) benchmarks/render.py

clean:
	rm -rf $(VENV) outputs
