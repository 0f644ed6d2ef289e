# Two commands for a newcomer: `make run` and `make test`. Both set up .venv first.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp

.PHONY: setup run test lint derive bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

setup: $(STAMP)

run: setup
	$(BIN)/headscan points environment.toml

test: setup
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

derive: setup
	$(BIN)/headscan derive

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .hypothesis
