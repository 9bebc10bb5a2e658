# The README's commands. All build the same virtual environment in .venv.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp

.PHONY: demo test test-fast clean

$(STAMP): pyproject.toml Makefile constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	# torch before anything that pulls it in: on Linux, the CPU build pinned for these machines
	if [ "$$(uname -s)" = "Linux" ]; then $(BIN)/pip install --quiet torch==2.13.0; fi
	$(BIN)/pip install --quiet -e '.[dev,render,video,train,eval,dist,marl]' --constraint constraints.txt
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/python -m eval.demo

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python -m pytest -q -n 2

# the tests not marked slow (training, Ray, soaks, figures, and those over half a second by
# tests/durations.json; see tests/conftest.py): under a minute. Bytecode is written even where
# PYTHONDONTWRITEBYTECODE is set, so that pytest's rewritten test modules are cached between runs.
test-fast: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	PYTHONDONTWRITEBYTECODE= $(BIN)/python -m pytest -q -n 2 -m "not slow"

clean:
	rm -rf $(VENV) out .pytest_cache .ruff_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
