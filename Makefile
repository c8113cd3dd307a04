# hiscli batch.
#   make all   set up the environment and reproduce the paper's tables and figures into results/
#   make test  set up the environment and run the tests
# Every target is skipped when its inputs (config, data, package sources) have not changed.
PYTHON  ?= $(shell command -v python3.11 || command -v python3)
VENV    := .venv
BIN     := $(VENV)/bin
HIS     := $(BIN)/his
CONFIG  := configs/uts-halfcar.yaml
PAPER   := data/paper-table3.csv
RESULTS := results
STAMP   := $(VENV)/.installed
SRC     := $(shell find hiscli -name '*.py' 2>/dev/null) pyproject.toml
DEPS    := $(STAMP) $(CONFIG) $(SRC)

.PHONY: all setup test predict lint bench clean

all: predict

setup: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

test: $(STAMP)
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check hiscli tests benchmarks

bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py

# --- model predictions ------------------------------------------------------------------------
PREDICT_TABLE3 := $(foreach n,1 2 3,$(RESULTS)/predict/table3-mc$(n)/summary.json)
PREDICT_MC4    := $(RESULTS)/predict/mc4-anti-oppositional/summary.json \
                  $(RESULTS)/predict/mc4-anti-synchronous/summary.json

predict: $(PREDICT_TABLE3) $(PREDICT_MC4)

$(RESULTS)/predict/table3-mc%/summary.json: $(DEPS) $(PAPER)
	$(HIS) predict $(CONFIG) --mass-config $* --arrangement anti-oppositional --pressure "10 bar" \
	    --measured-modes $(PAPER) --out $(@D) --force

$(RESULTS)/predict/mc4-%/summary.json: $(DEPS)
	$(HIS) predict $(CONFIG) --mass-config 4 --arrangement $* \
	    --pressure "15 bar" --pressure "20 bar" --pressure "25 bar" --out $(@D) --force

clean:
	rm -rf $(RESULTS)
