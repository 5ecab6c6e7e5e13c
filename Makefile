# make demo: generate a few episodes and render one scene.  make test: the test suite.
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
	$(TAMP) generate --domain table --episodes 6 --steps 2 --workers 2 --seed 0 --out data/demo --resume
	$(TAMP) data check data/demo
	$(TAMP) data info data/demo
	mkdir -p out
	$(TAMP) scene --domain shelf --seed 3 --png out/demo_scene.png

test: $(STAMP)
	$(PY) -m pytest -q tests

bench: $(STAMP)
	$(PY) benchmarks/datagen.py

clean:
	rm -rf $(VENV) data/demo out *.egg-info
