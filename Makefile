# Two commands set up a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test install bench bench-mpc clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# Re-install only when the project's metadata changes.
$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

install: $(STAMP)

# The main job: the 10-part pyramid assembly on the embedded default scenario -> out/assemble/
demo: $(STAMP)
	$(BIN)/ompl-lqr assemble

test: $(STAMP)
	$(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/ompl-lqr bench

bench-mpc: $(STAMP)
	$(BIN)/ompl-lqr bench-mpc

clean:
	rm -rf $(VENV) out build dist *.egg-info
