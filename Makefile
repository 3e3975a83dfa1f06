# The one place commands live. Every target creates .venv on first use and installs into it.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
# torch first, pinned: 2.13.0 is the CPU build on this machine's disk; override for CUDA,
# e.g. `make install TORCH_SPEC="torch==2.13.0 --index-url https://download.pytorch.org/whl/cu128"`.
TORCH_SPEC ?= torch==2.13.0
STAMP := $(VENV)/.installed
BENCH_STAMP := $(VENV)/.installed-bench
BENCH := outputs/bench

.PHONY: install train demo test test-all docs-check reliability-check suites-check lint format bench clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet $(TORCH_SPEC)
	$(PY) -m pip install --quiet -e ".[dev,export,loggers]"
	touch $(STAMP)

install: $(STAMP)

## The main job: train the D3QN agent on the default config (about 5 minutes on 2 CPU cores).
train: $(STAMP)
	$(PY) -m gdrl.train $(ARGS)

## A scripted rollout and its Fig. 6 picture, no learning.
demo: $(STAMP)
	$(PY) -m gdrl.demo $(ARGS)

test: $(STAMP)
	$(PY) -m pytest $(ARGS)

test-all: $(STAMP)
	$(PY) -m pytest -m "slow or not slow" $(ARGS)

## Every command line of the README, run on a tiny budget (debug=tiny); CI runs it after the tests.
docs-check: $(STAMP)
	$(PY) -m pytest -m slow tests/test_docs.py $(ARGS)

## The slow reliability tests (SIGKILL and resume, the same seed the same run); CI runs them too.
reliability-check: $(STAMP)
	$(PY) -m pytest -m slow tests/test_reliability.py $(ARGS)

## The frozen suites the lattice plans (floor plans, the office) regenerated from their recipes,
## as make test does the others: a generator change that alters a suite fails (CI).
suites-check: $(STAMP)
	$(PY) -m pytest -m slow tests/test_bench.py $(ARGS)

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: $(STAMP)
	$(VENV)/bin/ruff check --fix .
	$(VENV)/bin/ruff format .

$(BENCH_STAMP): $(STAMP) pyproject.toml
	$(PY) -m pip install --quiet -e ".[dev,export,loggers,bench]"
	touch $(BENCH_STAMP)

## The benchmark suite (about 25 minutes here); tables on stdout, JSON and plots in outputs/bench/.
bench: $(BENCH_STAMP)
	$(PY) benchmarks/vs_highway.py --json $(BENCH)/vs_highway.json
	$(PY) benchmarks/vs_sb3.py --observation both --json $(BENCH)/vs_sb3.json
	$(PY) benchmarks/scaling.py --json $(BENCH)/scaling.json --plot $(BENCH)/scaling.png
	$(PY) benchmarks/env_throughput.py --json $(BENCH)/env_throughput.json
	$(PY) benchmarks/train_throughput.py --json $(BENCH)/train_throughput.json
	$(PY) benchmarks/learner.py --json $(BENCH)/learner.json
	$(PY) benchmarks/baselines.py --json $(BENCH)/baselines.json
	$(PY) benchmarks/shield.py --json $(BENCH)/shield.json
	$(PY) benchmarks/deploy.py --json $(BENCH)/deploy.json
	$(PY) benchmarks/gpu.py --json $(BENCH)/gpu.json

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
