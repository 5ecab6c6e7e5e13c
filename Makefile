# make demo: plan one shelf problem with the shipped checkpoint, execute it with the Panda (closed loop), write runs/demo/.  make test: the test suite.
# Both create or refresh .venv first (torch comes from the local CPU wheel: torch==2.13.0).
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
TAMP   := $(VENV)/bin/tamp
STAMP  := $(VENV)/.installed

.PHONY: demo test bench clean

$(STAMP): pyproject.toml Makefile
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e '.[test,cluster,real]'
	touch $(STAMP)

demo: $(STAMP)
	mkdir -p runs/demo
	$(TAMP) plan domains/shelf/problems/to_top_board.pddl --robot --max-replans 2 \
	    --json runs/demo/plan.json --png runs/demo/plan.png --record runs/demo

test: $(STAMP)
	$(PY) -m pytest -q tests

bench: $(STAMP)
	$(PY) benchmarks/datagen.py

clean:
	rm -rf $(VENV) runs/demo *.egg-info
