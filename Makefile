# Set-up and entry points. Each target creates .venv with python3.11 and installs the project.
PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-$(shell cat pyproject.toml | cksum | cut -d' ' -f1)

.PHONY: run test lint bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q -e '.[dev,cluster]'
	rm -f $(VENV)/.installed-*
	touch $@

run: $(STAMP)
	$(BIN)/cell

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy

# Two test processes or more (one per core, at most 4), a test file per process at a time so that
# the fixtures a module shares (a simulated cell, a server) are built once.
test: lint
	$(BIN)/pytest -q -n auto --maxprocesses=4 --dist loadfile

# The peer library movement-primitives builds a Cython extension: cython first, then the
# peer without build isolation (see bench/bench_skills.py).
bench: $(STAMP)
	$(BIN)/python -m pip install -q cython wheel setuptools pytransform3d
	$(BIN)/python -m pip install -q --no-build-isolation movement-primitives==0.9.1
	$(BIN)/python -m pip install -q -e '.[dev,cluster,bench]'
	$(BIN)/python bench/run.py

clean:
	rm -rf $(VENV) build *.egg-info
