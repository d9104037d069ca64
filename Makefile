# auvplan — install, test and demo pipelines.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
DEMO   := demo

.PHONY: install test demo clean bench

install: $(STAMP)

# torch first, pinned: the CPU wheel on this machine's disk; a looser pin pulls a CUDA build.
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e '.[test,marl]'
	touch $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest -q

# --- demo pipeline on the built-in synthetic ocean --------------------------------
$(DEMO)/ocean/forecast.nc: $(STAMP)
	$(BIN)/auvplan synth $(DEMO)/ocean --seed 0 --overwrite

$(DEMO)/field.nc: $(DEMO)/ocean/forecast.nc
	$(BIN)/auvplan prep $(DEMO)/ocean/forecast.nc --currents $(DEMO)/ocean/currents.nc -o $@ --overwrite

demo: $(DEMO)/field.nc
	$(BIN)/auvplan info $(DEMO)/field.nc

bench: $(STAMP)
	$(BIN)/python benchmarks/prep.py
	$(BIN)/python benchmarks/synth.py

clean:
	rm -rf $(DEMO)
