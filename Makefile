# Two commands a newcomer needs: `make demo` and `make test`. Both set up .venv first.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
CLI    := $(VENV)/bin/uav-formation
STAMP  := $(VENV)/.installed-stamp
PYTEST_ARGS ?=

.PHONY: setup demo test lint bench bench-optimizers bench-tuners bench-faults lock clean

setup: $(STAMP)

# Re-install whenever the dependency list or the pins change.
$(STAMP): pyproject.toml constraints.txt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check "pip==26.3"
	$(PY) -m pip install --quiet --disable-pip-version-check -c constraints.txt -e ".[ros,dev]"
	@touch $(STAMP)

demo: $(STAMP)
	$(CLI) compare --config config/paper.yaml --mode lockstep --runs runs --overwrite
	$(CLI) report runs/paper-line6/*-lockstep --out runs/paper-line6/report
	@echo "Report: runs/paper-line6/report/report.md"

test: $(STAMP)
	$(PY) -m ruff check src test benchmarks
	$(PY) -m pytest $(PYTEST_ARGS)

lint: $(STAMP)
	$(PY) -m ruff check src test benchmarks

bench: $(STAMP)
	$(PY) benchmarks/engine_speed.py --out benchmarks/results/engine_speed.md
	$(PY) benchmarks/graph_speed.py --out benchmarks/results/graph_speed.md

# The optimiser benchmark of issue 5 (about 5 hours on 2 cores at the full protocol).
bench-optimizers: $(STAMP)
	$(PY) -m pip install --quiet --disable-pip-version-check -c constraints.txt -e ".[ros,dev,bench]"
	$(PY) benchmarks/optimizers.py --dims 10 30 --seeds 25 --out benchmarks/results/optimizers.md \
		--cache benchmarks/results/optimizer_runs.jsonl

bench-faults: $(STAMP)
	$(PY) benchmarks/faults.py --out benchmarks/results/faults.md

bench-tuners: $(STAMP)
	$(PY) benchmarks/tuners.py --budget 300 --seeds 3 --out benchmarks/results/tuners.md

# Refresh constraints.txt from the current environment (after changing dependencies).
lock: $(STAMP)
	@echo "# Pinned versions of every package \`make\` installs (regenerate with \`make lock\`)." > constraints.txt
	$(PY) -m pip install --quiet --disable-pip-version-check -e ".[ros,dev,bench]"
	$(PY) -m pip freeze --exclude-editable | grep -v '^uav-formation' >> constraints.txt
	@echo "pip==26.3" >> constraints.txt

clean:
	rm -rf $(VENV) runs .pytest_cache .ruff_cache
	find . -name __pycache__ -prune -exec rm -rf {} +
