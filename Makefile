# auvplan — install, test, the demo pipeline and the paper's experiments.
# Targets are files, so `make` re-runs only what changed.
PYTHON  ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
AUVPLAN := $(BIN)/auvplan

.PHONY: install test demo bench clean
.DELETE_ON_ERROR:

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

bench: $(STAMP)
	$(BIN)/python -m benchmarks.prep
	$(BIN)/python -m benchmarks.env
	$(BIN)/python -m benchmarks.replay
	$(BIN)/python -m benchmarks.train
	$(BIN)/python -m benchmarks.plan
	$(BIN)/python -m benchmarks.assimilate

# --- demo: the whole pipeline on the built-in synthetic ocean (a few minutes on 2 cores) ----
DEMO          := demo
DEMO_SCENARIO := examples/scenarios/table4.yaml
DEMO_EPISODES ?= 400
DEMO_PLANNERS := random greedy lawnmower

$(DEMO)/ocean/forecast.nc: $(STAMP)
	$(AUVPLAN) synth $(DEMO)/ocean --seed 0 --overwrite

$(DEMO)/field.nc: $(DEMO)/ocean/forecast.nc
	$(AUVPLAN) prep $(DEMO)/ocean/forecast.nc --currents $(DEMO)/ocean/currents.nc -o $@ --overwrite

$(DEMO)/runs/gru/checkpoint.pt: $(DEMO)/field.nc $(DEMO_SCENARIO) examples/train/demo.yaml
	rm -rf $(DEMO)/runs/gru
	$(AUVPLAN) train --field $< --scenario $(DEMO_SCENARIO) --config examples/train/demo.yaml \
	    --agent gru --episodes $(DEMO_EPISODES) --seed 0 --device cpu -o $(DEMO)/runs/gru

$(DEMO)/paths/learned.nc: $(DEMO)/runs/gru/checkpoint.pt
	mkdir -p $(DEMO)/paths
	$(AUVPLAN) plan --field $(DEMO)/field.nc --scenario $(DEMO_SCENARIO) --checkpoint $< \
	    --truth $(DEMO)/ocean/truth.nc --format geojson -o $@ --overwrite

$(DEMO)/paths/%.nc: $(DEMO)/field.nc
	mkdir -p $(DEMO)/paths
	$(AUVPLAN) plan --field $< --scenario $(DEMO_SCENARIO) --planner $* --truth $(DEMO)/ocean/truth.nc -o $@ --overwrite

DEMO_PATHS := $(DEMO)/paths/learned.nc $(DEMO_PLANNERS:%=$(DEMO)/paths/%.nc)

$(DEMO)/analysis.nc: $(DEMO_PATHS)
	$(AUVPLAN) assimilate --prior $(DEMO)/ocean/ensemble.nc --truth $(DEMO)/ocean/truth.nc \
	    --obs $(DEMO)/paths/random.nc $(foreach p,learned greedy lawnmower,--compare $(DEMO)/paths/$(p).nc) \
	    -o $@ --overwrite

$(DEMO)/report/report.md: $(DEMO)/analysis.nc
	$(AUVPLAN) report $(DEMO) -o $(DEMO)/report

demo: $(DEMO)/report/report.md
	@echo "report: $(DEMO)/report/report.md"

clean:
	rm -rf $(DEMO)
