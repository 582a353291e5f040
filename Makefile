# mvcap: `make demo` runs the main job on a built-in example, `make test` runs the tests.
# Both create .venv and install what is missing, Debian's libusb-1.0-0 included (Open3D needs it).

SHELL := /bin/bash
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.mvcap-installed
DEMO := out/demo

.PHONY: demo test lint format bench minimums blender system-deps clean

# paper-cg rendered once (synth replaces the folder only when complete), then run, eval and
# report; a rerun resumes (--force: a changed default configuration redoes only what it changes).
demo: $(STAMP)
	@test -f $(DEMO)/capture/skeleton.json || $(BIN)/mvcap synth paper-cg $(DEMO)/capture --force --quiet
	$(BIN)/mvcap run $(DEMO)/capture $(DEMO)/run --force --quiet
	$(BIN)/mvcap eval $(DEMO)/run --gt $(DEMO)/capture/ground_truth --methods icp,rho_c,rho_p,full --force --quiet
	$(BIN)/mvcap report $(DEMO)/run
	@echo "demo report: $(abspath $(DEMO)/run/report/index.html)"

test: $(STAMP)
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

bench: $(STAMP)
	$(BIN)/python -m bench

# Every declared lower bound installed in a throwaway venv, then the smoke tests (.ci/minimums).
minimums:
	PYTHON=$(PYTHON) bash .ci/minimums

# Blender as a Python module for the import test (tests/data_tools/test_blender.py), in its own
# venv: bpy 5.0 needs Python 3.11 and numpy < 2, mvcap's OpenCV needs numpy >= 2.
blender: .venv-blender/bin/python
.venv-blender/bin/python:
	@command -v python3.11 >/dev/null || { echo "bpy 5.0 needs python3.11 on PATH" >&2; exit 1; }
	python3.11 -m venv .venv-blender
	.venv-blender/bin/python -m pip install -q "bpy==5.0.1"

system-deps:
	@if ! /sbin/ldconfig -p 2>/dev/null | grep -q 'libusb-1\.0\.so\.0'; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "installing Debian's libusb-1.0-0 (Open3D loads it at import)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libusb-1.0-0 >/dev/null; \
	  else \
	    echo "mvcap needs Debian's libusb-1.0-0 for Open3D: run 'sudo apt-get install -y libusb-1.0-0', then make again" >&2; \
	    exit 1; \
	  fi; \
	fi

$(STAMP): pyproject.toml | system-deps
	@test -n "$(PYTHON)" || { echo "mvcap needs Python >= 3.10 (python3.11 or python3 on PATH)" >&2; exit 1; }
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test,view,completion]'
	@touch $@

clean:
	rm -rf $(VENV) .venv-blender out build *.egg-info
