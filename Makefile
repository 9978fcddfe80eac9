# Two commands for a fresh machine with Python >= 3.11 and pip:
#   make demo   — install into .venv and run the main job (writes runs/demo/)
#   make test   — install into .venv (with dev tools) and run the whole test suite
# Both install every package at the version and hash of the lock in requirements/
# (base.txt for demo, dev.txt for test). Moving to new upstream releases is one step:
#   make upgrade — re-resolve the lock to the newest releases pyproject.toml allows, then make test
#   make lock    — re-resolve after editing pyproject.toml, keeping every pin that still fits
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
SHARED_MENAGERIE := $(abspath ../shared/menagerie)
export MENAGERIE_ROOT ?= $(if $(wildcard $(SHARED_MENAGERIE)),$(SHARED_MENAGERIE),)
export MUJOCO_GL ?= egl

# One resolution for every supported Python (>= 3.11) and platform, one version per package.
LOCK := $(BIN)/uv pip compile pyproject.toml requirements/build.in --universal --fork-strategy fewest \
	--python-version 3.11 --generate-hashes --no-header --quiet
DEV_EXTRAS := --extra dev --extra video --extra franka

.PHONY: demo test lint install install-dev lock upgrade bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

# pip checks every file against the lock's hashes; the project itself goes in without
# resolving anything (--no-deps) and is built with the locked setuptools (--no-build-isolation).
$(VENV)/.installed-%: requirements/%.txt pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --require-hashes -r $<
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $@

install: $(VENV)/.installed-base

install-dev: $(VENV)/.installed-dev

lock: install-dev
	$(LOCK) -o requirements/base.txt
	$(LOCK) $(DEV_EXTRAS) -o requirements/dev.txt

upgrade: install-dev
	$(LOCK) --upgrade -o requirements/base.txt
	$(LOCK) $(DEV_EXTRAS) --upgrade -o requirements/dev.txt
	$(MAKE) test

demo: install
	$(BIN)/tactile demo --out runs/demo

test: install-dev
	$(BIN)/python -m pytest -q

lint: install-dev
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/mypy

bench: install
	$(BIN)/tactile bench

clean:
	rm -rf $(VENV) runs .pytest_cache .mypy_cache .ruff_cache
