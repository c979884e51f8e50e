# skyemu — `make run` and `make test` set everything up on a fresh machine.
SHELL := /bin/bash
VENV  := .venv
PY    := $(VENV)/bin/python
SCENARIO ?= scenarios/third.json

# The first Python >= 3.11 on PATH (override: make PYTHON=/path/to/python3.12).
PY_CANDIDATES ?= python3.13 python3.12 python3.11 python3
PY_OK := import sys; sys.exit(sys.version_info < (3, 11))
PYTHON ?= $(shell for p in $(PY_CANDIDATES); do \
  if command -v $$p >/dev/null 2>&1 && $$p -c '$(PY_OK)' 2>/dev/null; then command -v $$p; break; fi; done)
# A .venv made by an older Python (or a broken one) is rebuilt: its stamp then never matches.
HASH  := $(shell sha1sum pyproject.toml | cut -c1-10)
VENV_OK := $(shell test -x $(PY) && $(PY) -c '$(PY_OK)' 2>/dev/null && echo yes)
STAMP := $(if $(VENV_OK),$(VENV)/.installed-$(HASH),$(VENV)/.rebuild)
SYS   := $(VENV)/.sysdeps

.PHONY: run test bench lint format clean install sysdeps view venv python

install: $(STAMP)

# Which Python the venv is made with (or exactly what to install).
python:
	@if [ -z "$(PYTHON)" ]; then \
	  echo "error: skyemu needs Python >= 3.11, and none of $(PY_CANDIDATES) on PATH is one."; \
	  echo "  Debian/Ubuntu: sudo apt-get install python3.11 python3.11-venv  (or python3.12 / python3.13)"; \
	  echo "  Fedora: sudo dnf install python3.12   macOS: brew install python@3.12   any: pyenv install 3.12"; \
	  echo "  then run make again, or point at it: make PYTHON=/path/to/python3.12"; \
	  exit 1; fi
	@$(PYTHON) -c '$(PY_OK)' 2>/dev/null || { echo "error: PYTHON=$(PYTHON) is not Python >= 3.11"; exit 1; }
	@echo "python: $(PYTHON) ($$($(PYTHON) -V 2>&1))"

# The virtual environment itself, rebuilt when it was made by a Python older than 3.11 or is broken.
venv: python
	@if [ -e $(VENV) ] && ! { test -x $(PY) && $(PY) -c '$(PY_OK)' 2>/dev/null; }; then \
	  echo "$(VENV) was made by $$($(PY) -V 2>&1 || echo 'a Python that is gone'); rebuilding it with $(PYTHON)"; \
	  rm -rf $(VENV); fi
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml
	@$(MAKE) --no-print-directory venv
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test,emu,viewer]'
	@rm -f $(VENV)/.installed-* $(VENV)/.rebuild
	@touch $(VENV)/.installed-$(HASH)

# Debian packages the tests use (network tools for the emulated mode, Chromium for the viewer test).
# Needs root and apt; skipped otherwise (those tests then skip with a reason).
sysdeps: $(SYS)

$(SYS): | $(STAMP)
	@if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	  need=""; for p in iperf3 tcpdump iproute2 iputils-ping chromium; do dpkg -s $$p >/dev/null 2>&1 || need="$$need $$p"; done; \
	  if [ -n "$$need" ]; then apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$need; fi; \
	else echo "sysdeps: not root or no apt-get; network-emulation tests will be skipped"; fi
	@touch $@

run: $(STAMP)
	$(VENV)/bin/skyemu run $(SCENARIO)

test: $(STAMP) $(SYS)
	$(PY) -m pytest

bench: $(STAMP)
	@for b in benchmarks/*.py; do echo "# $$b"; $(PY) $$b || exit $$?; done

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks examples
	$(VENV)/bin/ruff format --check src tests benchmarks examples
	$(VENV)/bin/pyright

format: $(STAMP)
	$(VENV)/bin/ruff format src tests benchmarks
	$(VENV)/bin/ruff check --fix src tests benchmarks

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache build *.egg-info src/*.egg-info

# Open the first scenario in the browser (http://127.0.0.1:8080); drive the drone's target with U/J/H/K
# (forward/back/left/right), O/L (up/down), Y/I (yaw) or the gizmo. See docs/viewer.md.
view: $(STAMP)
	$(VENV)/bin/skyemu run scenarios/first.json --viewer
