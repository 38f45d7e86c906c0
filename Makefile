# Two commands a newcomer needs: `make demo` and `make test`. Both set up .venv first.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
CLI    := $(VENV)/bin/uav-formation
STAMP  := $(VENV)/.installed-stamp
PYTEST_ARGS ?=

.PHONY: setup system-deps demo test test-fast lint bench bench-optimizers bench-tuners bench-faults bench-respawn bench-respawn-standby bench-robustness bench-sweep bench-delay lock clean

setup: system-deps $(STAMP)

# `run --loss` filters packets with nftables inside network namespaces (iproute2): as root,
# install what is missing from Debian; otherwise say so (those runs and tests then say why).
system-deps:
	@command -v nft >/dev/null 2>&1 && command -v ip >/dev/null 2>&1 || { \
	  [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && \
	  { apt-get install -y -qq nftables iproute2 >/dev/null 2>&1 || \
	    { apt-get update -qq >/dev/null 2>&1 && apt-get install -y -qq nftables iproute2 >/dev/null 2>&1; }; }; } || \
	  echo "note: nftables/iproute2 not installed (needs root and apt): uav-formation run --loss is unavailable"

# Re-install whenever the dependency list or the pins change.
$(STAMP): pyproject.toml constraints.txt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check "pip==26.3"
	$(PY) -m pip install --quiet --disable-pip-version-check -c constraints.txt -e ".[ros,dev]"
	$(PY) -m uav_sim.app.kernel_cache
	@touch $(STAMP)

demo: system-deps $(STAMP)
	$(CLI) compare --config config/paper.yaml --mode lockstep --runs runs --overwrite
	$(CLI) report runs/paper-line6/*-lockstep --out runs/paper-line6/report
	@echo "Report: runs/paper-line6/report/report.md"

test: system-deps $(STAMP)
	$(PY) -m ruff check src test benchmarks notebooks examples
	$(VENV)/bin/lint-imports
	$(PY) -m pytest $(PYTEST_ARGS)

# The quick loop while editing: the unit tests that need no ROS and take under a few seconds each
# (under a minute in all). `make test` stays the whole suite, the one CI runs.
test-fast: $(STAMP)
	$(PY) -m pytest test/unit -m "not slow and not ros" $(PYTEST_ARGS)

lint: $(STAMP)
	$(PY) -m ruff check src test benchmarks notebooks examples
	$(VENV)/bin/lint-imports

bench: $(STAMP)
	$(PY) -m pip install --quiet --disable-pip-version-check -c constraints.txt -e ".[ros,dev,bench]"
	$(PY) benchmarks/engine_speed.py --out benchmarks/results/engine_speed.md
	$(PY) benchmarks/qp_solvers.py --out benchmarks/results/qp_solvers.md
	$(PY) benchmarks/governor.py --out benchmarks/results/governor.md
	$(PY) benchmarks/message_codec.py --out benchmarks/results/message_codec.md
	$(PY) benchmarks/graph_speed.py --out benchmarks/results/graph_speed.md
	$(PY) benchmarks/scale.py --out benchmarks/results/scale.md
	$(PY) benchmarks/delivery_floor.py --out benchmarks/results/delivery_floor.md
	$(PY) benchmarks/process_floor.py --out benchmarks/results/process_floor.md
	$(PY) benchmarks/executor_wakeup.py --out benchmarks/results/executor_wakeup.md
	$(PY) benchmarks/summary.py --out benchmarks/results/BENCHMARKS.md

# The optimiser benchmark (about ten core-hours at the full protocol; finished runs are
# cached, so it resumes where it stopped).
bench-optimizers: $(STAMP)
	$(PY) -m pip install --quiet --disable-pip-version-check -c constraints.txt -e ".[ros,dev,bench]"
	$(PY) benchmarks/optimizers.py --dims 10 30 --seeds 25 --out benchmarks/results/optimizers.md \
		--cache benchmarks/results/optimizer_runs.jsonl

bench-faults: system-deps $(STAMP)
	$(PY) benchmarks/faults.py --repeat 5 --out benchmarks/results/faults.md --readme README.md

# Fifty lockstep kill-and-respawn missions in a row (8-UAV circle): every run must pass with the first's metrics.
bench-respawn: $(STAMP)
	$(PY) benchmarks/respawn_loop.py --runs 50 --out benchmarks/results/respawn_loop.md

# Five realtime kill-and-respawn missions (--respawn-after 0): how soon the standby publishes again.
bench-respawn-standby: $(STAMP)
	$(PY) benchmarks/respawn_standby.py --runs 5 --out benchmarks/results/respawn_standby.md

# Every variant on 300 drawn scenarios, in-process (about 1 CPU-second per run, 1500 runs).
bench-robustness: $(STAMP)
	$(PY) benchmarks/robustness.py --seed 1 --count 300 --out benchmarks/results/robustness.md

# A sweep of 1000 in-process paper runs against tune's rollouts on the same 2 workers (runs/s per core).
bench-sweep: $(STAMP)
	$(PY) benchmarks/sweep_throughput.py --runs 1000 --out benchmarks/results/sweep_throughput.md

bench-delay: $(STAMP)
	$(PY) benchmarks/delay_margin.py --out benchmarks/results/delay_margin.md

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
