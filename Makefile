# auvplan — install, test, the demo pipeline and the paper's experiments.
# Targets are files, so `make` re-runs only what changed.
PYTHON  ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
AUVPLAN := $(BIN)/auvplan

# NATURE: the synthetic truth of make suite and make cycle: identical (one more run of the forecast system) or fraternal
# (a nature run the forecast system lacks; docs/synthetic-ocean.md), e.g. make suite NATURE=fraternal
NATURE ?= identical

.PHONY: install lint test quickstart demo cycle bench learning suite clean scenario1 scenario2 scenario3 fleet-size
.DELETE_ON_ERROR:
.SECONDARY:  # keep checkpoints and paths between pipeline steps

install: $(STAMP)

# torch first, pinned: the CPU wheel on this machine's disk; a looser pin pulls a CUDA build.
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e '.[test,marl,dask,ray,zarr]'
	touch $(STAMP)

lint: $(STAMP)
	$(BIN)/ruff check auvplan tests benchmarks experiments

# the tests on PYTEST_WORKERS processes, a test file per worker (module fixtures are built once): 6 min on the 2-core
# reference machine against 12 in one process; PYTEST_WORKERS=0 runs them in this process
PYTEST_WORKERS ?= 2
test: lint
	$(BIN)/python -m pytest -q $(if $(filter 0,$(PYTEST_WORKERS)),,-n $(PYTEST_WORKERS) --dist loadfile)

# --- quickstart: a tiny synthetic ocean through prep, three planners, assimilate and report (about a minute) ---
quickstart: $(STAMP)
	AUVPLAN=$(AUVPLAN) examples/quickstart.sh quickstart

bench: $(STAMP)
	$(BIN)/python -m benchmarks.prep
	$(BIN)/python -m benchmarks.env
	$(BIN)/python -m benchmarks.replay
	$(BIN)/python -m benchmarks.train
	$(BIN)/python -m benchmarks.plan
	$(BIN)/python -m benchmarks.assimilate
	$(BIN)/python -m benchmarks.scale

# --- learning: learned vs greedy, lawnmower and random on two synthetic oceans (issue #12) ---
# 2 oceans × 3 seeds of examples/train/cpu.yaml, LEARNING_MINUTES of training each, LEARNING_JOBS at a time
# (one thread each: 2 on the 2-core reference CPU, ~1 h in all)
LEARNING_MINUTES ?= 18
LEARNING_JOBS ?= 2
# train on another scenario of the fleet, in a work folder of its own, e.g.
#   make learning LEARNING_SCENARIO=examples/scenarios/table4-info.yaml LEARNING_WORK=learning-info
LEARNING_SCENARIO ?= examples/scenarios/table4.yaml
LEARNING_WORK ?= learning
learning: $(STAMP)
	$(BIN)/python -m experiments.learning --work $(LEARNING_WORK) --minutes $(LEARNING_MINUTES) --jobs $(LEARNING_JOBS) \
	    --train-scenario $(LEARNING_SCENARIO)

# --- suite: every planner's analysis gain over random on unseen synthetic oceans (issue #22) ---
# SUITE_OCEANS oceans of seeds 100, 101, … (3: the reduced form, a few minutes per ocean on 2 cores; 8: the full suite);
# SUITE_ARGS adds options, e.g. SUITE_ARGS="--train-minutes 18" or --checkpoint "GE-D3QN=runs/ocean{seed}/gru"
SUITE_OCEANS ?= 8
SUITE_WORK ?= results-suite
SUITE_ARGS ?=
suite: $(STAMP)
	OMP_NUM_THREADS=1 PYTHONPATH=. $(BIN)/python -m experiments.suite --work $(SUITE_WORK) --oceans $(SUITE_OCEANS) --nature $(NATURE) $(SUITE_ARGS)

# --- demo: the whole pipeline on the built-in synthetic ocean (minutes on 2 cores) ----------
# The learned planner is trained on the value of information (DEMO_SCENARIO: r_info, the sampling term paid on its own)
# and compared on the analysis with the information planners (on DEMO_SCENARIO) and the paper's baselines (on
# PAPER_SCENARIO: Eq. 10's gradient reward). The paper's setup is one variable away: make demo DEMO_SCENARIO=examples/scenarios/table4.yaml
DEMO            := demo
DEMO_SCENARIO   ?= examples/scenarios/table4-info.yaml
PAPER_SCENARIO  := examples/scenarios/table4.yaml
DEMO_EPISODES   ?= 3000
DEMO_PLANNERS   := random greedy lawnmower
DEMO_INFO_PLANNERS := info-greedy info-rollout
DEMO_TWINS      ?= 4    # also score every plan against this many twin truths (assimilate --twins): one truth is a sample, not a measurement

$(DEMO)/ocean/forecast.nc: $(STAMP)
	$(AUVPLAN) synth $(DEMO)/ocean --seed 0 --overwrite

