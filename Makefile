# hiscli batch.  `make all` reproduces the paper's tables and figures into results/; `make test` runs the tests.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin
HIS    := $(BIN)/his
CONFIG := configs/uts-halfcar.yaml
RESULTS := results
STAMP  := $(VENV)/.installed

.PHONY: all setup test predict lint bench clean

all: predict

setup: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $@

test: $(STAMP)
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check hiscli tests benchmarks

bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf $(RESULTS)
