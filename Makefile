# Two entry points for a fresh machine: `make demo` and `make test`.
# The interpreter for .venv: PYTHON=... if given, else the first python3.X (X >= 11) on PATH.
PYTHON ?=
VENV := .venv
BIN := $(VENV)/bin
OUT ?= out
# pip's "a new release of pip is available" notice is noise in a demo's output.
export PIP_DISABLE_PIP_VERSION_CHECK := 1

.PHONY: demo test lint clean

$(BIN)/python:
	@py=$$($(SHELL) tools/find-python.sh $(PYTHON)) && echo "$$py -m venv $(VENV)" && "$$py" -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(VENV)/.installed: $(BIN)/python pyproject.toml
	$(BIN)/pip install --quiet -e .
	touch $@

$(VENV)/.installed-test: $(VENV)/.installed
	$(BIN)/pip install --quiet -e ".[test]"
	touch $@

# Headless Chromium from Debian for the viewer's browser tests (tests/viz); skipped if present.
CHROMIUM ?= /usr/bin/chromium
$(CHROMIUM):
	-apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium

demo: $(VENV)/.installed
	$(BIN)/cnmpc reproduce --out $(OUT)

# One pytest worker per core (pytest-xdist); one BLAS thread each, so that the workers do not
# oversubscribe the cores (the tests' matrices are small, and some tests run wall-clock loops).
test: $(VENV)/.installed-test $(CHROMIUM)
	$(BIN)/ruff check src tests
	$(BIN)/ruff format --check src tests
	OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 $(BIN)/python -m pytest -q -n auto

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache
