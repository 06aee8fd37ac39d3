# The two commands: `make train` (default job on the built-in data) and `make test`.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: setup test lint train bench clean

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	$(PY) -m pip install -e '.[test]'
	@touch $(STAMP)

setup: $(STAMP)

# Two pytest-xdist workers (one per core); each test file runs on one worker, so its module fixtures
# are built once (tests/conftest.py). PYTEST_WORKERS=0 runs in one process.
PYTEST_WORKERS ?= 2

test: $(STAMP)
	WANDB_MODE=offline $(PY) -m pytest -n $(PYTEST_WORKERS) --dist loadgroup $(PYTEST_ARGS)

# The default job: the full method on the built-in simulator data (generated into ./data_cache on
# first use), then the test table. Extra Hydra overrides: make train ARGS="trainer.max_steps=100".
train: $(STAMP)
	$(PY) train.py $(ARGS)

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks scripts train.py
	$(VENV)/bin/ruff format --check src tests benchmarks scripts train.py

bench: $(STAMP)
	$(PY) benchmarks/bench_camera.py
	$(PY) benchmarks/bench_sim.py
	$(PY) benchmarks/bench_train_step.py
	$(PY) benchmarks/bench_predict.py

clean:
	rm -rf $(VENV) .pytest_cache
