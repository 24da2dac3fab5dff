# Two entry points: `make demo` (set up + run the main job) and `make test` (set up + tests).
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
TORCH := $(VENV)/.torch
OUT ?= reports

.PHONY: demo test lint venv clean

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

# The CPU build of torch first: an unpinned torch pulls a multi-GB CUDA build. Its own stamp,
# so a failed install is retried before anything else can pull another torch.
$(TORCH): $(BIN)/python
	$(BIN)/python -m pip install -q torch==2.13.0
	touch $(TORCH)

$(STAMP): $(TORCH) pyproject.toml
	$(BIN)/python -m pip install -q -e ".[dev,sweep]"
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/python -m benchmarks.demo --out $(OUT)

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python -m pytest -q

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache $(OUT)
