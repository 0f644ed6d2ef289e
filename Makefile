# Two commands for a newcomer: `make run` and `make test`. Both set up .venv first.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
SWEEP := --param robot.L1=1.0:1.4:9 --param robot.payload_mass=0,1.5,3

.PHONY: setup run test test-fast lint derive results bench notebook clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

# The package's bytecode, as a non-editable install writes it: an editable one is compiled on
# first import, and not at all where PYTHONDONTWRITEBYTECODE is set (then at every start, 0.15 s
# of each command's). compileall rewrites only what changed since.
setup: $(STAMP)
	$(BIN)/python -m compileall -q ocp symbolic

# The main job: plan the inspection, solve it three ways, validate, write out/.
run: setup
	$(BIN)/headscan solve environment.toml --out out

test: setup
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

# The same without the slow tests (notebook, sweep, animation, derive, sanitizers, brute force).
test-fast: setup
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q -m "not slow"

lint: setup
	$(BIN)/ruff check .

# Regenerate symbolic/generated/ from the SymPy derivation.
derive: setup
	$(BIN)/headscan derive

# Everything committed under results/ (a few minutes, most of it the bench).
# bench first: its objective target compares against the results/noload committed before.
results: setup
	$(BIN)/headscan bench environment.toml --out results/benchmark.json --quiet
	$(BIN)/headscan solve environment.toml --out results/noload --quiet
	$(BIN)/headscan solve environment.toml --out results/payload3kg --quiet --set robot.payload_mass=3
	$(BIN)/headscan solve environment.toml --out results/clearance --quiet --set limits.head_clearance=0.08
	$(BIN)/headscan solve environment.toml --out results/clearance_peak --quiet --set limits.head_clearance=0.08 --set ocp.objective=\"peak\"
	$(BIN)/headscan view environment.toml --out results --animate --quiet
	rm -rf results/sweep && $(BIN)/headscan sweep environment.toml $(SWEEP) --out results/sweep --quiet
	$(BIN)/python -m ocp.outputs.report results

bench: setup
	$(BIN)/headscan bench environment.toml --out results/benchmark.json

notebook: setup
	$(BIN)/jupytext --to ipynb notebooks/explore.py -o notebooks/explore.ipynb

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .hypothesis out
