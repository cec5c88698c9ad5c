PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test validate install clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

install: $(STAMP)

run: $(STAMP)
	$(BIN)/python -m experiments.utatsu_bridge

test: $(STAMP)
	$(BIN)/python -m pytest -n 2 --dist loadfile -q -m "not validate"

validate: $(STAMP)
	$(BIN)/python -m pytest -n 2 --dist loadfile -q -m validate

clean:
	rm -rf $(VENV) build *.egg-info