$(DEMO)/field.nc: $(DEMO)/ocean/forecast.nc
	$(AUVPLAN) prep $(DEMO)/ocean/forecast.nc --currents $(DEMO)/ocean/currents.nc --ensemble $(DEMO)/ocean/ensemble.nc -o $@ --overwrite

# examples/train/cpu.yaml for DEMO_EPISODES episodes (cpu.yaml's own 3000, what the suite's learners train: a count, not a time, so cpu.yaml's
# 18-minute cap is lifted) on one torch thread: the same seed gives the same run at any load and on any machine with the same CPU
# instruction set and libraries (precision: auto is bfloat16 only where the CPU has it; docs/training.md, "What is reproducible");
# plan uses the run's best policy (best.pt)
$(DEMO)/runs/gru/checkpoint.pt: $(DEMO)/field.nc $(DEMO_SCENARIO) examples/train/cpu.yaml
	rm -rf $(DEMO)/runs/gru
	$(AUVPLAN) train --field $< --scenario $(DEMO_SCENARIO) --config examples/train/cpu.yaml \
	    --agent gru --episodes $(DEMO_EPISODES) --max-minutes 600 --seed 0 --device cpu --threads 1 -o $(DEMO)/runs/gru

$(DEMO)/paths/learned.nc: $(DEMO)/runs/gru/checkpoint.pt
	mkdir -p $(DEMO)/paths
	$(AUVPLAN) plan --field $(DEMO)/field.nc --scenario $(DEMO_SCENARIO) --checkpoint $(DEMO)/runs/gru \
	    --truth $(DEMO)/ocean/truth.nc --format geojson -o $@ --overwrite

# the learned policy improved by info-rollout at plan time (its Q-values pick the candidates, its moves play the rollouts)
$(DEMO)/paths/learned-rollout.nc: $(DEMO)/runs/gru/checkpoint.pt
	mkdir -p $(DEMO)/paths
	$(AUVPLAN) plan --field $(DEMO)/field.nc --scenario $(DEMO_SCENARIO) --planner info-rollout --checkpoint $(DEMO)/runs/gru \
	    --truth $(DEMO)/ocean/truth.nc -o $@ --overwrite

$(DEMO_INFO_PLANNERS:%=$(DEMO)/paths/%.nc): $(DEMO)/paths/%.nc: $(DEMO)/field.nc
	mkdir -p $(DEMO)/paths
	$(AUVPLAN) plan --field $< --scenario $(DEMO_SCENARIO) --planner $* --truth $(DEMO)/ocean/truth.nc -o $@ --overwrite

$(DEMO_PLANNERS:%=$(DEMO)/paths/%.nc): $(DEMO)/paths/%.nc: $(DEMO)/field.nc
	mkdir -p $(DEMO)/paths
	$(AUVPLAN) plan --field $< --scenario $(PAPER_SCENARIO) --planner $* --truth $(DEMO)/ocean/truth.nc -o $@ --overwrite

DEMO_COMPARED := learned learned-rollout $(DEMO_INFO_PLANNERS) greedy lawnmower
DEMO_PATHS := $(DEMO)/paths/random.nc $(DEMO_COMPARED:%=$(DEMO)/paths/%.nc)

$(DEMO)/analysis.nc: $(DEMO_PATHS)
	$(AUVPLAN) assimilate --prior $(DEMO)/ocean/ensemble.nc --truth $(DEMO)/ocean/truth.nc \
	    --obs $(DEMO)/paths/random.nc $(foreach p,$(DEMO_COMPARED),--compare $(DEMO)/paths/$(p).nc) \
	    --twins $(DEMO_TWINS) -o $@ --overwrite

$(DEMO)/report/report.md: $(DEMO)/analysis.nc
	$(AUVPLAN) report $(DEMO) -o $(DEMO)/report --overwrite

# two jobs at a time: the baselines' and the information planners' plans run beside the training (one torch
# thread); `make demo DEMO_JOBS=1` runs the steps one after another
DEMO_JOBS ?= 2
demo: $(STAMP)
	$(MAKE) -j$(DEMO_JOBS) $(DEMO)/report/report.md
	@echo "report: $(DEMO)/report/report.md"

# --- cycle: the observe–assimilate loop over CYCLE_WINDOWS windows of a fresh ocean (docs/cycle.md) -------------
# every planner of CYCLE_PLANNERS and random paths, once per seed of CYCLE_SEEDS, on the same truth; lpf with 32 members
CYCLE          := cycle$(if $(filter fraternal,$(NATURE)),-fraternal)
CYCLE_WINDOWS  ?= 4
CYCLE_SEEDS    ?= 0,1,2
CYCLE_OCEAN    ?= 7
CYCLE_PLANNERS ?= lawnmower info-greedy
CYCLE_SCENARIO ?= examples/scenarios/table4-info.yaml

