# make demo: plan one shelf problem with the shipped checkpoint, execute it with the Panda (closed loop), write runs/demo/.
# make test: the whole test suite (slow tests included).  make test-fast: the suite without tests marked slow.
# Each target first creates or refreshes .venv, system packages included (torch comes from the local CPU wheel).
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
TAMP   := $(VENV)/bin/tamp
STAMP  := $(VENV)/.installed
# Debian packages the Python dependencies load at import time: open3d (the `real` extra) needs libusb.
SYSTEM_PACKAGES := libusb-1.0-0

.PHONY: demo test test-fast bench clean system-packages

system-packages:
	@missing=""; for p in $(SYSTEM_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -z "$$missing" ]; then exit 0; fi; \
	if ! command -v apt-get >/dev/null; then \
	    echo "warning: system package(s)$$missing missing and no apt-get here; .ply/.pcd observations will not load (install them with your package manager)" >&2; exit 0; fi; \
	if [ "$$(id -u)" != 0 ]; then SUDO=sudo; else SUDO=; fi; \
	echo "installing system package(s):$$missing"; \
	$$SUDO apt-get update -q >/dev/null && $$SUDO apt-get install -y -q $$missing >/dev/null \
	    || echo "warning: could not install$$missing; the tests that need it are skipped and .ply/.pcd observations will not load" >&2

$(STAMP): pyproject.toml Makefile
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e '.[test,cluster,real]'
	touch $(STAMP)

demo: system-packages $(STAMP)
	mkdir -p runs/demo
	$(TAMP) plan domains/shelf/problems/to_top_board.pddl --robot --max-replans 2 \
	    --json runs/demo/plan.json --png runs/demo/plan.png --record runs/demo

test: system-packages $(STAMP)
	$(PY) -m pytest -q tests

test-fast: system-packages $(STAMP)
	$(PY) -m pytest -q -m "not slow" tests

bench: $(STAMP)
	$(PY) benchmarks/datagen.py

clean:
	rm -rf $(VENV) runs/demo *.egg-info
