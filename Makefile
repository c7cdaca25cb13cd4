# Set-up on first use: `make serve` and `make test` create .venv and install the studio.
PYTHON ?= python3
VENV ?= .venv
BIN = $(VENV)/bin

.PHONY: serve test demo models bench lint check-wheel clean

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev]'
	touch $@

serve: $(BIN)/.installed  ## the studio on the embedded demo data (REST API; docs at /docs)
	$(BIN)/studio info sessions/demo
	$(BIN)/studio serve --data sessions/demo

test: $(BIN)/.installed  ## the whole test suite
	$(BIN)/python -m pytest -q

demo: $(BIN)/.installed  ## regenerate sessions/demo from the default seed
	$(BIN)/studio demo --out sessions/demo --seed 0

models: $(BIN)/.installed  ## regenerate models/hand.urdf and models/hand.xml
	$(BIN)/studio hand-models --out models

bench: $(BIN)/.installed  ## run every benchmark script
	for f in benchmarks/bench_*.py; do $(BIN)/python $$f || exit 1; done

lint: $(BIN)/.installed  ## ruff (lint and formatting), mypy (types; settings in pyproject.toml)
	$(BIN)/ruff check studio tests benchmarks examples
	$(BIN)/ruff format --check studio tests benchmarks examples
	$(BIN)/mypy

check-wheel: $(BIN)/.installed  ## build the wheel, install it in a fresh venv, check `studio serve`
	$(BIN)/python .ci/check_wheel.py

clean:
	rm -rf $(VENV) .pytest_cache
