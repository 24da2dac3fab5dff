# Two entry points: `make demo` (set up + run the main job) and `make test` (set up + tests).
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DEMO_STAMP := $(VENV)/.installed-demo
TORCH := $(VENV)/.torch
OUT ?= reports
# Every extra the tests and the docs use (the demo needs none of them).
EXTRAS := dev,sweep,video,docs

.PHONY: demo test docs lint venv clean

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

# The CPU build of torch first: an unpinned torch pulls a multi-GB CUDA build. Its own stamp,
# so a failed install is retried before anything else can pull another torch.
$(TORCH): $(BIN)/python
	$(BIN)/python -m pip install -q torch==2.13.0
	touch $(TORCH)

$(STAMP): $(TORCH) pyproject.toml
	$(BIN)/python -m pip install -q -e ".[$(EXTRAS)]"
	touch $(STAMP) $(DEMO_STAMP)

# The demo: the package alone, no test, sweep or docs tools.
$(DEMO_STAMP): $(TORCH) pyproject.toml
	$(BIN)/python -m pip install -q -e .
	touch $(DEMO_STAMP)

venv: $(STAMP)

demo: $(DEMO_STAMP)
	$(BIN)/python -m benchmarks.demo --out $(OUT)

# The documentation site, offline, in strict mode (a broken reference fails); into site/.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --quiet --site-dir site

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --quiet --site-dir site
	$(BIN)/python -m pytest -q

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache $(OUT) site
