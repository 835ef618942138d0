# smasense: `make run` serves the dashboard on the simulated rig; `make test` runs the whole suite.
# Both create the virtual environment and install what they need on first use.

PYTHON ?= $(shell command -v python3.11 2>/dev/null || command -v python3)
VENV   ?= .venv
BIN    := $(VENV)/bin
HOST   ?= 127.0.0.1
PORT   ?= 8000
PYTEST_ARGS ?=

.PHONY: run test install install-test system-deps firmware flash bench reproduce screenshots clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

# --no-compile, then compileall: pip byte-compiles file by file on one core (a fresh test install took 78 s
# with it, 32 s without), and skips it altogether where PYTHONDONTWRITEBYTECODE is set, as on the 2-core
# machine the suite is timed on. There nothing imported was ever cached, and every process (a server, a
# spawned worker, a command) compiled its imports again: 9.6 s of CPU to import the server, scikit-learn and
# SciPy, 2.5 s from the bytecode (2026-12-25). compileall writes the bytecode whatever that variable says, on
# every core (about 16 s for a test install).
COMPILE = $(BIN)/python -m compileall -q -j 0 $(VENV)/lib backend/smasense

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/pip install -q --no-compile -e '.[hardware]'
	$(COMPILE)
	$(BIN)/smasense prepare
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/pip install -q --no-compile -e '.[test]'
	$(COMPILE)
	$(BIN)/smasense prepare
	touch $@ $(VENV)/.installed

install: $(VENV)/.installed
install-test: $(VENV)/.installed-test

run: $(VENV)/.installed
	$(BIN)/smasense serve --host $(HOST) --port $(PORT)

system-deps:
	bash scripts/system-deps.sh

# the board's firmware for the AVR (Debian's gcc-avr, avr-libc and arduino-core-avr, with simavr and
# libsimavr-dev for its test: system-deps installs them), its flash and RAM against their budgets;
# `make flash PORT=/dev/ttyACM0` puts it on a board (docs/firmware.md)
firmware: system-deps
	$(MAKE) --no-print-directory -C firmware

flash:
	@case "$(PORT)" in /dev/*|COM*) ;; *) echo "name the board's serial port: make flash PORT=/dev/ttyACM0"; exit 2;; esac
	$(MAKE) --no-print-directory -C firmware flash PORT=$(PORT) BOARD=$(or $(BOARD),mega)

# The Python packages and the system packages install side by side (one waits on PyPI, the other on Debian);
# the type check runs beside the firmware's build and before the suite: beside the suite it took the suite's
# idle share and then some (the suite 490 s with it, 428 s without, on the 2-core machine, 2026-12-25).
# Either failing fails the target, and both are reported.
test:
	$(MAKE) --no-print-directory -j2 install-test system-deps
	@$(BIN)/mypy > $(VENV)/mypy.log 2>&1 & mypy=$$!; \
	$(MAKE) --no-print-directory firmware; built=$$?; \
	wait $$mypy; typed=$$?; echo "$(BIN)/mypy"; cat $(VENV)/mypy.log; \
	[ $$built -eq 0 ] && [ $$typed -eq 0 ]
	$(BIN)/ruff check backend tests bench examples scripts docs/figures
	$(BIN)/python -m pytest $(PYTEST_ARGS)

# the README's screenshots, remade by the browser tests that reach each view
screenshots: $(VENV)/.installed-test system-deps
	SMASENSE_SCREENSHOTS_DIR=docs/screenshots $(BIN)/python -m pytest -q tests/browser -k "forms_come or replays or estimator_views or long_window or real_units or walks_the_pipeline"

bench: $(VENV)/.installed-test
	$(BIN)/python bench/run_all.py

clean:
	rm -rf $(VENV) .pytest_cache
