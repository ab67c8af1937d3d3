# Quick start: `make run` and `make test`. Both create .venv if it is missing and install the
# package with everything it needs (SUMO comes from the eclipse-sumo / libsumo wheels).
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
SCENARIO ?= scenarios/sf-north.yaml

.PHONY: run test test-fast docs lint bench bench-rhc bench-memory bench-replay paper clean-venv

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --upgrade pip
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test]'
	@touch $(STAMP)

run: $(STAMP)
	$(BIN)/python -m rhcsumo run $(SCENARIO)

test: $(STAMP)
	$(BIN)/python -m ruff check rhcsumo tests benchmarks examples
	$(BIN)/python -m pytest

# The tests that need neither SUMO runs nor the traces (about a minute).
test-fast: $(STAMP)
	$(BIN)/python -m pytest -m "not slow"

# The scenario reference, generated from the config models (a test checks it is current).
docs: $(STAMP)
	$(BIN)/python -m rhcsumo.config.reference > docs/scenario-reference.md

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_smoke.py

# The dispatch LP by size and solver (about half an hour), then padding against exact sizes.
bench-rhc: $(STAMP)
	$(BIN)/python benchmarks/rhc_solve.py
	$(BIN)/python benchmarks/rhc_solve.py --sizes-study --n 16 --T 4 --solvers clarabel

# Memory over a whole simulated day on sf-north (about half an hour on 2 cores).
bench-memory: $(STAMP)
	$(BIN)/python benchmarks/memory_day.py

# The paper's own evaluation, reproduced (docs/paper-replay.md; needs the traces): the method
# comparison on every weekday, beta, alpha and regions on three weekdays, T on two (08-22 h),
# t2 on one evening (16-20 h: t2 = 1 min plans every minute), the event day, then paper.md.
DAYS3 := --set 'replay.dates=[2008-05-20,2008-05-21,2008-05-22]'
paper: $(STAMP)
	$(BIN)/python -m rhcsumo replay scenarios/paper.yaml --no-progress
	for f in beta alpha regions; do \
	  $(BIN)/python -m rhcsumo replay scenarios/paper-$$f.yaml $(DAYS3) --no-progress; done
	$(BIN)/python -m rhcsumo replay scenarios/paper-event.yaml --no-progress
	$(BIN)/python -m rhcsumo replay scenarios/paper-horizon.yaml --no-progress \
	  --set 'replay.dates=[2008-05-20,2008-05-21]' --set replay.begin_s=28800 --set replay.end_s=79200
	$(BIN)/python -m rhcsumo replay scenarios/paper-period.yaml --no-progress \
	  --set 'replay.dates=[2008-05-20]' --set replay.begin_s=57600 --set replay.end_s=72000
	$(BIN)/python -m rhcsumo report $$(for f in paper paper-beta paper-alpha paper-horizon \
	  paper-regions paper-event paper-period; do ls -d results/$$f/*/ | tail -1; done)

# The trace replay's wall time per simulated day, by method (needs the traces).
bench-replay: $(STAMP)
	$(BIN)/python benchmarks/replay_day.py

clean-venv:
	rm -rf $(VENV)
