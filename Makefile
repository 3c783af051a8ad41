# make run: set up .venv, run the paper sweep headless, write results and figures.
# make test: set up .venv, run the whole test suite.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
RESULTS ?= results/paper

.PHONY: install run test lint test-fast mutation net stress bench sysdeps clean traffic lab

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(STAMP)

install: $(STAMP)

# sumo-gui tests need a virtual display; skipped with a reason if it cannot be installed
sysdeps:
	@command -v xvfb-run >/dev/null 2>&1 || { \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq xvfb xauth >/dev/null) \
	  || echo "warning: could not install xvfb; sumo-gui tests will be skipped"; }

# the sweep exits 1 when some runs failed: they are recorded, the figures still follow
run: install
	$(BIN)/rampctl sweep scenarios/paper.toml --out $(RESULTS) --resume || [ $$? -eq 1 ]
	$(BIN)/rampctl trajectories scenarios/paper.toml --sweep $(RESULTS) --out $(RESULTS)/trajectories --force
	$(BIN)/rampctl figures $(RESULTS) --force

# ruff (lint and format) and mypy (strict on controller/domain and controller/planning)
# the traffic study (docs/traffic.md): main flows x AV shares x methods x seeds, figures, report, notebook
TRAFFIC ?= results/traffic
traffic: install
	$(BIN)/rampctl sweep scenarios/traffic.toml --out $(TRAFFIC) --resume || [ $$? -eq 1 ]
	$(BIN)/rampctl figures $(TRAFFIC) --notebooks

# JupyterLab on analysis/notebooks (jupyterlab is installed on first use); RAMP_SWEEP_DIR picks the sweep,
# LAB_ARGS adds options (e.g. --no-browser --port 8890); as root --allow-root is added
LAB_ARGS ?=
lab: install
	@$(BIN)/python -c "import jupyterlab" 2>/dev/null || $(BIN)/pip install --quiet -e '.[lab]'
	cd analysis/notebooks && RAMP_SWEEP_DIR="$${RAMP_SWEEP_DIR:-$(abspath $(RESULTS))}" \
	  $(abspath $(BIN))/jupyter lab $$( [ "$$(id -u)" -eq 0 ] && echo --allow-root ) $(LAB_ARGS)

lint: install
	$(BIN)/ruff check controller analysis benchmarks tests
	$(BIN)/ruff format --check controller analysis benchmarks tests
	$(BIN)/mypy

test: install sysdeps lint
	$(BIN)/python -m pytest -q

# the unit tests only (tests/unit): no SUMO, under a minute
test-fast: install
	$(BIN)/python -m pytest -q tests/unit

# targeted mutants (tests/mutation/mutants.py) on a temporary copy; prints each verdict and the kill rate
mutation: install
	$(BIN)/python -m tests.mutation

net: install
	$(BIN)/rampctl net

stress: install
	$(BIN)/python -m controller.sweep.stress

bench: install
	$(BIN)/python -m benchmarks.planner
	$(BIN)/python -m benchmarks.loop
	$(BIN)/python -m benchmarks.sweep
	$(BIN)/python -m benchmarks.trajectories
	$(BIN)/python -m benchmarks.fleet

clean:
	rm -rf $(VENV) results .pytest_cache
