# gsdit: `make demo` and `make test` set everything up on a fresh machine, then run.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
# The CPU build of PyTorch; pinned here (not in pyproject) so GPU users can bring their own build.
TORCH  ?= torch==2.13.0

.PHONY: demo test lint format setup browser clean bench

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q "$(TORCH)"
	$(PY) -m pip install -q -e ".[dev]"
	touch $@

setup: $(VENV)/.installed

# Chromium and its driver (Debian's packages) for the viewer's browser test; quick when installed. Without
# root it only says so, and that test skips.
browser:
	@if command -v chromium >/dev/null && command -v chromedriver >/dev/null; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	  export DEBIAN_FRONTEND=noninteractive; \
	  apt-get update -qq && apt-get install -y -qq --no-install-recommends chromium chromium-driver; \
	else echo "browser: chromium/chromedriver missing; as root: make browser (the browser test skips)"; fi

demo: setup
	$(VENV)/bin/gsdit demo --out outputs/demo

test: setup browser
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