$(CYCLE)/ocean/ensemble.nc: $(STAMP)
	$(AUVPLAN) synth $(CYCLE)/ocean --seed $(CYCLE_OCEAN) --hours $$((120 * $(CYCLE_WINDOWS))) --nature $(NATURE) --overwrite

$(CYCLE)/cycles.csv: $(CYCLE)/ocean/ensemble.nc $(CYCLE_SCENARIO)
	$(AUVPLAN) cycle --ocean $(CYCLE)/ocean --scenario $(CYCLE_SCENARIO) --cycles $(CYCLE_WINDOWS) $(CYCLE_PLANNERS:%=--planner %) \
	    --seeds $(CYCLE_SEEDS) --members 32 -o $(CYCLE) --overwrite

cycle: $(CYCLE)/cycles.csv
	@echo "cycle: $(CYCLE)/cycles_summary.csv, $(CYCLE)/cycles.png"

# --- the paper's experiments (Sections 4.2-4.5) -------------------------------------------
# All four agents x SEEDS, paper-size training (examples/train/paper.yaml): hours per agent and
# seed on a CPU, minutes on a GPU. Override e.g.  make scenario1 SEEDS="0 1" EPISODES=300 \
#     TRAIN_CONFIG=examples/train/demo.yaml DEVICE=cuda
SEEDS        ?= 0 1 2 3 4
EPISODES     ?= 5000
DEVICE       ?= auto
TRAIN_CONFIG ?= examples/train/paper.yaml
METHOD       ?= lpf
AGENTS       ?= gru lstm rnn none
RESULTS      ?= results
FIELD        := $(DEMO)/field.nc
OCEAN        := $(DEMO)/ocean

# $(1) experiment, $(2) scenario file, $(3) agents: the rules from training to the report
define experiment
$(RESULTS)/$(1)/runs/%/checkpoint.pt: $(FIELD) $(2) $(TRAIN_CONFIG)
	rm -rf $(RESULTS)/$(1)/runs/$$*
	$(AUVPLAN) train --field $(FIELD) --scenario $(2) --config $(TRAIN_CONFIG) --episodes $(EPISODES) --device $(DEVICE) \
	    --agent $$(word 1,$$(subst -s, ,$$*)) --seed $$(word 2,$$(subst -s, ,$$*)) -o $(RESULTS)/$(1)/runs/$$*

$(RESULTS)/$(1)/paths/random-s%.nc: $(FIELD) $(2)
	mkdir -p $$(@D)
	$(AUVPLAN) plan --field $(FIELD) --scenario $(2) --planner random --seed $$* --truth $(OCEAN)/truth.nc -o $$@ --overwrite

$(RESULTS)/$(1)/paths/%.nc: $(RESULTS)/$(1)/runs/%/checkpoint.pt
	mkdir -p $$(@D)
	$(AUVPLAN) plan --field $(FIELD) --scenario $(2) --checkpoint $$(<D) --truth $(OCEAN)/truth.nc -o $$@ --overwrite

$(1)_PATHS := $(foreach s,$(SEEDS),$(RESULTS)/$(1)/paths/random-s$(s).nc) \
              $(foreach a,$(3),$(foreach s,$(SEEDS),$(RESULTS)/$(1)/paths/$(a)-s$(s).nc))

$(RESULTS)/$(1)/analysis.nc: $$($(1)_PATHS)
	$(AUVPLAN) assimilate --prior $(OCEAN)/ensemble.nc --truth $(OCEAN)/truth.nc --method $(METHOD) \
	    --obs $$(firstword $$^) $$(foreach p,$$(wordlist 2,1000,$$^),--compare $$(p)) -o $$@ --overwrite
endef

$(eval $(call experiment,scenario1,examples/scenarios/table2.yaml,$(AGENTS)))
$(eval $(call experiment,scenario2,examples/scenarios/table4.yaml,$(AGENTS)))
$(eval $(call experiment,scenario3,examples/scenarios/scenario3.yaml,$(AGENTS)))
FLEETS := $(foreach n,3 5 7,fleet$(n) fleet$(n)-nocurrents fleet$(n)-obstacles)
$(foreach f,$(FLEETS),$(eval $(call experiment,$(f),examples/scenarios/$(f).yaml,gru)))

$(RESULTS)/%/report/report.md: $(RESULTS)/%/analysis.nc
	$(AUVPLAN) report $(RESULTS)/$* $(FIELD) -o $(RESULTS)/$*/report --overwrite

$(RESULTS)/fleet-size/report/report.md: $(FLEETS:%=$(RESULTS)/%/analysis.nc)
	$(AUVPLAN) report $(FLEETS:%=$(RESULTS)/%) $(FIELD) -o $(RESULTS)/fleet-size/report --overwrite

scenario1 scenario2 scenario3 fleet-size: %: $(RESULTS)/%/report/report.md
	@echo "report: $<"

clean:
	rm -rf $(DEMO) $(CYCLE) quickstart
